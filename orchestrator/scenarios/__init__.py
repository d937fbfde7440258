"""The study's closed loops: the block diagram in code, its settings in an editable JSON file.

reference -> controller -> plant, plant state fed back to the controller, force pulses into
the plant's disturbance inputs. Signals are wired by name from the FMUs' own interfaces (the
blocks share one vocabulary), so the orchestrator needs no import of the blocks.
"""

import json
from dataclasses import dataclass, field
from pathlib import Path

from orchestrator.interface import read_interface
from orchestrator.system import Component, Connection, Endpoint, Experiment, System

PAPER = Path(__file__).with_name("paper.json")
CONTROLLERS = {"idapbc": "IdaPbcController.fmu", "backstepping": "BacksteppingController.fmu"}
BLOCKS = {"reference": "ReferenceTrajectory.fmu", "plant": "QuadrotorPlant.fmu",
          "disturbance": "ForcePulses.fmu"}
PULSE_WIRING = (("F_x", "F_dist_x"), ("F_y", "F_dist_y"), ("F_z", "F_dist_z"))


class ScenarioError(ValueError):
    """A scenario file that cannot be read or names something that does not exist."""


@dataclass
class Scenario:
    name: str
    controller: str = "idapbc"
    algorithm: str = "gauss-seidel"
    experiment: Experiment = field(default_factory=Experiment)
    output_interval: float = 0.01
    parameters: dict[str, dict] = field(default_factory=dict)
    description: str = ""


def load_scenario(path: Path = PAPER) -> Scenario:
    """A scenario from its JSON file (see orchestrator/scenarios/paper.json)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"scenario file {path} does not exist") from None
    except json.JSONDecodeError as error:
        raise ScenarioError(f"{path}: not valid JSON ({error})") from None
    known = {"name", "description", "controller", "algorithm", "experiment", "output_interval",
             "parameters"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ScenarioError(f"{path}: unknown keys {unknown}; valid: {sorted(known)}")
    try:
        experiment = Experiment(**{k: float(v) for k, v in data.get("experiment", {}).items()})
    except TypeError as error:
        raise ScenarioError(f"{path}: experiment takes start, stop, step ({error})") from None
    parameters = data.get("parameters", {})
    blocks = {"controller", *BLOCKS}
    if not isinstance(parameters, dict) or not set(parameters) <= blocks:
        raise ScenarioError(f"{path}: 'parameters' maps blocks {sorted(blocks)} to "
                            f"{{parameter: value}}; got {sorted(parameters)}")
    return Scenario(
        name=data.get("name", path.stem), controller=data.get("controller", "idapbc"),
        algorithm=data.get("algorithm", "gauss-seidel"), experiment=experiment,
        output_interval=float(data.get("output_interval", 0.01)),
        parameters=parameters, description=data.get("description", ""))


def wire_by_name(source: Component, target: Component) -> list[Connection]:
    """source.n -> target.n for every output n of source that is an input of target."""
    outputs = read_interface(source.fmu).of_causality("output")
    inputs = {v.name for v in read_interface(target.fmu).of_causality("input")}
    return [Connection(Endpoint(source.name, v.name), Endpoint(target.name, v.name))
            for v in outputs if v.name in inputs]


def closed_loop(scenario: Scenario, fmu_dir: Path, controller: str | None = None) -> System:
    """The study's block diagram with `controller` (default: the scenario's) as a System."""
    controller = controller or scenario.controller
    if controller not in CONTROLLERS:
        raise ScenarioError(f"unknown controller {controller!r}; valid: "
                            f"{', '.join(CONTROLLERS)}")
    fmu_dir = Path(fmu_dir)
    files = {**BLOCKS, "controller": CONTROLLERS[controller]}
    components = {name: Component(name, fmu_dir / file, dict(scenario.parameters.get(name, {})))
                  for name, file in files.items()}
    missing = [str(c.fmu) for c in components.values() if not Path(c.fmu).exists()]
    if missing:
        raise ScenarioError(f"FMU file(s) {', '.join(missing)} do not exist (run `make fmus`)")
    ref, ctrl, plant, dist = (components[n] for n in ("reference", "controller", "plant",
                                                       "disturbance"))
    connections = wire_by_name(ref, ctrl) + wire_by_name(plant, ctrl) + wire_by_name(ctrl, plant)
    connections += [Connection(Endpoint("disturbance", a), Endpoint("plant", b))
                    for a, b in PULSE_WIRING]
    return System([ref, ctrl, plant, dist], connections, scenario.experiment,
                  name=f"{scenario.name}_{controller}")
