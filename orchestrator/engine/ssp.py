"""SSP 1.0 archives: write a `System` as a `.ssp` other FMI tools load, and read one back.

The writer targets three readers at once, each with its own quirks (measured with fmpy 0.3.32
and libcosimpy 0.0.6): fmpy's schema validation (SSP 1.0), libcosim (matches
the literal prefixes `ssd:`, `ssc:`, `ssv:`, `osp:`, needs every connected connector declared
with a type, aborts on `ssc:Enumeration`, applies only the first ParameterBinding of a
component) and our own reader (must get every value back with its Python type and the step
back bit for bit). The reader accepts any prefixes, inline and `.ssv` parameter sets, linear
transformations (with SSP's unit conversion between units of one dimension folded in), and refuses
what a flat `System` cannot hold (nested systems, transformations other than linear, parameter
mappings) rather than dropping it silently.
"""

import contextlib
import getpass
import hashlib
import math
import os
import shutil
import stat
import struct
import tempfile
import time as clock
import xml.etree.ElementTree as ET
import zipfile
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from urllib.parse import quote, unquote, urlparse
from urllib.request import url2pathname

from quadcosim.advice import fmu_build_advice
from quadcosim.errors import SetupError
from quadcosim.orchestrator.engine.inputs import (
    InputFileError,
    describe_os_error,
    file_problem,
    parse_double,
    parse_integer,
    regular_file,
)
from quadcosim.orchestrator.engine.interface import (
    FmuInterface,
    InterfaceError,
    Variable,
    read_interface,
)
from quadcosim.orchestrator.engine.system import (
    Component,
    Connection,
    Endpoint,
    Experiment,
    LinearTransformation,
    ParameterValue,
    System,
    value_problem,
)

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
QC_NS = "urn:quadcosim:ssp-annotations:1"
NAMESPACES = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS, "qc": QC_NS}
for _prefix, _uri in NAMESPACES.items():
    ET.register_namespace(_prefix, _uri)  # libcosim matches these literal prefixes

SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
OSP_ANNOTATION = "com.opensimulationplatform"
QC_ANNOTATION = "org.quadcosim"
KINDS = ("input", "output", "parameter")
# libcosim aborts on an ssc:Enumeration connector; an FMI 2.0 enumeration is an integer anyway.
SSP_TYPE = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String",
            "Enumeration": "Integer"}
CONNECTOR_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
CONNECTOR_KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")


class SspError(SetupError):
    """Raised for an SSP file that cannot be read, or a System that cannot be written as one."""


def _q(prefix: str, tag: str) -> str:
    return f"{{{NAMESPACES[prefix]}}}{tag}"


def _sub(parent: ET.Element, prefix: str, tag: str, **attributes: str) -> ET.Element:
    return ET.SubElement(parent, _q(prefix, tag), attributes)


# ---------------------------------------------------------------------------------------------
# Writing


def write_ssp(system: System, path: Path, *, algorithm: str = "gauss-seidel") -> Path:
    """Write `system` as an SSP archive at `path` and return the path.

    The archive holds SystemStructure.ssd and one copy of each FMU file under resources/; it is
    written next to `path` first and moved into place, so a failure never leaves half a file,
    and with fixed entry dates, so the same system and FMUs give the same bytes (reproducible
    exports, and one extraction cache entry in `read_ssp`). `algorithm` is recorded for
    quadcosim's master; other tools run their own (libcosim and fmpy.ssp: fixed-step Jacobi).

    Parameters
    ----------
    system : System
        The system; its FMU files are read (their interfaces give the connectors' types and
        units) and copied into the archive.
    path : Path
        The archive to write; a file there is replaced.
    algorithm : str
        The master algorithm recorded for quadcosim ("gauss-seidel" or "jacobi").

    Returns
    -------
    Path
        `path`.

    Raises
    ------
    SspError
        For a component whose FMU file does not exist, a parameter its FMU lacks or a value
        its FMU variable cannot take, or a unit two FMUs define differently, each named.
    """
    path = Path(path)
    sources = _resource_names(system)
    document = _ssd_document(system, sources, algorithm)
    partial = path.with_name(f".{path.name}.{os.getpid()}.part")
    try:
        with zipfile.ZipFile(partial, "w") as archive:
            _add(archive, SSD_NAME, document)
            for fmu, source in sources.items():
                _add(archive, source, fmu.read_bytes())
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return path


def _add(archive: zipfile.ZipFile, name: str, data: bytes) -> None:
    entry = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    entry.compress_type = zipfile.ZIP_DEFLATED
    entry.external_attr = 0o644 << 16
    archive.writestr(entry, data)


def _resource_names(system: System) -> dict[Path, str]:
    """FMU file -> its name in the archive; components using the same file share one copy,
    and two different files with the same name get distinct names."""
    sources: dict[Path, str] = {}
    for component in system.components:
        fmu = Path(component.fmu).resolve()
        if not fmu.is_file():
            raise SspError(f"component {component.name!r}: FMU file {component.fmu} does not "
                           f"exist ({fmu_build_advice()})")
        if fmu in sources:
            continue
        taken = set(sources.values())
        name, n = f"resources/{fmu.name}", 1
        while name in taken:
            n += 1
            name = f"resources/{fmu.stem}_{n}{fmu.suffix}"
        sources[fmu] = name
    return sources


