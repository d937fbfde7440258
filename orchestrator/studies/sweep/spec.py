"""A sweep's specification: what varies, how, and the runs it expands to.

A sweep is a product of dimensions. Each dimension gives one or more `inst.param` names a
sequence of values that move together:

- a grid dimension: one parameter, listed values (`--vary plant.m=2,2.5`) or an evenly spaced
  range (`--vary plant.x0=-2:2:11`, start:stop:count, both ends included);
- a zipped dimension: several parameters of equal-length lists, paired element by element;
- a random dimension: N samples of one or more parameters drawn together, uniform or normal,
  from the dimension's own seed (Python's `random.Random`, so the draws are the same on every
  platform and version);
- the replicate dimension (`"seeds": N`): N noise seeds of the plant (see `derived_seed`).

`controller.<name>` goes to each controller that has the parameter, as `quadcosim study`'s
`--set` does: for a controller without it, that parameter is not part of its runs (a dimension
left with no parameter for it collapses to one point), so a gain map of IDA-PBC does not run
backstepping once per gain value.

Runs are numbered in a fixed order (controllers in the order given, then the product of the
dimensions, the last fastest), so a run id names the same run in every expansion of the spec:
what `--resume` relies on. The `point` of a run numbers its values of the parameters that are
not the controllers' own: two runs of one point, one per controller, are paired (same plant,
same noise seed, same start).
"""

import difflib
import hashlib
import itertools
import json
import math
import random
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

from quadcosim.advice import fmu_build_advice
from quadcosim.errors import SetupError
from quadcosim.orchestrator.engine.checks import substep_problems
from quadcosim.orchestrator.engine.inputs import parse_double, parse_integer, parse_value
from quadcosim.orchestrator.engine.interface import InterfaceError, Variable, read_interface
from quadcosim.orchestrator.engine.system import Component, value_problem
from quadcosim.orchestrator.studies.scenarios import (
    BLOCKS,
    CONTROLLERS,
    DEFAULT_BLOCKS,
    PAPER,
    ScenarioError,
    closed_loop,
    controller_fmu,
    controller_label,
    load_scenario,
    mapping_problems,
)
from quadcosim.orchestrator.studies.scenarios.blocks import block_fmu, is_built_in

RUN_LIMIT = 100_000  # more runs than this need --yes-large: a typo in a count is caught early
SEED_PARAMETER = "plant.noise_seed"
SEED_RANGE = 2**31 - 1  # derived seeds lie in [0, 2^31 - 2]: a non-negative fmi2Integer
SPEC_KEYS = {"controller", "scenario", "stop_time", "seed", "seeds", "set", "grid", "zip",
             "random", *DEFAULT_BLOCKS, "mapping"}
RANDOM_KEYS = {"samples", "seed", "parameters"}
MAX_SUBSTEP_PROBLEMS = 3  # of one component's sub-step rules, named; the others are counted
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std")}


class SweepSpecError(SetupError):
    """A sweep specification that cannot run: every problem found, listed in one message.

    Parameters
    ----------
    problems : list of str
        One sentence per problem, each naming the offender and what would be valid.
    """

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("the sweep cannot run as specified:\n" + "\n".join(
            f"  - {p}" for p in self.problems))

    def __reduce__(self):
        return type(self), (self.problems,)


@dataclass(frozen=True)
class Dimension:
    """Values that move together: `columns[i]` of every row are the values of `names[i]`.

    Parameters
    ----------
    kind : str
        "grid", "zip", "random" or "seeds" (how the values were given).
    names : tuple of str
        The `inst.param` names this dimension sets.
    rows : tuple of tuple
        One tuple of values (in the order of `names`) per point of the dimension.
    """

    kind: str
    names: tuple[str, ...]
    rows: tuple[tuple, ...]

    def restricted(self, kept: set[str]) -> "Dimension":
        """The dimension over only the names in `kept` (one empty row when none is)."""
        keep = [i for i, n in enumerate(self.names) if n in kept]
        if not keep:
            return Dimension(self.kind, (), ((),))
        return Dimension(self.kind, tuple(self.names[i] for i in keep),
                         tuple(tuple(row[i] for i in keep) for row in self.rows))


