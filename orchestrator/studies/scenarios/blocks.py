"""The paper loop's blocks by built-in name or by FMU path, and the mapping files that fit a
foreign block's names to the loop's.

The loop is reference -> controller -> plant, the plant's state fed back to the controller
and the disturbance into the plant (DIAGRAM). Its signals are those of the project's own
FMUs (docs/interfaces.md): what a role receives is what the built-in block of that role has
as inputs, what it provides is what the built-in block has as outputs that another role
receives. A block is wired by these names; a mapping renames a foreign block's variables to
them (its name -> the loop's name), optionally with a gain and an offset that become the
connection's linear transformation (the value that arrives = gain * value sent + offset,
whichever way the signal flows). Everything that does not fit is listed by name, with the
mapping entry that would fix it, before anything runs.
"""

import difflib
import json
import math
from dataclasses import dataclass
from pathlib import Path

from quadcosim.errors import SetupError
from quadcosim.orchestrator.engine.interface import FmuInterface, Variable, read_interface
from quadcosim.orchestrator.engine.system import (
    Component,
    Connection,
    Endpoint,
    LinearTransformation,
)

CONTROLLERS = {"idapbc": "IdaPbcController.fmu", "backstepping": "BacksteppingController.fmu"}
BUILT_IN = {
    "reference": {"trajectory": "ReferenceTrajectory.fmu"},
    "controller": CONTROLLERS,
    "plant": {"quadrotor": "QuadrotorPlant.fmu"},
    "disturbance": {"pulses": "ForcePulses.fmu"},
}
DEFAULT_BLOCKS = {"reference": "trajectory", "plant": "quadrotor", "disturbance": "pulses"}
ROLES = ("reference", "controller", "plant", "disturbance")  # the System's component order
DIAGRAM = (("reference", "controller"), ("plant", "controller"), ("controller", "plant"),
           ("disturbance", "plant"))  # (source, target), in the order the loop is wired
# The built-in pulses name their forces by axis; the loop's names are the plant's inputs.
PULSE_WIRING = (("F_x", "F_dist_x"), ("F_y", "F_dist_y"), ("F_z", "F_dist_z"))
BUILT_IN_MAPPING = {"disturbance": {a: b for a, b in PULSE_WIRING}}
ENTRY_KEYS = {"to", "gain", "offset"}
MAX_MAPPING_BYTES = 1 << 20  # a mapping is a page of names


class BlockError(SetupError):
    """A block, a mapping file or a loop that does not fit, every problem listed."""


@dataclass(frozen=True)
class MapEntry:
    """One entry of a mapping: the loop's signal a foreign variable stands for.

    Parameters
    ----------
    signal : str
        The loop's name.
    transformation : LinearTransformation or None
        The gain and offset given (None: passed on as it is).
    """

    signal: str
    transformation: LinearTransformation | None = None


def block_fmu(role: str, choice: str | Path, fmu_dir: Path) -> Path:
    """The FMU file of a role's built-in name or of an FMU given by path.

    Parameters
    ----------
    role : str
        One of ROLES.
    choice : str or Path
        A built-in name of that role (BUILT_IN) or the path of an .fmu file.
    fmu_dir : Path
        Where the built-in FMUs are.

    Returns
    -------
    Path
        The FMU file (not checked to exist).

    Raises
    ------
    BlockError
        For a name that is neither a built-in of the role nor an .fmu path.
    """
    if isinstance(choice, str) and choice in BUILT_IN[role]:
        return Path(fmu_dir) / BUILT_IN[role][choice]
    path = Path(choice)
    if path.suffix.lower() != ".fmu":
        raise BlockError(f"unknown {role} {str(choice)!r}; valid: "
                         f"{', '.join(BUILT_IN[role])}, or the path of a {role} .fmu")
    return path


def is_built_in(role: str, choice: str | Path) -> bool:
    """Whether `choice` names one of the role's built-in blocks."""
    return isinstance(choice, str) and choice in BUILT_IN[role]


def load_mapping(path: Path) -> dict[str, MapEntry]:
    """A mapping file: a JSON object, foreign name -> the loop's name, or -> {"to": name,
    "gain": number, "offset": number} (gain and offset optional).

    Parameters
    ----------
    path : Path
        The JSON file.

    Returns
    -------
    dict of str to MapEntry
        The entries, in the file's order.

    Raises
    ------
    BlockError
        For a file that cannot be read or is not JSON, listing every malformed entry.
    """
    path = Path(path)
    try:
        if path.stat().st_size > MAX_MAPPING_BYTES:
            raise BlockError(f"mapping {path}: over {MAX_MAPPING_BYTES} bytes, not a mapping")
        data = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except (OSError, UnicodeDecodeError) as error:
        raise BlockError(f"mapping {path}: cannot be read ({error})") from None
    except (json.JSONDecodeError, ValueError, RecursionError) as error:
        raise BlockError(f"mapping {path}: not valid JSON ({error})") from None
    return mapping_from(data, str(path))