def _ssd_document(system: System, sources: dict[Path, str], algorithm: str) -> bytes:
    root = ET.Element(_q("ssd", "SystemStructureDescription"),
                      {"version": "1.0", "name": system.name, "generationTool": "quadcosim"})
    ssd_system = _sub(root, "ssd", "System", name=system.name)
    units: dict[str, dict[str, str]] = {}
    fed = {(c.target.component, c.target.variable) for c in system.connections}
    if system.components:
        elements = _sub(ssd_system, "ssd", "Elements")
        for component in system.components:
            fmu = Path(component.fmu).resolve()
            inputs = {v for c, v in fed if c == component.name}
            _write_component(elements, component, quote(sources[fmu]), inputs, units)
    if system.connections:
        connections = _sub(ssd_system, "ssd", "Connections")
        for c in system.connections:
            connection = _sub(connections, "ssd", "Connection",
                              startElement=c.source.component, startConnector=c.source.variable,
                              endElement=c.target.component, endConnector=c.target.variable)
            if c.transformation is not None:
                # What the master does: the transformation alone, no unit conversion of its own
                # (SSP tools would convert between two units first).
                connection.set("suppressUnitConversion", "true")
                _sub(connection, "ssc", "LinearTransformation",
                     factor=repr(float(c.transformation.factor)),
                     offset=repr(float(c.transformation.offset)))
    if units:
        _write_units(root, units)
    _write_experiment(root, system.experiment, algorithm)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _write_component(elements: ET.Element, component: Component, source: str,
                     connected: set[str], units: dict[str, dict[str, str]]) -> None:
    """The component with a connector for every output and parameter and every connected
    input. An unconnected input is left out on purpose: fmpy.ssp looks up a source for every
    `kind="input"` connector and, finding none, crashes (UnboundLocalError) or silently wires
    it to the previous input's source, and it would overwrite the input's start value with 0."""
    interface = read_interface(component.fmu)
    defined = _fmu_units(Path(component.fmu))
    element = _sub(elements, "ssd", "Component", name=component.name, type=FMU_TYPE,
                   source=source, implementation="CoSimulation")
    variables = [v for v in interface.variables.values()
                 if v.causality in KINDS and (v.causality != "input" or v.name in connected)]
    if variables:
        connectors = _sub(element, "ssd", "Connectors")
        for variable in variables:
            _write_connector(connectors, variable, defined, units, component.name)
    if component.parameters:
        _write_parameters(element, component, interface)


def _write_connector(connectors: ET.Element, variable: Variable,
                     defined: dict[str, dict[str, str]], units: dict[str, dict[str, str]],
                     component: str) -> None:
    """A connector typed like the FMU variable; a Real's unit is named only when the FMU
    defines it, since SSP requires every named unit to be declared in ssd:Units (without one,
    SSP falls back to the FMU variable's own unit)."""
    connector = _sub(connectors, "ssd", "Connector", name=variable.name, kind=variable.causality)
    kind = SSP_TYPE[variable.type]
    typed = _sub(connector, "ssc", kind)
    if kind == "Real" and variable.unit in defined:
        known = units.setdefault(variable.unit, defined[variable.unit])
        if known != defined[variable.unit]:
            raise SspError(f"component {component!r}: unit {variable.unit!r} is defined "
                           f"differently from another FMU's ({known} vs. "
                           f"{defined[variable.unit]})")
        typed.set("unit", variable.unit)


def _fmu_units(fmu: Path) -> dict[str, dict[str, str]]:
    """Unit name -> BaseUnit attributes, from the FMU's UnitDefinitions."""
    with zipfile.ZipFile(fmu) as archive:
        description = ET.fromstring(archive.read("modelDescription.xml"))
    units = {}
    for unit in description.iterfind("UnitDefinitions/Unit"):
        base = unit.find("BaseUnit")
        units[unit.get("name", "")] = dict(base.attrib) if base is not None else {}
    return units


def _write_parameters(element: ET.Element, component: Component,
                      interface: FmuInterface) -> None:
    """All values in ONE inline parameter set: libcosim applies only a component's first
    ParameterBinding."""
    binding = _sub(_sub(element, "ssd", "ParameterBindings"), "ssd", "ParameterBinding")
    values = _sub(binding, "ssd", "ParameterValues")
    parameter_set = _sub(values, "ssv", "ParameterSet", version="1.0", name=component.name)
    parameters = _sub(parameter_set, "ssv", "Parameters")
    for name, value in component.parameters.items():
        variable = interface.variables.get(name)
        if variable is None:
            known = ", ".join(v.name for v in interface.of_causality("parameter"))
            raise SspError(f"component {component.name!r}: {interface.path.name} has no "
                           f"variable {name!r}; its parameters: {known}")
        kind = SSP_TYPE[variable.type]
        text = _format_value(variable, value, f"{component.name}.{name}")
        _sub(_sub(parameters, "ssv", "Parameter", name=name), "ssv", kind, value=text)


def _format_value(variable: Variable, value: ParameterValue, where: str) -> str:
    """The XML Schema spelling of `value` for the FMU variable (what `quadcosim run` would
    set); Reals through repr() so they read back bit for bit."""
    kind = variable.type
    if (why := value_problem(value, kind)) is not None:
        raise SspError(f"{where}: value {value!r} {why} (the FMU's variable is {kind})")
    if (why := variable.bound_problem(value)) is not None:
        raise SspError(f"{where}: value {value!r} {why}")
    if kind == "Real":
        return repr(float(value))
    if kind == "Boolean":
        return "true" if value else "false"
    return str(int(value)) if kind in ("Integer", "Enumeration") else str(value)


