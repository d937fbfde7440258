"""The study's closed loops: the block diagram in code, its settings in an editable JSON file.

reference -> controller -> plant, plant state fed back to the controller, force pulses into
the plant's disturbance inputs. Signals are wired by name from the FMUs' own interfaces (the
blocks share one vocabulary), so the orchestrator needs no import of the blocks. Any block may
be an FMU of one's own, given by path, its names fitted to the loop's by a mapping file
(scenarios.blocks).
"""

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from quadcosim.advice import fmu_build_advice
from quadcosim.errors import SetupError
from quadcosim.orchestrator.engine.inputs import file_problem, is_double, looks_numeric
from quadcosim.orchestrator.engine.interface import InterfaceError, read_interface
from quadcosim.orchestrator.engine.schedule import ALGORITHMS
from quadcosim.orchestrator.engine.system import Component, Experiment, System
from quadcosim.orchestrator.studies.scenarios.blocks import (
    BUILT_IN,
    CONTROLLERS,
    DEFAULT_BLOCKS,
    ROLES,
    BlockError,
    block_fmu,
    is_built_in,
    loop_columns,
    wire_loop,
)

PAPER = Path(__file__).with_name("paper.json")
LABELS = {"idapbc": "IDA-PBC", "backstepping": "backstepping"}  # as tables and figures say
BLOCKS = {"reference": "ReferenceTrajectory.fmu", "plant": "QuadrotorPlant.fmu",
          "disturbance": "ForcePulses.fmu"}
MAX_SCENARIO_BYTES = 1 << 20  # a scenario is a page of settings; more is not one
SCENARIO_KEYS = {"name", "description", "controller", "algorithm", "experiment",
                 "output_interval", "parameters", *DEFAULT_BLOCKS, "mapping"}