def mapping_from(data: object, where: str) -> dict[str, MapEntry]:
    """The entries of a parsed mapping (see `load_mapping`); `where` names it in messages.

    Parameters
    ----------
    data : object
        The parsed JSON.
    where : str
        How messages name the mapping (its file).

    Returns
    -------
    dict of str to MapEntry

    Raises
    ------
    BlockError
        Listing every entry that is not a name or a {"to", "gain", "offset"} object.
    """
    shape = ('a mapping is a JSON object {"its name": "the loop\'s name"} or {"its name": '
             '{"to": "the loop\'s name", "gain": 1.0, "offset": 0.0}}')
    if not isinstance(data, dict):
        raise BlockError(f"mapping {where}: {shape}; got a JSON {type(data).__name__}")
    entries, problems = {}, []
    for name, value in data.items():
        entry, problem = _entry(name, value)
        if problem:
            problems.append(f"{name!r}: {problem}")
        else:
            entries[name] = entry
    if problems:
        raise BlockError(f"mapping {where}: " + "; ".join(problems) + f" ({shape})")
    return entries


def _entry(name: str, value: object) -> tuple[MapEntry | None, str | None]:
    if isinstance(value, str):
        return MapEntry(value), None
    if not isinstance(value, dict):
        return None, f"{value!r} is neither a name nor an object"
    unknown = sorted(set(value) - ENTRY_KEYS)
    if unknown:
        return None, f"unknown keys {unknown}; valid: {', '.join(sorted(ENTRY_KEYS))}"
    if not isinstance(value.get("to"), str):
        return None, f"'to' must be the loop's name, got {value.get('to')!r}"
    numbers = {k: value[k] for k in ("gain", "offset") if k in value}
    bad = [f"{k} {v!r} is not a finite number" for k, v in numbers.items()
           if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)]
    if bad:
        return None, "; ".join(bad)
    if numbers.get("gain") == 0:
        return None, "gain 0 would pass no signal"
    transformation = (LinearTransformation(float(numbers.get("gain", 1.0)),
                                           float(numbers.get("offset", 0.0)))
                      if numbers else None)
    return MapEntry(value["to"], transformation), None


def _no_constant(name: str) -> None:
    raise ValueError(f"{name} is not a JSON number")


@dataclass(frozen=True)
class Vocabulary:
    """The loop's signals, from the built-in FMUs: what each role receives and provides.

    Parameters
    ----------
    received, provided : dict of str to dict of str to Variable
        Role -> loop name -> the built-in block's variable (its unit is the loop's).
    """

    received: dict[str, dict[str, Variable]]
    provided: dict[str, dict[str, Variable]]

    @classmethod
    def of(cls, fmu_dir: Path) -> "Vocabulary":
        """The vocabulary of the built-in FMUs in `fmu_dir` (the first controller's for the
        controller: the built-in laws share their interface)."""
        built = {role: read_interface(Path(fmu_dir) / next(iter(BUILT_IN[role].values())))
                 for role in ROLES}
        received = {role: {v.name: v for v in built[role].of_causality("input")}
                    for role in ROLES}
        wanted = {source: set().union(*(received[t] for s, t in DIAGRAM if s == source))
                  for source in ROLES}
        provided = {}
        for role in ROLES:
            names = BUILT_IN_MAPPING.get(role, {})
            provided[role] = {names.get(v.name, v.name): v
                              for v in built[role].of_causality("output")
                              if names.get(v.name, v.name) in wanted[role]}
        return cls(received, provided)


@dataclass
class _Block:
    """One role's FMU as the wiring sees it: variable -> loop name (identity unless mapped)."""

    role: str
    component: Component
    interface: FmuInterface
    built_in: bool
    entries: dict[str, MapEntry]
    mapping_file: str

    def loop_name(self, variable: str) -> str:
        entry = self.entries.get(variable)
        return entry.signal if entry else variable

    def transformation(self, variable: str) -> LinearTransformation | None:
        entry = self.entries.get(variable)
        return entry.transformation if entry else None

    @property
    def fix(self) -> str:
        """How a message says where a mapping entry goes."""
        if self.mapping_file:
            return f"in its mapping {self.mapping_file}"
        return f"in a mapping file (--map {self.role}=FILE.json)"