def _write_units(root: ET.Element, units: dict[str, dict[str, str]]) -> None:
    declarations = _sub(root, "ssd", "Units")
    for name, base in sorted(units.items()):
        _sub(_sub(declarations, "ssc", "Unit", name=name), "ssc", "BaseUnit", **base)


def _write_experiment(root: ET.Element, experiment: Experiment, algorithm: str) -> None:
    """Start and stop, libcosim's step (the OSP annotation, without which it cannot run) and
    ours, with the algorithm name."""
    default = _sub(root, "ssd", "DefaultExperiment", startTime=repr(float(experiment.start)),
                   stopTime=repr(float(experiment.stop)))
    annotations = _sub(default, "ssd", "Annotations")
    osp = _sub(annotations, "ssc", "Annotation", type=OSP_ANNOTATION)
    _sub(_sub(osp, "osp", "Algorithm"), "osp", "FixedStepAlgorithm",
         baseStepSize=repr(float(experiment.step)))
    ours = _sub(annotations, "ssc", "Annotation", type=QC_ANNOTATION)
    _sub(ours, "qc", "Master", communicationStepSize=repr(float(experiment.step)),
         algorithm=algorithm)


# ---------------------------------------------------------------------------------------------
# Reading


# Limits of the reader (docs/cli.md): an archive is untrusted input, and what it can make the
# reader parse, unpack and keep is bounded. Each is refused with a message naming it.
MAX_ENTRIES = 10_000  # entries in one archive
MAX_XML_BYTES = 16 << 20  # the SSD, or one .ssv, uncompressed (refused before parsing)
MAX_UNPACKED_BYTES = 1 << 30  # what one archive unpacks: the FMUs its SSD references
MAX_RATIO = 100  # uncompressed / compressed size of an entry larger than RATIO_FLOOR_BYTES
RATIO_FLOOR_BYTES = 1 << 20
CACHE_MAX_BYTES = 2 << 30  # the extraction cache; least recently used archives go first
CACHE_KEEP_S = 600  # an archive unpacked this recently is never evicted (a run may use it)
CACHE_UNUSED_S = 7 * 24 * 3600  # an archive not read for a week is removed
PARTIAL_MAX_AGE_S = 3600  # an unfinished extraction this old is a killed process's
_SYMLINK = 0o120000


class _Disk:
    """Files of a bare .ssd: its .ssv and FMU sources are files on disk."""

    def problem(self, path: Path) -> str | None:
        """Why `path` is not a readable file (None when it is)."""
        return file_problem(path)

    def read(self, path: Path, label: str) -> bytes:
        size = os.stat(path).st_size
        if size > MAX_XML_BYTES:
            raise SspError(f"{label}: {size} bytes, over the limit for an SSP document "
                           f"(MAX_XML_BYTES = {MAX_XML_BYTES})")
        with open(path, "rb") as f:
            return f.read(MAX_XML_BYTES + 1)


