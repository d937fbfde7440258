"""The FMI 3.0 array variant (fmus/fmi3/arrays/): the plant's state as q[6] and q_dot[6], the
rotor command as Omega2[4], the controllers to match; one wire per signal bus, the same
numbers as the scalar interface."""

from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from quadcosim.controllers.signals import REFERENCE_SIGNALS
from quadcosim.fmu_wrappers.build_fmi3 import ARRAY_VARIANTS
from quadcosim.plant.signals import DISTURBANCE_FORCES, ROTOR_COMMANDS, STATE

STEPS, H = 600, 1e-3  # 0.6 s of the helix's start, the rotors saturating


class Block:
    """An FMI 3.0 FMU through fmpy, its variables by name with their sizes."""

    def __init__(self, path: Path, unzip: Path) -> None:
        md = read_model_description(str(path))
        self.sizes = {v.name: (v.valueReference, int(v.dimensions[0].start) if v.dimensions
                               else 1) for v in md.modelVariables}
        self.slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=unzip),
                               modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName=path.stem)
        self.slave.instantiate()
        self.slave.enterInitializationMode(startTime=0.0)

    def get(self, names: list[str]) -> list[float]:
        return self.slave.getFloat64([self.sizes[n][0] for n in names],
                                     sum(self.sizes[n][1] for n in names))

    def set(self, names: list[str], values: list[float]) -> None:
        self.slave.setFloat64([self.sizes[n][0] for n in names], values)


def fly(folder: Path, plant_dir: Path, state: list[str], command: list[str],
        unzip: Path) -> list[list[float]]:
    """The paper loop's Gauss-Seidel exchange by hand (reference, plant and disturbance
    read, the controller set and read, the plant set), then a step of every block; the plant
    state after each step. `unzip`: a folder of its own (a library still loaded must not be
    unpacked over)."""
    blocks = {name: Block(d / f"{name}.fmu", unzip / name)
              for name, d in (("ReferenceTrajectory", folder), ("IdaPbcController", plant_dir),
                              ("QuadrotorPlant", plant_dir), ("ForcePulses", folder))}
    ref, ctrl, plant, pulses = blocks.values()
    for b in blocks.values():
        b.slave.exitInitializationMode()
    states = []
    try:
        for k in range(STEPS):
            reference, q, force = ref.get(list(REFERENCE_SIGNALS)), plant.get(state), pulses.get(
                ["F_x", "F_y", "F_z"])
            ctrl.set(state, q)
            ctrl.set(list(REFERENCE_SIGNALS), reference)
            plant.set(command, ctrl.get(command))
            plant.set(list(DISTURBANCE_FORCES), force)
            for b in blocks.values():
                b.slave.doStep(k * H, H)
            states.append(plant.get(state))
    finally:
        for b in blocks.values():
            b.slave.terminate()
            b.slave.freeInstance()
    return states


def test_the_array_variant_is_valid_and_has_one_variable_per_bus(fmi3_arrays_dir):
    for name, arrays in ARRAY_VARIANTS.items():
        path = fmi3_arrays_dir / f"{name}.fmu"
        assert validate_fmu(str(path)) == []
        variables = {v.name: v for v in read_model_description(str(path)).modelVariables}
        for array, first, length, _ in arrays:
            v = variables[array]
            assert [int(d.start) for d in v.dimensions] == [length], array
            assert first not in variables  # the scalars it replaces are gone
        assert variables["Omega2"].unit == "rad2/s2"
        assert variables["q"].unit is None  # it mixes m and rad


def test_the_array_loop_flies_the_scalar_loop_bit_for_bit(fmi3_dir, fmi3_arrays_dir,
                                                          tmp_path):
    scalar = fly(fmi3_dir, fmi3_dir, list(STATE), list(ROTOR_COMMANDS), tmp_path / "scalar")
    arrays = fly(fmi3_dir, fmi3_arrays_dir, ["q", "q_dot"], ["Omega2"], tmp_path / "arrays")
    assert arrays == scalar
    assert abs(scalar[-1][2] - scalar[0][2]) > 1e-3  # it moved


def test_the_array_variant_refuses_references_it_does_not_have(fmi3_arrays_dir, tmp_path):
    path = fmi3_arrays_dir / "QuadrotorPlant.fmu"
    md = read_model_description(str(path))
    said: list[bytes] = []
    slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=tmp_path),
                      modelIdentifier="QuadrotorPlant", instanceName="plant")
    slave.instantiate(loggingOn=True, logMessage=lambda env, status, cat, msg: said.append(msg))
    try:
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        time = len(md.modelVariables) - 1
        for call in (lambda: slave.getFloat64([999]), lambda: slave.setFloat64([time], [1.0])):
            with pytest.raises(Exception, match="fmi3"):
                call()
        text = b"\n".join(said).decode()
        assert f"no variable has valueReference 999 (they are 0 to {time})" in text
        assert f"valueReference {time} is time, the independent variable" in text
        q = next(v.valueReference for v in md.modelVariables if v.name == "q")
        assert len(slave.getFloat64([q], 6)) == 6  # still answering
        slave.terminate()
    finally:
        slave.freeInstance()