@dataclass(frozen=True)
class RunPoint:
    """One run of a sweep.

    Parameters
    ----------
    run_id : int
        Its number in the sweep's fixed order (0, 1, ...).
    point : int
        The number of its values of the shared (non-controller) parameters: the pairing key.
    controller : str
        "idapbc" or "backstepping".
    values : dict
        Every varied `inst.param` that applies to this controller, with its value.
    seed : int
        The plant's noise seed as run.
    """

    run_id: int
    point: int
    controller: str
    values: dict
    seed: int


@dataclass
class SweepSpec:
    """A validated sweep (build it with `build_spec`).

    Parameters
    ----------
    controllers : tuple of str
        The controllers, in run order.
    scenario : Path
        The scenario file of every run.
    stop_time : float or None
        Overrides the scenario's stop time when given.
    fixed : dict
        `inst.param` values set in every run (`--set`, the spec's "set").
    dimensions : list of Dimension
        The varied dimensions, in product order (the last fastest).
    base_seed : int
        The seed the replicate dimension's noise seeds are derived from.
    fmu_dir : Path
        Where the FMUs are.
    source : dict
        The specification as given (JSON-able), kept in sweep.json.
    blocks : dict of str to str
        "plant", "reference", "disturbance" -> a built-in name or an FMU path, for every run.
    mappings : dict of str to str
        Block (or a controller's label) -> its mapping file, for every run.
    """

    controllers: tuple[str, ...]
    scenario: Path
    stop_time: float | None
    fixed: dict
    dimensions: list[Dimension]
    base_seed: int
    fmu_dir: Path
    source: dict = field(default_factory=dict)
    scenario_seed: int = 1
    controller_parameters: dict[str, set[str]] = field(default_factory=dict)
    blocks: dict[str, str] = field(default_factory=dict)
    mappings: dict[str, str] = field(default_factory=dict)

    @property
    def varied(self) -> list[str]:
        """Every varied `inst.param`, in dimension order (the columns of runs.csv)."""
        return [n for d in self.dimensions for n in d.names]

    def applies(self, controller: str) -> set[str]:
        """The varied names that `controller`'s runs set."""
        own = self.controller_parameters.get(controller, set())
        return {n for n in self.varied
                if not n.startswith("controller.") or n.split(".", 1)[1] in own}

    def dimensions_of(self, controller: str) -> list[Dimension]:
        kept = self.applies(controller)
        return [d.restricted(kept) for d in self.dimensions]

    def run_count(self) -> int:
        """How many runs the sweep holds, counted without expanding it."""
        return sum(math.prod(len(d.rows) for d in self.dimensions_of(c))
                   for c in self.controllers)

    def runs(self) -> Iterator[RunPoint]:
        """Every run, in run-id order (lazily: a large sweep is never held in memory)."""
        shared = {n for n in self.varied if not n.startswith("controller.")}
        shared_sizes = [len(d.restricted(shared).rows) for d in self.dimensions]
        run_id = 0
        for controller in self.controllers:
            dimensions = self.dimensions_of(controller)
            # A dimension's row index is its shared index too, unless the dimension is the
            # controllers' alone (then it has one shared row).
            for indices in itertools.product(*(range(len(d.rows)) for d in dimensions)):
                values = {}
                for d, i in zip(dimensions, indices):
                    values.update(zip(d.names, d.rows[i]))
                point = 0
                for i, size in zip(indices, shared_sizes):
                    point = point * size + (i if size > 1 else 0)
                seed = int(values.get(SEED_PARAMETER, self.fixed.get(SEED_PARAMETER,
                                                                     self.scenario_seed)))
                yield RunPoint(run_id, point, controller, values, seed)
                run_id += 1

    def overrides(self, run: RunPoint) -> dict:
        """The `inst.param` values of one run: the fixed ones, then its varied ones."""
        return {**self.fixed, **run.values}


def derived_seed(base_seed: int, replicate: int) -> int:
    """The plant noise seed of replicate `replicate` of a sweep with seed `base_seed`: the
    first 8 bytes of SHA-256("quadcosim-sweep:<base_seed>:<replicate>") as a big-endian
    integer, modulo 2^31 - 1. Stable across machines and versions, and seeds of neighbouring
    replicates are unrelated numbers (not 1, 2, 3 of one generator)."""
    digest = hashlib.sha256(f"quadcosim-sweep:{base_seed}:{replicate}".encode()).digest()
    return int.from_bytes(digest[:8], "big") % SEED_RANGE