class _Entries(_Disk):
    """Files of an archive: a path under `folder` (where its FMUs are unpacked) is an entry,
    read from the archive, and the FMUs referenced are noted for unpacking."""

    def __init__(self, archive: Path, zip_file: zipfile.ZipFile, folder: Path) -> None:
        self.archive, self.zip, self.folder = archive, zip_file, folder
        infos = zip_file.infolist()
        if len(infos) > MAX_ENTRIES:
            raise SspError(f"{archive}: {len(infos)} entries, over the limit of an SSP archive "
                           f"(MAX_ENTRIES = {MAX_ENTRIES})")
        self.entries: dict[str, list[zipfile.ZipInfo]] = {}
        for info in infos:
            self.entries.setdefault(info.filename, []).append(info)
        self.fmus: dict[str, zipfile.ZipInfo] = {}

    def name(self, path: Path) -> str | None:
        """The entry name of a path inside the archive's folder (None for one outside)."""
        return path.relative_to(self.folder).as_posix() if path.is_relative_to(self.folder) \
            else None

    def entry(self, name: str) -> zipfile.ZipInfo:
        """The one entry `name`, checked to be a file within the limits."""
        found = self.entries.get(name, [])
        if not found:
            raise SspError(f"{self.archive}: no entry {name!r}")
        if len(found) > 1:
            raise SspError(f"{self.archive}: {len(found)} entries named {name!r}; an SSP "
                           "archive holds each file once")
        info = found[0]
        if (info.external_attr >> 16) & 0o170000 == _SYMLINK:
            raise SspError(f"{self.archive}: entry {name!r} is a symbolic link; an SSP archive "
                           "holds its files themselves")
        if info.is_dir():
            raise SspError(f"{self.archive}: entry {name!r} is a folder, not a file")
        if info.file_size > RATIO_FLOOR_BYTES \
                and info.file_size > MAX_RATIO * max(info.compress_size, 1):
            raise SspError(f"{self.archive}: entry {name!r} expands {info.compress_size} bytes "
                           f"to {info.file_size}, over the compression ratio limit "
                           f"(MAX_RATIO = {MAX_RATIO})")
        return info

    def problem(self, path: Path) -> str | None:
        name = self.name(path)
        if name is None:
            return super().problem(path)
        if name not in self.entries:
            return "not found in the archive"
        self.entry(name)  # a duplicate, a link, a folder or a bomb is refused outright
        return None

    def read(self, path: Path, label: str) -> bytes:
        name = self.name(path)
        if name is None:
            return super().read(path, label)
        info = self.entry(name)
        if info.file_size > MAX_XML_BYTES:
            raise SspError(f"{label}: {info.file_size} bytes, over the limit for an SSP "
                           f"document (MAX_XML_BYTES = {MAX_XML_BYTES})")
        with self._damage_named(name), self.zip.open(info) as f:
            return f.read(MAX_XML_BYTES + 1)

    def want(self, path: Path) -> None:
        """Note an FMU source to unpack (when it is an entry)."""
        if (name := self.name(path)) is not None:
            self.fmus[name] = self.entry(name)

    @contextlib.contextmanager
    def _damage_named(self, name: str) -> Iterator[None]:
        try:
            yield
        except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError,
                RuntimeError) as error:  # RuntimeError: an encrypted entry
            raise SspError(f"{self.archive}: entry {name!r} is damaged ({error})") from None

    def unpack(self) -> None:
        """The noted FMUs into the folder, unless a complete copy is there; then the cache is
        trimmed."""
        total = sum(info.file_size for info in self.fmus.values())
        if total > MAX_UNPACKED_BYTES:
            raise SspError(f"{self.archive}: its FMUs unpack to {total} bytes, over the limit "
                           f"(MAX_UNPACKED_BYTES = {MAX_UNPACKED_BYTES})")
        if not self.fmus:
            return  # the SSD references no FMU of the archive: nothing to unpack, or keep
        if _is_intact(self.folder, self.fmus.values()):
            os.utime(self.folder)  # recently used: the last the cache evicts
        else:
            self._extract()
        _trim_cache(self.folder.parent, keep=self.folder)

    def _extract(self) -> None:
        """Into a private folder renamed into place, so that a concurrent or interrupted run
        never sees a partial one."""
        partial = Path(tempfile.mkdtemp(dir=self.folder.parent,
                                        prefix=f".{self.folder.name[:12]}.{os.getpid()}."))
        try:
            for name, info in self.fmus.items():
                file = partial / name
                file.parent.mkdir(parents=True, exist_ok=True)
                with self._damage_named(name), self.zip.open(info) as source, \
                        open(file, "xb") as target:
                    shutil.copyfileobj(source, target, 1 << 20)
            shutil.rmtree(self.folder, ignore_errors=True)
            partial.rename(self.folder)
        except OSError as error:
            if not _is_intact(self.folder, self.fmus.values()):  # not simply lost a race
                raise SspError(f"{self.archive}: cannot unpack it into {self.folder.parent}: "
                               f"{describe_os_error(error)}") from None
        finally:
            shutil.rmtree(partial, ignore_errors=True)


def _is_intact(folder: Path, entries: Iterable[zipfile.ZipInfo]) -> bool:
    """Whether every entry is in `folder` as a regular file of its size and CRC-32 (a temp
    cleaner, a full disk or a hand may have changed the copy since)."""
    for info in entries:
        file = folder / info.filename
        try:
            status = file.lstat()
            if not stat.S_ISREG(status.st_mode) or status.st_size != info.file_size:
                return False
            crc = 0
            with open(file, "rb") as f:
                while chunk := f.read(1 << 20):
                    crc = zlib.crc32(chunk, crc)
        except OSError:
            return False
        if crc != info.CRC:
            return False
    return True


def _trim_cache(root: Path, keep: Path) -> None:
    """Remove unfinished extractions of dead processes, stray files, archives unused for
    CACHE_UNUSED_S, then the least recently used until the cache is within CACHE_MAX_BYTES
    (never `keep`, nor one used in the last CACHE_KEEP_S)."""
    now = clock.time()
    folders = []
    for entry in os.scandir(root):
        path = Path(entry.path)
        try:
            used = entry.stat(follow_symlinks=False).st_mtime
        except OSError:
            continue
        if entry.name.startswith("."):
            if now - used > PARTIAL_MAX_AGE_S or not _alive(entry.name):
                _remove(path)
        elif (not entry.is_dir(follow_symlinks=False) or len(entry.name) != 64
              or path != keep and now - used > CACHE_UNUSED_S):
            _remove(path)
        else:
            folders.append((used, path))
    sizes = {path: _size(path) for _, path in folders}
    total = sum(sizes.values())
    for used, path in sorted(folders):
        if total <= CACHE_MAX_BYTES:
            break
        if path != keep and now - used > CACHE_KEEP_S:
            _remove(path)
            total -= sizes[path]


def _alive(partial_name: str) -> bool:
    """Whether the process that names an unfinished extraction (.HASH.PID.xxx) still runs."""
    try:
        pid = int(partial_name.split(".")[2])
        os.kill(pid, 0)
    except (IndexError, ValueError, ProcessLookupError):
        return False
    except PermissionError:  # another user's process of that number: alive
        return True
    return True


def _size(folder: Path) -> int:
    return sum(f.stat().st_size for f in folder.rglob("*") if f.is_file())


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            path.unlink()


