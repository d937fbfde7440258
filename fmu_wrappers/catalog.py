"""The FMUs this project builds: model identifier -> wrapper module."""

from dataclasses import dataclass


@dataclass(frozen=True)
class FmuSpec:
    name: str  # model identifier, also the wrapper's class name and the .fmu file stem
    module: str  # dotted name of the wrapper module


CATALOG = (
    FmuSpec("QuadrotorPlant", "quadcosim.fmu_wrappers.plant"),
    FmuSpec("IdaPbcController", "quadcosim.fmu_wrappers.idapbc"),
    FmuSpec("BacksteppingController", "quadcosim.fmu_wrappers.backstepping"),
    FmuSpec("ReferenceTrajectory", "quadcosim.fmu_wrappers.reference"),
    FmuSpec("ForcePulses", "quadcosim.fmu_wrappers.pulses"),
)


def spec_named(name: str) -> FmuSpec:
    for spec in CATALOG:
        if spec.name == name:
            return spec
    known = ", ".join(s.name for s in CATALOG)
    raise KeyError(f"no FMU named {name!r}; known FMUs: {known}")