def parse_values(text: str) -> list:
    """`--vary`'s right-hand side: 'start:stop:count' (an evenly spaced range, both ends in)
    or 'v1,v2,...' (numbers, true/false, or text). Raises ValueError saying what is wrong."""
    if ":" in text and "," not in text:
        parts = [part.strip() for part in text.split(":")]
        if len(parts) != 3:
            raise ValueError(f"a range is start:stop:count, three fields; {text!r} has "
                             f"{len(parts)} (e.g. 2:3:5 for 2, 2.25, ..., 3)")
        start, stop = (_number(p, "start:stop:count", what) for p, what in
                       zip(parts, ("start", "stop")))
        return evenly_spaced(start, stop, _count(parts[2]))
    return [parse_value(item) for item in text.split(",") if item.strip()]


def _number(text: str, form: str, what: str) -> float:
    try:
        return parse_double(text)
    except ValueError:
        raise ValueError(f"the {what} {text!r} of {form} is not a number") from None


def _count(text: str) -> int:
    try:
        count = parse_integer(text)
    except ValueError:
        raise ValueError(f"the count {text!r} of start:stop:count must be a whole number") \
            from None
    if count < 0:
        raise ValueError(f"the count {text!r} of start:stop:count must be a whole number")
    return count


def _json_number(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"the {what} {value!r} is not a number (a JSON number, unquoted)")
    return value


def evenly_spaced(start: float, stop: float, count: int) -> list[float]:
    """`count` values from `start` to `stop`, both included (start alone when count is 1)."""
    if count == 1:
        return [start]
    return [start + (stop - start) * i / (count - 1) for i in range(count)]


def parse_vary(items: list[str]) -> dict[str, list]:
    """`--vary inst.param=values` options as {name: values}; SweepSpecError lists every bad
    one."""
    grid, problems = {}, []
    for item in items:
        name, eq, text = item.partition("=")
        name = name.strip()
        if not eq or "." not in name:
            problems.append(f"--vary {item!r}: write inst.param=v1,v2,... or "
                            "inst.param=start:stop:count, e.g. --vary plant.m=2,2.5")
            continue
        if name in grid:
            problems.append(f"--vary {name} is given twice; give its values once")
            continue
        try:
            grid[name] = parse_values(text)
        except ValueError as error:
            problems.append(f"--vary {item!r}: {error}")
    if problems:
        raise SweepSpecError(problems)
    return grid