@dataclass(frozen=True)
class _Document:
    """An SSD or SSV being read: where its relative URIs resolve, how messages name it (the
    user's archive, not its extracted copy), and where its files come from."""

    path: Path
    label: str
    files: _Disk = field(default_factory=_Disk, compare=False)

    @property
    def base(self) -> Path:
        return self.path.parent

    def __str__(self) -> str:
        return self.label


@dataclass(frozen=True)
class SspContents:
    """What an SSP holds: the System and the master algorithm quadcosim recorded in it (None
    when another tool wrote it)."""

    system: System
    algorithm: str | None


@dataclass(frozen=True)
class _Value:
    """A parameter value as the SSP gives it: its ssv type, and where (for messages)."""

    value: ParameterValue
    kind: str
    where: str


def read_ssp(path: Path, *, unpack: bool = True) -> System:
    """The System in a `.ssp` archive or a bare `.ssd` file.

    An archive's FMUs (those its SSD references, nothing else) are unpacked once into a cache
    folder under the temp folder, keyed by the archive's SHA-256 and checked on every use, and
    the components' FMU paths point at the copies; a bare `.ssd`'s sources are relative to its
    folder. Parameter bindings are applied in document order (later values override earlier
    ones), system-level bindings (names `component.variable`) last.

    Parameters
    ----------
    path : Path
        A `.ssp` archive or a `.ssd` file.
    unpack : bool
        False: unpack nothing (the FMU paths name where the copies would be), for a reader
        that only shows the system; the value types are then not checked against the FMUs.

    Returns
    -------
    System
        Its components, connections (with their linear transformations, SSP's unit
        conversions folded in) and experiment.

    Raises
    ------
    SspError
        Naming the file (and the entry) for anything that is not a valid SSP within the
        reader's limits (MAX_ENTRIES, MAX_XML_BYTES, MAX_UNPACKED_BYTES, MAX_RATIO), and
        for what a flat System cannot hold (nested systems, transformations other than
        linear, parameter mappings).
    """
    return read_ssp_contents(path, unpack=unpack).system


def read_ssp_contents(path: Path, *, unpack: bool = True) -> SspContents:
    """The System and the recorded algorithm from one reading of the SSD (see read_ssp).

    Parameters
    ----------
    path : Path
        The .ssp or .ssd file.
    unpack : bool
        As for read_ssp.

    Returns
    -------
    SspContents

    Raises
    ------
    SspError
        As read_ssp.
    """
    path = Path(path)
    if not _is_archive(path):
        document = _Document(path, str(path))
        contents, typed = _contents(_parse(document, "SystemStructureDescription", SSD_NS),
                                    document)
        _check_value_types(contents.system, typed)
        return contents
    try:
        with zipfile.ZipFile(path) as archive:
            folder = _cache_root() / (_digest(path) if unpack else "unpacked")
            files = _Entries(path, archive, folder)
            if SSD_NAME not in files.entries:
                raise SspError(f"{path}: not an SSP archive (no {SSD_NAME} at its root)")
            document = _Document(folder / SSD_NAME, str(path), files)
            contents, typed = _contents(
                _parse(document, "SystemStructureDescription", SSD_NS), document)
            if unpack:
                files.unpack()
    except (zipfile.BadZipFile, struct.error, EOFError, NotImplementedError) as error:
        raise SspError(f"{path}: damaged archive ({error})") from None
    if unpack:
        _check_value_types(contents.system, typed)
    return contents


def read_algorithm(path: Path) -> str | None:
    """The master algorithm quadcosim recorded in the SSP (None when another tool wrote it);
    nothing is unpacked."""
    return read_ssp_contents(path, unpack=False).algorithm


def _contents(root: ET.Element, ssd: _Document
              ) -> tuple[SspContents, dict[str, dict[str, _Value]]]:
    """The contents, and each component's values with their ssv types."""
    system = root.find("ssd:System", NAMESPACES)
    if system is None:
        raise SspError(f"{ssd}: no ssd:System element")
    _reject_unsupported(system, ssd)
    read = [_read_component(e, ssd)
            for e in system.iterfind("ssd:Elements/ssd:Component", NAMESPACES)]
    components = [component for component, _ in read]
    typed = {component.name: values for component, values in read}
    _apply_system_bindings(system, components, typed, ssd)
    units = _ssd_units(root)
    connections = [_with_unit_conversion(_read_connection(e, ssd), e, components, units)
                   for e in system.iterfind("ssd:Connections/ssd:Connection", NAMESPACES)]
    contents = SspContents(
        System(components, connections, _read_experiment(root, ssd, components),
               root.get("name") or system.get("name") or "system"),
        None if (master := _quadcosim_master(root)) is None else master.get("algorithm"))
    return contents, typed


def _is_archive(path: Path) -> bool:
    """Whether `path` (checked to be a regular file) is a zip archive rather than an SSD."""
    try:
        regular_file(path, "SSP file")
    except InputFileError as error:
        raise SspError(str(error)) from None
    if zipfile.is_zipfile(path):
        return True
    with open(path, "rb") as f:
        if f.read(4) == b"PK\x03\x04":  # a zip whose end is missing
            raise SspError(f"{path}: damaged archive (truncated: no end of central directory)")
    return False