def wire_loop(components: dict[str, Component], built_in: dict[str, bool],
              mappings: dict[str, Path], fmu_dir: Path) -> list[Connection]:
    """The loop's connections between the four blocks, by the loop's names after mapping.

    Parameters
    ----------
    components : dict of str to Component
        Role -> its component (named after the role).
    built_in : dict of str to bool
        Role -> whether its FMU is the project's own.
    mappings : dict of str to Path
        Role -> the mapping file of its block (roles without one: none).
    fmu_dir : Path
        Where the built-in FMUs are (the loop's vocabulary is read from them).

    Returns
    -------
    list of Connection
        In DIAGRAM order, each source's outputs in its FMU's order; a mapped end's gain and
        offset on its connection.

    Raises
    ------
    BlockError
        Listing every problem: a mapping from a name the FMU does not have or to a name the
        loop does not have, a unit mismatch, an input no signal feeds, a signal no block
        provides; each with the mapping entry that would fix it.
    """
    vocabulary = Vocabulary.of(fmu_dir)
    problems: list[str] = []
    blocks = {}
    for role in ROLES:
        file = mappings.get(role)
        entries = ({a: MapEntry(b) for a, b in BUILT_IN_MAPPING.get(role, {}).items()}
                   if built_in[role] else {})
        if file is not None:
            entries.update(load_mapping(file))
        block = _Block(role, components[role], read_interface(components[role].fmu),
                       built_in[role], entries, str(file) if file is not None else "")
        problems += _mapping_problems(block, vocabulary)
        blocks[role] = block
    connections = []
    for source_role, target_role in DIAGRAM:
        source, target = blocks[source_role], blocks[target_role]
        inputs: dict[str, list[Variable]] = {}
        for v in target.interface.of_causality("input"):
            inputs.setdefault(target.loop_name(v.name), []).append(v)
        for output in source.interface.of_causality("output"):
            signal = source.loop_name(output.name)
            if signal not in vocabulary.provided[source_role]:
                continue
            for fed in inputs.get(signal, []):
                connection = Connection(
                    Endpoint(source_role, output.name), Endpoint(target_role, fed.name),
                    _composed(source.transformation(output.name),
                              target.transformation(fed.name)))
                problems += _unit_problems(connection, source, target, signal)
                connections.append(connection)
    problems += _unfed_problems(blocks, connections, vocabulary)
    if problems:
        raise BlockError("the loop cannot be wired:\n  - " + "\n  - ".join(problems))
    return connections


def _composed(first: LinearTransformation | None,
              second: LinearTransformation | None) -> LinearTransformation | None:
    """second(first(value)) as one transformation; exact when either is None."""
    if first is None or second is None:
        return first or second
    return LinearTransformation(second.factor * first.factor,
                                second.factor * first.offset + second.offset)


def _mapping_problems(block: _Block, vocabulary: Vocabulary) -> list[str]:
    """Entries from a name the FMU does not have, or to a name the loop does not have."""
    if not block.mapping_file:
        return []
    fmu = block.component.fmu
    inputs = [v.name for v in block.interface.of_causality("input")]
    outputs = [v.name for v in block.interface.of_causality("output")]
    problems = []
    provided: dict[str, list[str]] = {}
    for name, entry in block.entries.items():
        if name in outputs:
            provided.setdefault(entry.signal, []).append(name)
    problems += [f"{block.role} mapping {block.mapping_file}: outputs {', '.join(names)} are all "
                 f"mapped to {signal!r}; one output gives a loop signal"
                 for signal, names in provided.items() if len(names) > 1]
    for name, entry in block.entries.items():
        if name in inputs:
            valid = vocabulary.received[block.role]
            kind = "input"
        elif name in outputs:
            valid = vocabulary.provided[block.role]
            kind = "output"
        else:
            problems.append(f"{block.role} mapping {block.mapping_file}: {name!r} is no input "
                            f"or output of {fmu}{_close(name, inputs + outputs)}; its inputs: "
                            f"{', '.join(inputs) or 'none'}; its outputs: "
                            f"{', '.join(outputs) or 'none'}")
            continue
        if entry.signal not in valid:
            problems.append(f"{block.role} mapping {block.mapping_file}: {name!r} -> "
                            f"{entry.signal!r}: the loop has no signal {entry.signal!r} for a "
                            f"{block.role} {kind}{_close(entry.signal, list(valid))}; valid: "
                            f"{', '.join(valid) or 'none'}")
    return problems


def _unit_problems(connection: Connection, source: _Block, target: _Block,
                   signal: str) -> list[str]:
    """A unit that differs from the loop's on a foreign end without a gain or offset."""
    problems = []
    for block, end, kind in ((source, connection.source, "output"),
                             (target, connection.target, "input")):
        if block.built_in:
            continue
        loop_unit = _loop_unit(signal, source, target, block)
        unit = block.interface.variables[end.variable].unit
        if unit and loop_unit and unit != loop_unit and block.transformation(
                end.variable) is None:
            problems.append(
                f"{block.role} {kind} {end.variable!r} is in {unit}, the loop's {signal} in "
                f"{loop_unit}: give the conversion {block.fix}, "
                f'"{end.variable}": {{"to": "{signal}", "gain": G, "offset": O}} with the G '
                f"and O that turn {_from_to(kind, unit, loop_unit)}")
    return problems