def load_spec_file(path: Path) -> dict:
    """A spec file's JSON object; SweepSpecError when it cannot be read as one."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SweepSpecError([f"spec file {path} does not exist"]) from None
    except IsADirectoryError:
        raise SweepSpecError([f"spec {path} is a folder; give a .json file"]) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise SweepSpecError([f"{path}: not valid JSON ({error})"]) from None
    if not isinstance(data, dict):
        raise SweepSpecError([f"{path}: holds a JSON {type(data).__name__}; a sweep spec is "
                              f"an object with keys {', '.join(sorted(SPEC_KEYS))}"])
    if isinstance(data.get("scenario"), str):  # relative to the spec file, as a user expects
        data["scenario"] = str(path.parent / data["scenario"])
    return data


def build_spec(data: dict, fmu_dir: Path = Path("fmus"), limit: int = RUN_LIMIT,
               confirmed: bool = False) -> SweepSpec:
    """The validated sweep of a spec object (a spec file's content, with the command line's
    options merged in: `merge_options`).

    Parameters
    ----------
    data : dict
        The spec (see docs/sweeps.md for its keys).
    fmu_dir : Path
        Where the FMUs are; the parameters are checked against their modelDescription.
    limit : int
        The largest number of runs accepted without `confirmed`.
    confirmed : bool
        Accept more than `limit` runs (`--yes-large`).

    Returns
    -------
    SweepSpec

    Raises
    ------
    SweepSpecError
        Listing every problem: unknown keys or parameters, values of the wrong type or outside
        an FMU's declared range, a plant sub-step longer than its rotor lag in some run (an
        FMU's sub-step rule), empty dimensions, a parameter in two dimensions, too many runs.
    """
    problems = [f"unknown key {k!r}; valid: {', '.join(sorted(SPEC_KEYS))}"
                for k in sorted(set(data) - SPEC_KEYS)]
    controllers = _controllers(data.get("controller", "both"), problems)
    scenario_path = Path(data.get("scenario") or PAPER)
    scenario_seed, scenario = 1, None
    try:
        scenario = load_scenario(scenario_path)
        scenario_seed = scenario.parameters.get("plant", {}).get("noise_seed", scenario_seed)
    except ScenarioError as error:
        problems.append(str(error))
    blocks, mappings = _block_choices(data, problems)
    if scenario is not None:
        blocks = {**scenario.blocks, **blocks}
        mappings = {**scenario.mappings, **mappings}
    problems += mapping_problems(mappings, controllers)
    stop = data.get("stop_time")
    if stop is not None and not (_is_number(stop) and stop > 0):
        problems.append(f"stop_time {stop!r} must be a positive number of seconds")
    base_seed = data.get("seed", 0)
    if not _is_whole(base_seed):
        problems.append(f"seed {base_seed!r} must be a whole number")
        base_seed = 0
    catalog = _Catalog(Path(fmu_dir), controllers, problems, blocks)
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        problems.append(f"'set' must be an object {{inst.param: value}}, got {fixed!r}")
        fixed = {}
    for name, value in fixed.items():
        catalog.check(name, [value], "set", problems)
    dimensions = _dimensions(data, int(base_seed), problems)
    seen: dict[str, str] = {}
    for d in dimensions:
        for i, name in enumerate(d.names):
            if name in seen:
                problems.append(f"{name} is varied twice ({seen[name]} and {d.kind}); vary "
                                "each parameter in one dimension")
            seen.setdefault(name, d.kind)
            if name in fixed:
                problems.append(f"{name} is both set (fixed) and varied; leave out one")
            catalog.check(name, [row[i] for row in d.rows], d.kind, problems)
    if not problems:
        fixed = {n: catalog.typed(n, v) for n, v in fixed.items()}
        dimensions = [Dimension(d.kind, d.names, tuple(
            tuple(catalog.typed(n, v) for n, v in zip(d.names, row)) for row in d.rows))
            for d in dimensions]
    if not problems and scenario is not None:
        problems += _loop_problems(replace(scenario, blocks=blocks, mappings=mappings),
                                   Path(fmu_dir), controllers)
    spec = SweepSpec(controllers, scenario_path, stop, dict(fixed), dimensions,
                     int(base_seed), Path(fmu_dir), _plain_source(data), int(scenario_seed),
                     catalog.controller_parameters, blocks, mappings)
    if not problems and scenario is not None:
        problems += _substep_problems(spec, replace(scenario, blocks=blocks, mappings=mappings))
    if not problems and controllers:
        count = spec.run_count()
        if count > limit and not confirmed:
            problems.append(f"the sweep holds {count:,} runs, more than the limit of "
                            f"{limit:,}: pass --yes-large to run it anyway")
    if problems:
        raise SweepSpecError(problems)
    return spec


def _block_choices(data: dict, problems: list[str]) -> tuple[dict[str, str], dict[str, str]]:
    """The spec's "plant", "reference", "disturbance" and "mapping", FMU and mapping paths
    made absolute (the runs may work in another folder)."""
    blocks = {}
    for role in DEFAULT_BLOCKS:
        choice = data.get(role)
        if choice is None:
            continue
        if not isinstance(choice, str) or not (is_built_in(role, choice)
                                               or choice.lower().endswith(".fmu")):
            problems.append(f"{role} {choice!r} is neither a built-in {role} "
                            f"({DEFAULT_BLOCKS[role]}) nor the path of a {role} .fmu")
            continue
        blocks[role] = choice if is_built_in(role, choice) else str(Path(choice).resolve())
    mapping = data.get("mapping", {})
    if not isinstance(mapping, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                                for k, v in mapping.items()):
        problems.append(f"'mapping' must be an object {{block: mapping file}}, got {mapping!r}")
        mapping = {}
    return blocks, {k: str(Path(v).resolve()) for k, v in mapping.items()}


def _loop_problems(scenario, fmu_dir: Path, controllers: tuple[str, ...]) -> list[str]:
    """Why the loop of a controller cannot be wired (its blocks, its mappings), by controller."""
    problems = []
    for controller in controllers:
        try:
            closed_loop(scenario, fmu_dir, controller)
        except ScenarioError as error:
            problems.append(f"{controller_label(controller)} loop: {error}")
    return problems


def _substep_problems(spec: SweepSpec, scenario) -> list[str]:
    """The sub-step rules of the loops' FMUs (engine.checks.substep_problems: the plant's
    n_substeps and tau_rotor against the step) for every combination of values the sweep's
    runs give the parameters a rule relates; each problem once, with the loops it is in,
    the first MAX_SUBSTEP_PROBLEMS of a component named and the others counted."""
    loops: dict[str, list[str]] = {}
    for controller in spec.controllers:
        system = closed_loop(scenario, spec.fmu_dir, controller)
        for component in system.components:
            found = _component_substep_problems(spec, controller, component,
                                                scenario.experiment.step)
            for why in found:
                loops.setdefault(why, []).append(controller_label(controller))
    return [f"{', '.join(labels)} loop{'s' if len(labels) > 1 else ''}: {why}"
            for why, labels in loops.items()]


def _component_substep_problems(spec: SweepSpec, controller: str, component: Component,
                                step: float) -> list[str]:
    """One component's part of _substep_problems, in one loop."""
    interface = read_interface(component.fmu)
    prefix = f"{component.name}."
    related = {prefix + name for rule in interface.substep_rules
               for name in (rule.substeps, rule.lag)}
    if not related:
        return []
    given = {**component.parameters, **{name.removeprefix(prefix): value
                                        for name, value in spec.fixed.items()
                                        if name.startswith(prefix)}}
    base = interface.parameters_as_run(given)
    dimensions = [d.restricted(related) for d in spec.dimensions_of(controller)]
    found: dict[str, None] = {}
    for rows in itertools.product(*(dict.fromkeys(d.rows) for d in dimensions)):
        values = dict(base)
        for d, row in zip(dimensions, rows):
            values.update((name.removeprefix(prefix), v) for name, v in zip(d.names, row))
        found.update(dict.fromkeys(substep_problems(interface, step, values, prefix)))
    named = list(found)[:MAX_SUBSTEP_PROBLEMS]
    if len(found) > len(named):
        more = len(found) - len(named)
        named.append(f"and {more} more combination{'s' if more > 1 else ''} of "
                     f"{', '.join(sorted(related))} in the sweep's runs that do not fit")
    return named