def _digest(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def _cache_root() -> Path:
    """Per user, and refused when another user owns it: the cache holds code (FMU binaries)
    that would be loaded without a second look."""
    root = Path(tempfile.gettempdir()).resolve() / f"quadcosim-ssp-{getpass.getuser()}"
    root.mkdir(mode=0o700, exist_ok=True)
    if hasattr(os, "getuid") and root.stat().st_uid != os.getuid():
        raise SspError(f"{root} belongs to another user; remove it or set TMPDIR")
    return root


def _parse(document: _Document, root_tag: str, namespace: str) -> ET.Element:
    """The document's root element, its size checked before it is parsed."""
    try:
        data = document.files.read(document.path, document.label)
    except OSError as error:
        raise SspError(f"{document}: cannot read it: {describe_os_error(error)}") from None
    if len(data) > MAX_XML_BYTES:  # grew while it was read
        raise SspError(f"{document}: over the limit for an SSP document (MAX_XML_BYTES = "
                       f"{MAX_XML_BYTES})")
    try:
        root = ET.fromstring(data)
    except (ET.ParseError, LookupError) as error:  # LookupError: an unknown encoding declared
        raise SspError(f"{document}: not an SSP file (XML error: {error})") from None
    if root.tag != f"{{{namespace}}}{root_tag}":
        raise SspError(f"{document}: not an SSP file (root element is {root.tag}, expected "
                       f"{{{namespace}}}{root_tag})")
    return root


_UNSUPPORTED = {
    "ssd:Elements/ssd:System": "nested systems",
    "ssd:Elements/ssd:SignalDictionaryReference": "signal dictionary references",
    ".//ssd:ParameterBinding/ssd:ParameterMapping": "parameter mappings",
}


def _reject_unsupported(system: ET.Element, file: _Document) -> None:
    """Refuse what a flat System cannot represent instead of silently changing the model."""
    for xpath, what in _UNSUPPORTED.items():
        if system.find(xpath, NAMESPACES) is not None:
            raise SspError(f"{file}: {what} are not supported")


def _read_component(element: ET.Element, file: _Document
                    ) -> tuple[Component, dict[str, _Value]]:
    """The component, and its values with their ssv types (checked against the FMU's
    variables once the FMU is at hand)."""
    name = element.get("name", "")
    kind = element.get("type", FMU_TYPE)
    if kind != FMU_TYPE:
        raise SspError(f"{file}: component {name!r} has type {kind!r}; only FMUs ({FMU_TYPE}) "
                       "are supported")
    source = element.get("source", "")
    fmu = _resolve(source, file, f"component {name!r}")
    # An entry of the archive (its SSD extracted, the source relative, inside it): messages
    # name it as the archive's, not by its extracted copy.
    extracted = str(file.path) != file.label and fmu.is_relative_to(file.base)
    if (why := file.files.problem(fmu)) is not None:
        shown = " not found" if why == "no such file" else (
            f" {why}" if why.startswith("not found") else f": {why}")
        raise SspError(f"{file}: component {name!r}: source {source!r}{shown}"
                       + ("" if extracted else f" ({fmu})"))
    if isinstance(file.files, _Entries):
        file.files.want(fmu)
    for connector in element.iterfind("ssd:Connectors/ssd:Connector", NAMESPACES):
        _check_connector(connector, name, file)
    typed: dict[str, _Value] = {}
    for binding in element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NAMESPACES):
        typed.update(_read_binding(binding, file, f"component {name!r}"))
    return Component(name, fmu, {k: v.value for k, v in typed.items()},
                     f"{file}: {source}" if extracted else ""), typed


def _resolve(source: str, file: _Document, owner: str) -> Path:
    """A source URI as a path: relative to the SSD's folder, or a file: URI."""
    try:
        uri = urlparse(source)
    except ValueError as error:  # "Invalid IPv6 URL": an unclosed '[' after '//'
        raise SspError(f"{file}: {owner}: source {source!r} is not a URI ({error})") from None
    path = url2pathname(uri.path) if uri.scheme == "file" else unquote(uri.path)
    if "\0" in path:
        raise SspError(f"{file}: {owner}: source {source!r} holds a NUL character")
    return Path(path) if uri.scheme == "file" else (file.base / path).resolve()


def _check_connector(connector: ET.Element, component: str, file: _Document) -> None:
    name = connector.get("name")
    where = f"{file}: component {component!r}, connector {name!r}"
    if connector.get("kind") not in CONNECTOR_KINDS:
        raise SspError(f"{where}: unknown kind {connector.get('kind')!r}; valid: "
                       + ", ".join(CONNECTOR_KINDS))
    for child in connector:
        namespace, _, tag = child.tag[1:].partition("}")
        if namespace == SSC_NS and tag not in CONNECTOR_TYPES:
            raise SspError(f"{where}: unknown connector type ssc:{tag}; valid: "
                           + ", ".join(CONNECTOR_TYPES))