def pulse_onsets(disturbance: dict, experiment: Experiment) -> list[tuple[str, float]]:
    """(axis, onset) of every force pulse the disturbance's parameters start within the run, in
    time order; none when its amplitude or width is 0."""
    if disturbance.get("amplitude", 0.0) == 0 or disturbance.get("width", 0.0) == 0:
        return []
    onsets = [(axis, float(disturbance[f"t_{axis}"])) for axis in "xyz"
              if f"t_{axis}" in disturbance]  # a foreign disturbance may declare fewer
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
        The default controller of `closed_loop`, one of CONTROLLERS or the path of a
        controller FMU; default "idapbc".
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
    blocks : dict of str to str
        "reference", "plant", "disturbance" -> a built-in name or an FMU path (default: the
        project's own, DEFAULT_BLOCKS).
    mappings : dict of str to str
        Block -> the mapping file that fits its FMU's names to the loop's.
    """

    name: str
    controller: str = "idapbc"
    algorithm: str = "gauss-seidel"
    experiment: Experiment = field(default_factory=Experiment)
    output_interval: float = 0.01
    parameters: dict[str, dict] = field(default_factory=dict)
    description: str = ""
    blocks: dict[str, str] = field(default_factory=dict)
    mappings: dict[str, str] = field(default_factory=dict)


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
    def beside(choice: str, role: str) -> str:
        """A file named in the scenario, relative to the scenario's folder."""
        return choice if is_built_in(role, choice) else str(path.parent / choice)

    return Scenario(
        name=data.get("name", path.stem),
        controller=beside(data.get("controller", "idapbc"), "controller"),
        algorithm=data.get("algorithm", "gauss-seidel"),
        experiment=Experiment(**{k: float(v) for k, v in data.get("experiment", {}).items()}),
        output_interval=float(data.get("output_interval", 0.01)),
        parameters=data.get("parameters", {}), description=data.get("description", ""),
        blocks={role: beside(data[role], role) for role in DEFAULT_BLOCKS if role in data},
        mappings={role: str(path.parent / file)
                  for role, file in data.get("mapping", {}).items()})


def as_scenario(scenario: "Scenario | str | Path") -> Scenario:
    """A scenario given as itself or as its file (what a study's worker processes get).

    Parameters
    ----------
    scenario : Scenario, str or Path
        The scenario, or the path of its JSON file.

    Returns
    -------
    Scenario
        It, or `load_scenario` of the file.

    Raises
    ------
    ScenarioError
        As `load_scenario` does.
    """
    return scenario if isinstance(scenario, Scenario) else load_scenario(Path(scenario))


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
    if "algorithm" in data and (not isinstance(data["algorithm"], str)
                                or data["algorithm"] not in ALGORITHMS):
        problems.append(f"algorithm {data['algorithm']!r} is not one of {', '.join(ALGORITHMS)}")
    for role in ("controller", *DEFAULT_BLOCKS):
        choice = data.get(role)
        if choice is not None and not (isinstance(choice, str) and (
                is_built_in(role, choice) or choice.lower().endswith(".fmu"))):
            problems.append(f"{role} {choice!r} is not one of {', '.join(BUILT_IN[role])}, nor "
                            f"the path of a {role} .fmu")
    mapping = data.get("mapping", {})
    if not (isinstance(mapping, dict) and all(
            isinstance(key, str) and key.isidentifier() and isinstance(file, str)
            for key, file in mapping.items())):
        problems.append(f"'mapping' maps blocks ({', '.join(ROLES)}, or a controller FMU's "
                        f"stem) to mapping files (JSON, docs/your-controller.md); got "
                        f"{mapping!r}")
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
                controller: str | Path | None = None, blocks: dict | None = None,
                mappings: dict | None = None) -> System:
    """The study's block diagram as a System.

    Parameters
    ----------
    scenario : Scenario
        The scenario (`load_scenario()` gives the paper's).
    fmu_dir : Path, optional
        The folder of the built FMUs; default `default_fmu_dir()`.
    controller : str or Path, optional
        One of CONTROLLERS, or the path of a controller FMU; default the scenario's.
    blocks : dict of str to str or Path, optional
        "reference", "plant", "disturbance" -> a built-in name or an FMU path, over the
        scenario's choices (default: the project's own blocks).
    mappings : dict of str to Path, optional
        Block -> mapping file (JSON: its name -> the loop's name, optionally with gain and
        offset), over the scenario's.

    Returns
    -------
    System
        Reference, controller, plant and disturbance, wired by the loop's signal names.

    Raises
    ------
    ScenarioError
        For an unknown block, a missing FMU, a mapping that does not fit, or a block whose
        inputs the loop does not feed (or that leaves an input of another unfed), each named
        with the mapping entry that would fix it.
    """
    fmu_dir = Path(default_fmu_dir() if fmu_dir is None else fmu_dir)
    controller = controller or scenario.controller
    components, built_in, mappings = _blocks_of(scenario, fmu_dir, controller, blocks,
                                                mappings)
    ctrl = components["controller"]
    ctrl.parameters = for_controller(ctrl.parameters, controller, fmu_dir)
    try:
        connections = wire_loop(components, built_in, mappings, fmu_dir)
    except BlockError as error:
        raise ScenarioError(str(error)) from None
    except InterfaceError as error:
        raise ScenarioError(f"{error} (to rebuild the project's FMUs: "
                            f"{fmu_build_advice()})") from None
    return System([components[role] for role in ROLES], connections, scenario.experiment,
                  name=f"{scenario.name}_{controller_label(controller)}")


def _blocks_of(scenario: Scenario, fmu_dir: Path, controller: str | Path,
               blocks: dict | None, mappings: dict | None) -> tuple[dict, dict, dict]:
    """The loop's components by role, whether each is built in, and the mapping files."""
    choices = {**DEFAULT_BLOCKS, **scenario.blocks, **(blocks or {}), "controller": controller}
    try:
        files = {role: block_fmu(role, choices[role], fmu_dir) for role in ROLES}
    except BlockError as error:
        raise ScenarioError(str(error)) from None
    components = {role: Component(role, files[role], dict(scenario.parameters.get(role, {})))
                  for role in ROLES}
    built_in = {role: is_built_in(role, choices[role]) for role in ROLES}
    _refuse_missing(components, built_in)
    given = {**scenario.mappings, **(mappings or {})}
    return components, built_in, _mappings_of(given, controller, built_in)


