"""The study's closed loops: the block diagram in code, its settings in an editable JSON file.

reference -> controller -> plant, plant state fed back to the controller, force pulses into
the plant's disturbance inputs. Signals are wired by name from the FMUs' own interfaces (the
blocks share one vocabulary), so the orchestrator needs no import of the blocks.
"""

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from quadcosim.advice import fmu_build_advice
from quadcosim.errors import SetupError
from quadcosim.orchestrator.engine.inputs import file_problem, is_double, looks_numeric
from quadcosim.orchestrator.engine.interface import InterfaceError, read_interface
from quadcosim.orchestrator.engine.schedule import ALGORITHMS
from quadcosim.orchestrator.engine.system import Component, Connection, Endpoint, Experiment, System

PAPER = Path(__file__).with_name("paper.json")
CONTROLLERS = {"idapbc": "IdaPbcController.fmu", "backstepping": "BacksteppingController.fmu"}
LABELS = {"idapbc": "IDA-PBC", "backstepping": "backstepping"}  # as tables and figures say
BLOCKS = {"reference": "ReferenceTrajectory.fmu", "plant": "QuadrotorPlant.fmu",
          "disturbance": "ForcePulses.fmu"}
PULSE_WIRING = (("F_x", "F_dist_x"), ("F_y", "F_dist_y"), ("F_z", "F_dist_z"))
MAX_SCENARIO_BYTES = 1 << 20  # a scenario is a page of settings; more is not one
SCENARIO_KEYS = {"name", "description", "controller", "algorithm", "experiment",
                 "output_interval", "parameters"}


def pulse_onsets(disturbance: dict, experiment: Experiment) -> list[tuple[str, float]]:
    """(axis, onset) of every force pulse the disturbance's parameters start within the run, in
    time order; none when its amplitude or width is 0."""
    if disturbance.get("amplitude", 0.0) == 0 or disturbance.get("width", 0.0) == 0:
        return []
    onsets = [(axis, float(disturbance[f"t_{axis}"])) for axis in "xyz"]
    return sorted(((axis, t) for axis, t in onsets if experiment.start <= t < experiment.stop),
                  key=lambda onset: onset[1])


class ScenarioError(SetupError):
    """Raised for a scenario file that cannot be read or names something that does not exist."""


@dataclass
class Scenario:
    """The settings of one closed-loop study, as a scenario JSON file holds them.

    Parameters
    ----------
    name : str
        The scenario's name (the file's stem when the file names none).
    controller : str
        The default controller of `closed_loop`, one of CONTROLLERS; default "idapbc".
    algorithm : str
        The master algorithm, "gauss-seidel" (default) or "jacobi".
    experiment : Experiment
        Start, stop and step; default `Experiment()`.
    output_interval : float
        Seconds between recorded rows; default 0.01.
    parameters : dict of str to dict
        Block ("reference", "controller", "plant", "disturbance") -> {parameter: value}.
    description : str
        What the scenario is, in words.
    """

    name: str
    controller: str = "idapbc"
    algorithm: str = "gauss-seidel"
    experiment: Experiment = field(default_factory=Experiment)
    output_interval: float = 0.01
    parameters: dict[str, dict] = field(default_factory=dict)
    description: str = ""


def load_scenario(path: Path = PAPER) -> Scenario:
    """A scenario from its JSON file.

    Parameters
    ----------
    path : Path
        The JSON file (see orchestrator/studies/scenarios/paper.json, the default: the
        paper's study).

    Returns
    -------
    Scenario
        The file's settings, with defaults for the keys it leaves out.

    Raises
    ------
    ScenarioError
        For a folder, a missing file or invalid JSON, and otherwise listing every problem of
        the file (unknown keys, values of the wrong kind, unknown controllers or algorithms).
    """
    path = Path(path)
    data = _read_json(path)
    problems = scenario_problems(data)
    if problems:
        raise ScenarioError(f"{path}: " + "; ".join(problems))
    return Scenario(
        name=data.get("name", path.stem), controller=data.get("controller", "idapbc"),
        algorithm=data.get("algorithm", "gauss-seidel"),
        experiment=Experiment(**{k: float(v) for k, v in data.get("experiment", {}).items()}),
        output_interval=float(data.get("output_interval", 0.01)),
        parameters=data.get("parameters", {}), description=data.get("description", ""))