def _read_binding(binding: ET.Element, file: _Document, owner: str) -> dict[str, _Value]:
    """The values of one ParameterBinding: its .ssv source, if any, then inline sets; names
    carry the binding's prefix."""
    kind = binding.get("type", PARAMETER_SET_TYPE)
    if kind != PARAMETER_SET_TYPE or binding.get("sourceBase", "SSD") != "SSD":
        raise SspError(f"{file}: {owner}: parameter binding of type {kind!r}, sourceBase "
                       f"{binding.get('sourceBase')!r} is not supported")
    sets = []
    source = binding.get("source")
    if source is not None:
        ssv = _Document(_resolve(source, file, owner), f"{file}, {source}", file.files)
        if (why := file.files.problem(ssv.path)) is not None:
            shown = " not found" if why in ("no such file", "not found in the archive") \
                else f": {why}"
            raise SspError(f"{file}: {owner}: parameter file {source!r}{shown}")
        sets.append((_parse(ssv, "ParameterSet", SSV_NS), ssv))
    sets += [(s, file) for s in binding.iterfind("ssd:ParameterValues/ssv:ParameterSet",
                                                  NAMESPACES)]
    prefix = binding.get("prefix", "")
    values: dict[str, _Value] = {}
    for parameter_set, where in sets:
        for parameter in parameter_set.iterfind("ssv:Parameters/ssv:Parameter", NAMESPACES):
            name = prefix + parameter.get("name", "")
            values[name] = _parameter_value(parameter, f"{where}: {owner}, parameter {name!r}")
    return values


BOOLEANS = {"true": True, "1": True, "false": False, "0": False}  # xs:boolean
PARSERS = {
    "Real": parse_double,  # xs:double, with its INF, -INF, NaN
    "Integer": parse_integer,
    "Boolean": lambda text: BOOLEANS[text.strip(" \t\r\n")],
    "String": str,
}
# The ssv type each FMI type takes (SSP 1.0: a parameter's type is its connector's).
SSV_TYPE = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
            "Boolean": "Boolean", "String": "String"}


def _parameter_value(parameter: ET.Element, where: str) -> _Value:
    """The typed value: float for Real, int for Integer, bool, str, in XML Schema's spelling
    (no Python-only forms such as "0_2")."""
    for child in parameter:
        namespace, _, kind = child.tag[1:].partition("}")
        if namespace != SSV_NS:
            continue
        if kind not in PARSERS:
            raise SspError(f"{where}: unsupported type ssv:{kind}; supported: "
                           + ", ".join(f"ssv:{k}" for k in PARSERS))
        text = child.get("value")
        if text is None:
            raise SspError(f"{where}: ssv:{kind} has no value attribute")
        try:
            return _Value(PARSERS[kind](text), kind, where)
        except (KeyError, ValueError):
            raise SspError(f"{where}: ssv:{kind} value {text!r} does not parse (XML Schema's "
                           f"{'xs:double' if kind == 'Real' else 'xs:' + kind.lower()})"
                           ) from None
    raise SspError(f"{where}: no typed value (ssv:Real, ssv:Integer, ...)")


def _apply_system_bindings(system: ET.Element, components: list[Component],
                           typed: dict[str, dict[str, _Value]], file: _Document) -> None:
    """Bindings on the ssd:System, with names `component.variable`, override the components'."""
    by_name = {c.name: c for c in components}
    for binding in system.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NAMESPACES):
        for key, value in _read_binding(binding, file, "system").items():
            component, dot, variable = key.partition(".")
            if not dot or component not in by_name:
                raise SspError(f"{file}: system parameter {key!r} names no component; "
                               "components: " + ", ".join(by_name))
            by_name[component].parameters[variable] = value.value
            typed[component][variable] = value


def _check_value_types(system: System, typed: dict[str, dict[str, _Value]]) -> None:
    """Refuse a value whose ssv type is not its variable's (an ssv:String for a Real); an FMU
    that cannot be read, or a name it lacks, is left to the static checks to report."""
    for component in system.components:
        try:
            variables = read_interface(component.fmu).variables
        except (InterfaceError, OSError):
            continue
        for name, value in typed[component.name].items():
            variable = variables.get(name)
            if variable is not None and SSV_TYPE.get(variable.type) != value.kind:
                raise SspError(f"{value.where}: ssv:{value.kind} value {value.value!r} for a "
                               f"variable the FMU declares {variable.type}; write it as "
                               f"ssv:{SSV_TYPE.get(variable.type, variable.type)}")


def _read_connection(element: ET.Element, file: _Document) -> Connection:
    ends = [element.get(a) for a in ("startElement", "startConnector", "endElement",
                                     "endConnector")]
    if not all(ends):
        raise SspError(f"{file}: connection {ends}: connections to the system's own "
                       "connectors are not supported (both ends must be components)")
    where = f"{file}: connection {ends[0]}.{ends[1]} -> {ends[2]}.{ends[3]}"
    transformation = None
    for child in element:
        if child.tag == _q("ssc", "LinearTransformation"):
            transformation = LinearTransformation(
                *(_finite(child.get(name, default), f"{where}: LinearTransformation {name}")
                  for name, default in (("factor", "1"), ("offset", "0"))))
        elif child.tag not in (_q("ssd", "ConnectionGeometry"), _q("ssd", "Annotations")):
            raise SspError(f"{where}: {child.tag} is not supported (of the transformations, "
                           "ssc:LinearTransformation is)")
    return Connection(Endpoint(ends[0], ends[1]), Endpoint(ends[2], ends[3]), transformation)


BASE_UNIT_EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _ssd_units(root: ET.Element) -> dict[str, dict[str, str]]:
    """Unit name -> BaseUnit attributes, from the SSD's ssd:Units."""
    return {unit.get("name", ""): dict(base.attrib) if (base := unit.find(
                "ssc:BaseUnit", NAMESPACES)) is not None else {}
            for unit in root.iterfind("ssd:Units/ssc:Unit", NAMESPACES)}