def _plain_source(data: dict) -> dict:
    return json.loads(json.dumps(data, default=str))


def _controllers(choice, problems: list[str]) -> tuple[str, ...]:
    """The controllers of `choice`: "both", a built-in's name, the path of a controller .fmu,
    several of these separated by commas, or a list of them; in the order given, once each."""
    items = choice if isinstance(choice, list) else [choice]
    if not all(isinstance(item, str) for item in items):
        problems.append(f"controller {choice!r}: give a name, an .fmu path or a list of them")
        return ()
    named = [part.strip() for item in items for part in item.split(",") if part.strip()]
    chosen = tuple(dict.fromkeys(c for part in named
                                 for c in (CONTROLLERS if part == "both" else (part,))))
    unknown = [c for c in chosen if c not in CONTROLLERS and not c.lower().endswith(".fmu")]
    problems += [f"controller {c!r} is not one of {', '.join([*CONTROLLERS, 'both'])}, nor "
                 "the path of a controller .fmu" for c in unknown]
    if not chosen:
        problems.append(f"controller {choice!r} names no controller")
    labels = [controller_label(c) for c in chosen]
    if len(set(labels)) < len(labels):
        problems.append(f"controllers {', '.join(chosen)}: two share the name "
                        f"{', '.join(sorted({x for x in labels if labels.count(x) > 1}))} in "
                        "runs.csv and the report; rename one FMU")
    return () if unknown else chosen


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(
        value)


def _is_whole(value) -> bool:
    return _is_number(value) and value == int(value)