def _loop_unit(signal: str, source: _Block, target: _Block, block: _Block) -> str:
    """The unit the other end of the connection declares (the loop's side)."""
    other = target if block is source else source
    end = next((v for v in other.interface.variables.values()
                if other.loop_name(v.name) == signal and v.causality in ("input", "output")),
               None)
    return end.unit if end is not None else ""


def _from_to(kind: str, unit: str, loop_unit: str) -> str:
    return f"{unit} into {loop_unit}" if kind == "output" else f"{loop_unit} into {unit}"


def _unfed_problems(blocks: dict[str, _Block], connections: list[Connection],
                    vocabulary: Vocabulary) -> list[str]:
    """Every input no connection feeds: a loop signal a source does not provide (mapped at
    the source), or a foreign name (mapped at the input)."""
    fed = {(c.target.component, c.target.variable) for c in connections}
    problems = []
    for role, block in blocks.items():
        for v in block.interface.of_causality("input"):
            if (role, v.name) in fed:
                continue
            signal = block.loop_name(v.name)
            sources = [s for s, t in DIAGRAM if t == role
                       and signal in vocabulary.provided[s]]
            if sources:
                source = blocks[sources[0]]
                outputs = [o.name for o in source.interface.of_causality("output")
                           if source.loop_name(o.name) not in vocabulary.provided[source.role]]
                problems.append(
                    f"{role} input {v.name!r} is fed by no signal of the loop: no "
                    f"{source.role} output is {signal}; map one {source.fix}, "
                    f'"<its output>": "{signal}"{_close(signal, outputs, "candidates")} (its '
                    f"outputs: {', '.join(outputs) or 'none'})")
                continue
            offered = [n for s, t in DIAGRAM if t == role for n in vocabulary.provided[s]]
            problems.append(
                f"{role} input {v.name!r} is fed by no signal of the loop, which offers "
                f"{', '.join(offered)}; map it {block.fix}, "
                f'"{v.name}": "<the loop\'s name>"{_close(v.name, offered, "candidates")}')
    return problems


def _close(name: str, names: list[str], what: str = "did you mean") -> str:
    found = difflib.get_close_matches(name, names, n=3, cutoff=0.5)
    return f" ({what}: {', '.join(found)})" if found else ""


def parse_map_options(items: list[str]) -> dict[str, Path]:
    """`--map BLOCK=FILE.json` options as block (a role, or a controller's label) -> file.

    Parameters
    ----------
    items : list of str
        The options' texts.

    Returns
    -------
    dict of str to Path

    Raises
    ------
    BlockError
        For a text not of that form, or a block given twice.
    """
    mappings, problems = {}, []
    for item in items:
        role, eq, file = item.partition("=")
        if not eq or not file.strip() or not role.strip().isidentifier():
            problems.append(f"--map {item!r}: write BLOCK=FILE.json with BLOCK one of "
                            f"{', '.join(ROLES)}, or a controller FMU's stem (Mine for "
                            "Mine.fmu)")
        elif role.strip() in mappings:
            problems.append(f"--map {role.strip()} is given twice; give one file per block")
        else:
            mappings[role.strip()] = Path(file.strip())
    if problems:
        raise BlockError("; ".join(problems))
    return mappings


def loop_columns(components: dict[str, Component], mappings: dict[str, Path],
                 fmu_dir: Path) -> dict[str, tuple[str, LinearTransformation | None]]:
    """Where the loop's signals are in the results of a loop with mapped outputs.

    Parameters
    ----------
    components : dict of str to Component
        Role -> its component, as `wire_loop` takes them.
    mappings : dict of str to Path
        Role -> its mapping file.
    fmu_dir : Path
        Where the built-in FMUs are.

    Returns
    -------
    dict
        'controller.Omega2_1' -> ('controller.w1', its gain and offset or None): each loop
        signal a mapped output gives, under the loop's name, from the column recorded.
    """
    provided = Vocabulary.of(fmu_dir).provided
    columns = {}
    for role, file in mappings.items():
        outputs = {v.name for v in read_interface(components[role].fmu).of_causality("output")}
        for name, entry in load_mapping(file).items():
            if name in outputs and entry.signal != name and entry.signal in provided[role]:
                columns[f"{role}.{entry.signal}"] = (f"{role}.{name}", entry.transformation)
    return columns