def mapped_columns(scenario: Scenario, fmu_dir: Path,
                   controller: str | Path) -> dict[str, tuple[str, object]]:
    """The loop's signals a mapped block records under its own names (blocks.loop_columns):
    what a study adds to a run's results.csv so that its figures and metrics read them.

    Parameters
    ----------
    scenario : Scenario
        The scenario, with its blocks and mappings.
    fmu_dir : Path
        Where the built-in FMUs are.
    controller : str or Path
        The loop's controller.

    Returns
    -------
    dict
        Loop column -> (recorded column, LinearTransformation or None); empty without
        mapped outputs.
    """
    components, _, mappings = _blocks_of(scenario, Path(fmu_dir), controller, None, None)
    return loop_columns(components, mappings, Path(fmu_dir)) if mappings else {}


def _refuse_missing(components: dict[str, Component], built_in: dict[str, bool]) -> None:
    """ScenarioError naming the FMU files that are not there: the project's with how to build
    them, a block's given by path as a path to check."""
    gone = [r for r in ROLES if not Path(components[r].fmu).exists()]
    problems = [f"the {r} FMU {components[r].fmu} given by path does not exist; check the path"
                for r in gone if not built_in[r]]
    built = [Path(components[r].fmu) for r in gone if built_in[r]]
    if built:
        problems.append(f"FMU file(s) {', '.join(map(str, built))} do not exist "
                        f"({_built_in_advice(built[0].parent)})")
    if problems:
        raise ScenarioError("; ".join(problems))


def _built_in_advice(folder: Path) -> str:
    """How to get the project's FMUs into `folder`: `make fmus` builds the default folder only."""
    if folder.resolve() == default_fmu_dir().resolve():
        return fmu_build_advice()
    return (f"build them there with `python -m quadcosim.fmu_wrappers build --out {folder}` "
            "(`make fmus` builds the default folder, fmus/), or name the folder that holds "
            "them")


def mapping_problems(mappings: dict, controllers: Sequence[str | Path]) -> list[str]:
    """The keys of `mappings` that no block of the loops of `controllers` takes (a loop
    would leave such a mapping unused without a word).

    Parameters
    ----------
    mappings : dict
        Block or controller label -> mapping file (the scenario's and the options' merged).
    controllers : sequence of str or Path
        The controllers of the loops (a built-in's name or an FMU path).

    Returns
    -------
    list of str
        One problem per unused key, naming the keys that would be taken.
    """
    given = [c for c in controllers if not is_built_in("controller", c)]
    labels = [controller_label(c) for c in given]
    valid = [r for r in ROLES if r != "controller"]
    valid += (["controller"] if len(given) == 1 else []) + labels
    problems = []
    for key in mappings:
        if key in valid:
            continue
        if key == "controller" or key in CONTROLLERS:
            why = ("a built-in controller has the loop's names and takes no mapping" if not given
                   else "several controllers are given by path: name the one by its FMU's stem")
        else:
            why = "no block of the loop is named so"
        problems.append(f"mapping {key}={mappings[key]}: {why}; valid: {', '.join(valid)}")
    return problems


def _mappings_of(given: dict, controller: str | Path, built_in: dict[str, bool]) -> dict:
    """The mapping file of each block of this loop: a block's by its role, the controller's
    by its label (a study of several controllers names each by its FMU's stem) or, for a
    controller given by path, by the role; a built-in controller takes none."""
    mappings = {role: given[role] for role in ROLES if role in given and role != "controller"}
    label = controller_label(controller)
    if label in given and label not in ROLES:
        mappings["controller"] = given[label]
    elif "controller" in given and not built_in["controller"]:
        mappings["controller"] = given["controller"]
    return mappings