def _dimensions(data: dict, base_seed: int, problems: list[str]) -> list[Dimension]:
    dimensions = []
    grid = data.get("grid", {})
    if not isinstance(grid, dict):
        problems.append(f"'grid' must be an object {{inst.param: values}}, got {grid!r}")
        grid = {}
    for name, values in grid.items():
        values = _listed(name, values, "grid", problems)
        if values is not None:
            dimensions.append(Dimension("grid", (name,), tuple((v,) for v in values)))
    zips = data.get("zip", [])
    for group in zips if isinstance(zips, list) else [zips]:
        dimension = _zipped(group, problems)
        if dimension is not None:
            dimensions.append(dimension)
    draws = data.get("random", [])
    for group in draws if isinstance(draws, list) else [draws]:
        dimension = _random(group, problems)
        if dimension is not None:
            dimensions.append(dimension)
    if "seeds" in data:
        seeds = data["seeds"]
        if not (_is_whole(seeds) and seeds >= 1):
            problems.append(f"seeds {seeds!r} must be a whole number of replicates, at least 1")
        else:
            dimensions.append(Dimension("seeds", (SEED_PARAMETER,), tuple(
                (derived_seed(base_seed, i),) for i in range(int(seeds)))))
    return dimensions


def _listed(name: str, values, kind: str, problems: list[str]) -> list | None:
    """A dimension's values: a list, or a 'start:stop:count' / {start, stop, count} range."""
    try:
        if isinstance(values, str):
            values = parse_values(values)
        elif isinstance(values, dict) and set(values) == {"start", "stop", "count"}:
            start, stop, count = (_json_number(values[k], k) for k in ("start", "stop", "count"))
            if count != int(count) or count < 0:
                raise ValueError(f"the count {count!r} must be a whole number")
            values = evenly_spaced(float(start), float(stop), int(count))
    except (TypeError, ValueError) as error:
        problems.append(f"{kind} {name}: {error}")
        return None
    if not isinstance(values, list):
        problems.append(f"{kind} {name}: give a list of values, 'start:stop:count' or "
                        f"{{start, stop, count}}, not {values!r}")
        return None
    if not values:
        problems.append(f"{kind} {name} is an empty dimension: give it at least one value")
        return None
    return values


def _zipped(group, problems: list[str]) -> Dimension | None:
    if not isinstance(group, dict) or not group:
        problems.append(f"a 'zip' entry must be an object {{inst.param: values}} of "
                        f"equal-length lists, got {group!r}")
        return None
    columns = {n: _listed(n, v, "zip", problems) for n, v in group.items()}
    if any(v is None for v in columns.values()):
        return None
    lengths = {n: len(v) for n, v in columns.items()}
    if len(set(lengths.values())) > 1:
        problems.append(f"zip {', '.join(columns)}: the lists differ in length "
                        f"({', '.join(f'{n}: {k}' for n, k in lengths.items())}); zipped "
                        "values go in pairs, so give each the same number")
        return None
    return Dimension("zip", tuple(columns), tuple(zip(*columns.values())))


def _random(group, problems: list[str]) -> Dimension | None:
    if not isinstance(group, dict) or set(group) - RANDOM_KEYS:
        problems.append(f"a 'random' entry is an object with keys {', '.join(sorted(RANDOM_KEYS))}"
                        f", got {group!r}")
        return None
    samples, seed, parameters = group.get("samples"), group.get("seed"), group.get("parameters")
    found = len(problems)
    if not (_is_whole(samples) and samples >= 0):
        problems.append(f"random: samples {samples!r} must be a whole number")
    elif samples == 0:
        problems.append("random: samples 0 is an empty dimension; draw at least one")
    if not _is_whole(seed):
        problems.append(f"random: seed {seed!r} must be a whole number (the draws' own seed, "
                        "for a reproducible sweep)")
    if not isinstance(parameters, dict) or not parameters:
        problems.append("random: 'parameters' must map inst.param to {\"uniform\": [low, high]}"
                        " or {\"normal\": [mean, std]}")
        parameters = {}
    laws = {name: _law(name, law, problems) for name, law in parameters.items()}
    if len(problems) > found:
        return None
    generator = random.Random(int(seed))
    rows = tuple(tuple(draw(generator) for draw in laws.values()) for _ in range(int(samples)))
    return Dimension("random", tuple(laws), rows)