def _with_unit_conversion(connection: Connection, element: ET.Element,
                          components: list[Component],
                          ssd_units: dict[str, dict[str, str]]) -> Connection:
    """The connection with SSP's unit conversion folded into its transformation: between two
    Real units of one dimension (m and mm; their BaseUnits from the SSD's ssd:Units, else the
    FMUs' UnitDefinitions) SSP converts the value into the target's unit before any
    LinearTransformation, unless the connection says suppressUnitConversion="true". Anything
    else is left as it is for the static checks to judge (m into N: refused unless
    transformed)."""
    if element.get("suppressUnitConversion", "false").strip() in ("true", "1"):
        return connection
    by_name = {c.name: c for c in components}
    try:  # a missing component, variable or FMU is left to the checks, which report it
        ends = [(by_name[end.component].fmu,
                 read_interface(by_name[end.component].fmu).variables[end.variable])
                for end in (connection.source, connection.target)]
        if any(v.type != "Real" or not v.unit for _, v in ends) or \
                ends[0][1].unit == ends[1][1].unit:
            return connection
        source, target = (_base_unit(ssd_units.get(v.unit) or _fmu_units(Path(fmu)).get(v.unit))
                          for fmu, v in ends)
    except (KeyError, InterfaceError, OSError, zipfile.BadZipFile, ET.ParseError, ValueError):
        return connection
    if not source or not target or source[0] != target[0]:
        return connection
    factor, offset = source[1] / target[1], (source[2] - target[2]) / target[1]
    given = connection.transformation or LinearTransformation()
    return replace(connection, transformation=LinearTransformation(
        given.factor * factor, given.factor * offset + given.offset))


def _base_unit(attributes: dict[str, str] | None) -> tuple[tuple, float, float] | None:
    """(exponents, factor, offset) of a BaseUnit; None for no usable definition."""
    if not attributes:
        return None
    exponents = tuple(parse_integer(attributes.get(name, "0")) for name in BASE_UNIT_EXPONENTS)
    factor = parse_double(attributes.get("factor", "1"))
    offset = parse_double(attributes.get("offset", "0"))
    usable = math.isfinite(factor) and factor != 0 and math.isfinite(offset)
    return (exponents, factor, offset) if usable else None


def _finite(text: str, where: str) -> float:
    """The finite number an xs:double spells (no Python-only forms such as "1_0")."""
    try:
        number = parse_double(text)
    except ValueError:
        raise SspError(f"{where} {text!r} is not a number (XML Schema's xs:double)") from None
    if not math.isfinite(number):
        raise SspError(f"{where} {text!r} is not finite")
    return number


def _read_experiment(root: ET.Element, file: _Document,
                     components: list[Component]) -> Experiment:
    """DefaultExperiment's start and stop; the step from our annotation, else from the OSP
    one, else from the FMUs' own DefaultExperiment (_fmu_step)."""
    default = root.find("ssd:DefaultExperiment", NAMESPACES)
    found = {}
    if default is not None:
        found = {"start": default.get("startTime"), "stop": default.get("stopTime")}
        master = _quadcosim_master(root)
        osp = default.find(f"ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']/"
                           "osp:Algorithm/osp:FixedStepAlgorithm", NAMESPACES)
        if master is not None:
            found["step"] = master.get("communicationStepSize")
        elif osp is not None:
            found["step"] = osp.get("baseStepSize")
    values = {key: _finite(text, f"{file}: DefaultExperiment: {key}")
              for key, text in found.items() if text is not None}
    if "step" not in values:
        values["step"], values["step_note"] = _fmu_step(components)
    return Experiment(**values)


def _fmu_step(components: list[Component]) -> tuple[float, str]:
    """The step of a system whose description gives none, and a note saying how it was chosen:
    the DefaultExperiment stepSize the FMUs agree on; the smallest where they differ (no FMU
    is stepped coarser than it asks); Experiment's default where none gives one. An FMU that
    cannot be read is passed over (the static checks report it)."""
    declared = {}
    for component in components:
        try:
            step = read_interface(component.fmu, component.shown).default_step
        except InterfaceError:
            continue
        if step is not None and math.isfinite(step) and step > 0:
            declared[component.name] = step
    if not declared:
        step = Experiment().step
        return step, (f"step {step:.12g} s: neither the SSP nor any FMU's DefaultExperiment "
                      "gives one, so the default; choose one with --step")
    step = min(declared.values())
    if len(set(declared.values())) == 1:
        return step, (f"step {step:.12g} s: the SSP gives none, and it is the DefaultExperiment "
                      f"stepSize of every FMU that gives one ({', '.join(declared)})")
    listing = ", ".join(f"{name} {value:.12g} s" for name, value in declared.items())
    return step, (f"step {step:.12g} s: the SSP gives none and the FMUs' DefaultExperiment "
                  f"stepSizes differ ({listing}): the smallest; choose one with --step")


def _quadcosim_master(root: ET.Element) -> ET.Element | None:
    return root.find("ssd:DefaultExperiment/ssd:Annotations/"
                     f"ssc:Annotation[@type='{QC_ANNOTATION}']/qc:Master", NAMESPACES)