def _read_json(path: Path) -> object:
    """The parsed file, strictly JSON (no NaN or Infinity), within MAX_SCENARIO_BYTES; a
    ScenarioError naming the file for anything else."""
    why = file_problem(path)
    if why == "no such file":
        raise ScenarioError(f"scenario file {path} does not exist")
    if why is not None and why.startswith("a folder"):
        raise ScenarioError(f"scenario {path} is a folder; give a .json file")
    if why is not None:
        raise ScenarioError(f"scenario {path}: {why}")
    if (size := path.stat().st_size) > MAX_SCENARIO_BYTES:
        raise ScenarioError(f"scenario {path}: {size} bytes, over the limit for a scenario "
                            f"(MAX_SCENARIO_BYTES = {MAX_SCENARIO_BYTES})")
    try:
        return json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except ScenarioError as error:
        raise ScenarioError(f"{path}: not valid JSON ({error})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ScenarioError(f"{path}: not valid JSON ({error})") from None
    except RecursionError:
        raise ScenarioError(f"{path}: nested too deeply to be a scenario (objects and arrays "
                            "within one another)") from None
    except ValueError as error:  # int(): "Exceeds the limit (4300 digits) ..."
        raise ScenarioError(f"{path}: a number too long to read ({error})") from None


def _no_constant(name: str) -> None:
    raise ScenarioError(f"{name} is not a JSON number; scenario values must be finite")


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(
        value)


def scenario_problems(data: object) -> list[str]:
    """Every reason `data` (a parsed scenario file) is not a scenario (empty: it is one)."""
    if not isinstance(data, dict):
        return [f"the file holds a JSON {type(data).__name__}; a scenario is an object "
                f"with keys {', '.join(sorted(SCENARIO_KEYS))}"]
    problems = []
    unknown = sorted(set(data) - SCENARIO_KEYS)
    if unknown:
        problems.append(f"unknown keys {unknown}; valid: {sorted(SCENARIO_KEYS)}")
    for key in ("name", "description"):
        if not isinstance(data.get(key, ""), str):
            problems.append(f"{key!r} must be a string, got {data[key]!r}")
    for key, valid in (("controller", CONTROLLERS), ("algorithm", ALGORITHMS)):
        if key in data and (not isinstance(data[key], str) or data[key] not in valid):
            problems.append(f"{key} {data[key]!r} is not one of {', '.join(valid)}")
    experiment = data.get("experiment", {})
    if not isinstance(experiment, dict):
        problems.append(f"'experiment' must be an object {{start, stop, step}} (seconds), got "
                        f"{experiment!r}")
    else:
        problems += [f"experiment: unknown key {k!r}; valid: start, stop, step"
                     for k in experiment if k not in ("start", "stop", "step")]
        problems += [f"experiment {k} = {v!r} must be a finite number of seconds"
                     for k, v in experiment.items() if not _is_number(v)]
    interval = data.get("output_interval", 0.01)
    if not (_is_number(interval) and interval > 0):
        problems.append(f"output_interval = {interval!r} must be a positive number of seconds")
    problems += _parameter_problems(data.get("parameters", {}))
    return problems


def _parameter_problems(parameters) -> list[str]:
    blocks = sorted({"controller", *BLOCKS})
    shape = f"'parameters' maps blocks ({', '.join(blocks)}) to {{parameter: value}} objects"
    if not isinstance(parameters, dict):
        return [f"{shape}; got {parameters!r}"]
    problems = [f"{shape}; {name!r} is not a block" for name in parameters if name not in blocks]
    problems += [f"{shape}; {name!r} holds {values!r}" for name, values in parameters.items()
                 if name in blocks and not isinstance(values, dict)]
    problems += [f"parameter {block}.{name} = {value!r}: not a number as JSON writes it (ASCII "
                 "digits, one '.', an exponent, no '_'); write the number itself"
                 for block, values in parameters.items() if isinstance(values, dict)
                 for name, value in values.items() if isinstance(value, str)
                 and looks_numeric(value) and not is_double(value)]
    return problems


def wire_by_name(source: Component, target: Component) -> list[Connection]:
    """source.n -> target.n for every output n of source that is an input of target."""
    outputs = read_interface(source.fmu).of_causality("output")
    inputs = {v.name for v in read_interface(target.fmu).of_causality("input")}
    return [Connection(Endpoint(source.name, v.name), Endpoint(target.name, v.name))
            for v in outputs if v.name in inputs]


def controller_fmu(controller: str | Path, fmu_dir: Path) -> Path:
    """The FMU file of a built-in controller's name or of a controller given as a path.

    Raises
    ------
    ScenarioError
        For a name that is neither a built-in controller nor a path to an .fmu file.
    """
    if isinstance(controller, str) and controller in CONTROLLERS:
        return Path(fmu_dir) / CONTROLLERS[controller]
    path = Path(controller)
    if path.suffix.lower() != ".fmu":
        raise ScenarioError(f"unknown controller {str(controller)!r}; valid: "
                            f"{', '.join(CONTROLLERS)}, or the path of a controller .fmu")
    return path


def controller_label(controller: str | Path) -> str:
    """How runs, folders and tables name a controller: the built-in's name or the FMU's stem."""
    if isinstance(controller, str) and controller in CONTROLLERS:
        return controller
    return Path(controller).stem


def for_controller(values: dict, controller: str | Path, fmu_dir: Path) -> dict:
    """The controller parameters among `values` that are `controller`'s: a scenario (or a
    study's --set) serves every controller, so a name only another built-in controller has is
    that one's (IDA-PBC's kp_3, backstepping's c_1). A name that none has stays, for the checks
    to name."""
    def names(fmu: Path) -> set[str]:
        try:
            return set(read_interface(fmu).variables)
        except (InterfaceError, OSError):  # not built, or not readable: it claims nothing
            return set()

    mine_fmu = controller_fmu(controller, fmu_dir)
    mine = names(mine_fmu)
    others = [Path(fmu_dir) / f for f in CONTROLLERS.values()]
    theirs = set().union(*(names(f) for f in others if f.resolve() != mine_fmu.resolve()))
    return {n: v for n, v in values.items() if n in mine or n not in theirs}


def unwired_inputs(component: Component, connections: list[Connection],
                   offered: list[str]) -> list[str]:
    """One problem per input of `component` that no connection feeds."""
    fed = {c.target.variable for c in connections if c.target.component == component.name}
    inputs = [v.name for v in read_interface(component.fmu).of_causality("input")]
    return [f"{component.name} input {name!r} is fed by no signal of the loop, which offers "
            f"{', '.join(offered)}" for name in inputs if name not in fed]


def default_fmu_dir() -> Path:
    """Where the project's FMUs are when no folder is given.

    Returns
    -------
    Path
        `$QUADCOSIM_FMU_DIR` if set, else the `fmus/` folder of the source tree this package
        runs from (an editable install, as `make` makes), else `fmus` in the working directory.
    """
    if os.environ.get("QUADCOSIM_FMU_DIR"):
        return Path(os.environ["QUADCOSIM_FMU_DIR"])
    tree = Path(__file__).resolve().parents[3]
    return tree / "fmus" if (tree / "pyproject.toml").exists() else Path("fmus")


FMI3_FOLDER = "fmi3"  # the FMI 3.0 set, beside the FMI 2.0 one (`make fmus`, `--fmi 3`)


def closed_loop(scenario: Scenario, fmu_dir: Path | None = None,
                controller: str | None = None) -> System:
    """The study's block diagram as a System.

    Parameters
    ----------
    scenario : Scenario
        The scenario (`load_scenario()` gives the paper's).
    fmu_dir : Path, optional
        The folder of the built FMUs; default `default_fmu_dir()`.
    controller : str or Path, optional
        One of CONTROLLERS, or the path of a controller FMU that speaks the loop's signal
        names; default the scenario's.

    Returns
    -------
    System
        Reference, controller, plant and disturbance, wired by signal name.

    Raises
    ------
    ScenarioError
        For an unknown controller, a missing FMU, or a controller whose inputs the loop does
        not feed (or that leaves a plant input unfed), each named.
    """
    fmu_dir = default_fmu_dir() if fmu_dir is None else fmu_dir
    controller = controller or scenario.controller
    fmu_dir = Path(fmu_dir)
    files = {**{n: fmu_dir / f for n, f in BLOCKS.items()},
             "controller": controller_fmu(controller, fmu_dir)}
    components = {name: Component(name, file, dict(scenario.parameters.get(name, {})))
                  for name, file in files.items()}
    missing = [str(c.fmu) for c in components.values() if not Path(c.fmu).exists()]
    if missing:
        raise ScenarioError(f"FMU file(s) {', '.join(missing)} do not exist "
                            f"({fmu_build_advice()})")
    ctrl = components["controller"]
    ctrl.parameters = for_controller(ctrl.parameters, controller, fmu_dir)
    ref, ctrl, plant, dist = (components[n] for n in ("reference", "controller", "plant",
                                                       "disturbance"))
    try:
        connections = (wire_by_name(ref, ctrl) + wire_by_name(plant, ctrl)
                       + wire_by_name(ctrl, plant))
        offered = [v.name for block in (ref, plant)
                   for v in read_interface(block.fmu).of_causality("output")]
        problems = unwired_inputs(ctrl, connections, offered)
        problems += unwired_inputs(plant, connections + [
            Connection(Endpoint("disturbance", a), Endpoint("plant", b))
            for a, b in PULSE_WIRING], ["Omega2_1..4 from the controller"])
    except InterfaceError as error:
        raise ScenarioError(f"{error} (to rebuild the project's FMUs: "
                            f"{fmu_build_advice()})") from None
    if problems:
        raise ScenarioError(f"controller {ctrl.fmu} does not fit the loop:\n  - "
                            + "\n  - ".join(problems))
    connections += [Connection(Endpoint("disturbance", a), Endpoint("plant", b))
                    for a, b in PULSE_WIRING]
    return System([ref, ctrl, plant, dist], connections, scenario.experiment,
                  name=f"{scenario.name}_{controller_label(controller)}")