def _law(name: str, law, problems: list[str]):
    """A draw function for {"uniform": [low, high]} or {"normal": [mean, std]}."""
    if isinstance(law, dict) and len(law) == 1:
        (kind, arguments), = law.items()
        if (kind in DISTRIBUTIONS and isinstance(arguments, list) and len(arguments) == 2
                and all(_is_number(a) for a in arguments)):
            first, second = (float(a) for a in arguments)
            if kind == "uniform" and first <= second:
                return lambda generator: generator.uniform(first, second)
            if kind == "normal" and second >= 0:
                return lambda generator: generator.normalvariate(first, second)
    problems.append(f"random {name}: {law!r} is not a distribution; give {{\"uniform\": "
                    "[low, high]} (low <= high) or {\"normal\": [mean, std]} (std >= 0)")
    return None


def _has_parameter(fmu: Path, parameter: str) -> bool:
    try:
        return parameter in read_interface(fmu).variables
    except InterfaceError:
        return False


class _Catalog:
    """The parameters of the FMUs a sweep runs, read from their modelDescription."""

    def __init__(self, fmu_dir: Path, controllers: tuple[str, ...], problems: list[str],
                 blocks: dict[str, str]):
        self.controllers, self.fmu_dir = controllers, fmu_dir
        self.interfaces = {}
        self.files = {**{role: block_fmu(role, blocks.get(role, DEFAULT_BLOCKS[role]), fmu_dir)
                         for role in BLOCKS},
                      **{c: controller_fmu(c, fmu_dir) for c in controllers}}
        for name, path in self.files.items():
            try:
                interface = read_interface(path)
            except InterfaceError as error:
                built_in = name in CONTROLLERS or name in BLOCKS and is_built_in(
                    name, blocks.get(name, DEFAULT_BLOCKS[name]))
                problems.append(f"{error} ({fmu_build_advice()})" if built_in
                                else f"controller {name}: {error}")
                continue
            self.interfaces[name] = {v.name: v for v in interface.of_causality("parameter")}
        self.controller_parameters = {c: set(self.interfaces.get(c, {}))
                                      for c in controllers}

    def variables(self, name: str) -> tuple[list[Variable], str | None]:
        """The variables `name` sets (one per controller that has it), or why none."""
        instance, _, parameter = name.partition(".")
        owners = list(self.controllers) if instance == "controller" else [instance]
        if instance != "controller" and instance not in BLOCKS:
            return [], (f"{name}: no instance {instance!r}; valid: "
                        f"{', '.join(['controller', *BLOCKS])}")
        found = [self.interfaces[o][parameter] for o in owners
                 if parameter in self.interfaces.get(o, {})]
        if found or not all(o in self.interfaces for o in owners):
            return found, None  # an unreadable FMU was reported already
        known = sorted({p for o in owners for p in self.interfaces[o]})
        close = difflib.get_close_matches(parameter, known, n=3)
        hint = (f"; did you mean {', '.join(close)}?" if close
                else f"; valid: {', '.join(known)}")
        where = " or ".join(self.files[o].name for o in owners)
        others = [c for c in CONTROLLERS if c not in owners and instance == "controller"
                  and _has_parameter(self.fmu_dir / CONTROLLERS[c], parameter)]
        if others:
            hint = f" (it is {others[0]}'s: choose --controller {others[0]} or both)"
        return [], f"{name} is not a parameter of {where}{hint}"

    def typed(self, name: str, value):
        """`value` as the FMU's type has it: a whole float of an Integer parameter as an int
        (a range's 1.0 is seed 1, and runs.csv says 1)."""
        variables, _ = self.variables(name)
        if not variables or isinstance(value, bool):
            return value
        if variables[0].type in ("Integer", "Enumeration") and isinstance(value, float):
            return int(value)
        return float(value) if variables[0].type == "Real" else value

    def check(self, name: str, values: list, kind: str, problems: list[str]) -> None:
        if not isinstance(name, str) or "." not in name:
            problems.append(f"{kind} {name!r}: write inst.param, e.g. plant.m")
            return
        variables, why = self.variables(name)
        if why:
            problems.append(why)
        for variable in variables:
            shown = set()
            for value in values:
                problem = value_problem(value, variable.type) or (
                    variable.bound_problem(value) if variable.type != "Boolean" else None)
                if problem and problem not in shown:
                    shown.add(problem)
                    problems.append(f"{kind} {name} = {value!r} {problem}"
                                    + (f" (valid: {variable.range_text})"
                                       if variable.range_text and "(valid:" not in problem
                                       else ""))
