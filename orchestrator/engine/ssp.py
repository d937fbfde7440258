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

import getpass
import hashlib
import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from urllib.parse import quote, unquote, urlparse
from urllib.request import url2pathname

from quadcosim.errors import SetupError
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
                           "exist (run `make fmus`)")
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


@dataclass(frozen=True)
class _Document:
    """An SSD or SSV being read: where its relative URIs resolve, and how messages name it
    (the user's archive, not its extracted copy)."""

    path: Path
    label: str

    @property
    def base(self) -> Path:
        return self.path.parent

    def __str__(self) -> str:
        return self.label


def read_ssp(path: Path) -> System:
    """The System in a `.ssp` archive or a bare `.ssd` file.

    An archive is extracted once into a cache folder under the temp folder, keyed by its
    SHA-256, and the components' FMU paths point at the extracted copies; a bare `.ssd`'s
    sources are relative to its folder. Parameter bindings are applied in document order
    (later values override earlier ones), system-level bindings (names `component.variable`)
    last.

    Parameters
    ----------
    path : Path
        A `.ssp` archive or a `.ssd` file.

    Returns
    -------
    System
        Its components, connections (with their linear transformations, SSP's unit
        conversions folded in) and experiment.

    Raises
    ------
    SspError
        Naming the file and the element, for a file that is missing, a folder, a damaged
        archive or no SSP, and for what a flat System cannot hold (nested systems,
        transformations other than linear, parameter mappings) or values that do not parse.
    """
    ssd = _locate(Path(path))
    root = _parse(ssd, "SystemStructureDescription", SSD_NS)
    system = root.find("ssd:System", NAMESPACES)
    if system is None:
        raise SspError(f"{ssd}: no ssd:System element")
    _reject_unsupported(system, ssd)
    components = [_read_component(e, ssd)
                  for e in system.iterfind("ssd:Elements/ssd:Component", NAMESPACES)]
    _apply_system_bindings(system, components, ssd)
    units = _ssd_units(root)
    connections = [_with_unit_conversion(_read_connection(e, ssd), e, components, units)
                   for e in system.iterfind("ssd:Connections/ssd:Connection", NAMESPACES)]
    return System(components, connections, _read_experiment(root, ssd, components),
                  root.get("name") or system.get("name") or "system")


def read_algorithm(path: Path) -> str | None:
    """The master algorithm quadcosim recorded in the SSP (None when another tool wrote it)."""
    ssd = _locate(Path(path))
    master = _quadcosim_master(_parse(ssd, "SystemStructureDescription", SSD_NS))
    return None if master is None else master.get("algorithm")


def _locate(path: Path) -> _Document:
    """The SSD to read: the file itself, or SystemStructure.ssd of the extracted archive."""
    if path.is_dir():
        raise SspError(f"{path} is a folder; give the .ssp archive or the .ssd file in it")
    if not path.is_file():
        raise SspError(f"{path}: no such file")
    if not zipfile.is_zipfile(path):
        if path.read_bytes()[:4] == b"PK\x03\x04":  # a zip whose end is missing
            raise SspError(f"{path}: damaged archive (truncated: no end of central directory)")
        return _Document(path, str(path))
    return _Document(_extract(path) / SSD_NAME, str(path))


def _extract(archive: Path) -> Path:
    """The archive's cache folder, keyed by its SHA-256 and reused while complete (a temp
    cleaner may have removed files from it)."""
    target = _cache_root() / hashlib.sha256(archive.read_bytes()).hexdigest()
    try:
        with zipfile.ZipFile(archive) as z:
            if SSD_NAME not in z.namelist():
                raise SspError(f"{archive}: not an SSP archive (no {SSD_NAME} at its root)")
            if not _is_complete(target, z):
                _extract_to(z, target)
    except zipfile.BadZipFile as error:
        raise SspError(f"{archive}: damaged archive ({error})") from None
    return target


def _cache_root() -> Path:
    """Per user, and refused when another user owns it: the cache holds code (FMU binaries)
    that would be loaded without a second look."""
    root = Path(tempfile.gettempdir()) / f"quadcosim-ssp-{getpass.getuser()}"
    root.mkdir(mode=0o700, exist_ok=True)
    if hasattr(os, "getuid") and root.stat().st_uid != os.getuid():
        raise SspError(f"{root} belongs to another user; remove it or set TMPDIR")
    return root


def _is_complete(folder: Path, archive: zipfile.ZipFile) -> bool:
    for entry in archive.infolist():
        file = folder / entry.filename
        if not entry.is_dir() and not (file.is_file() and file.stat().st_size == entry.file_size):
            return False
    return True


def _extract_to(archive: zipfile.ZipFile, target: Path) -> None:
    """Extract into a private folder renamed into place, so a concurrent or interrupted run
    never sees a partial one."""
    partial = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name[:12]}."))
    try:
        archive.extractall(partial)
        shutil.rmtree(target, ignore_errors=True)
        partial.rename(target)
    except OSError:
        if not target.is_dir():  # not simply lost a race with another extraction
            raise
    finally:
        shutil.rmtree(partial, ignore_errors=True)


def _parse(document: _Document, root_tag: str, namespace: str) -> ET.Element:
    try:
        root = ET.parse(document.path).getroot()
    except ET.ParseError as error:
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


def _read_component(element: ET.Element, file: _Document) -> Component:
    name = element.get("name", "")
    kind = element.get("type", FMU_TYPE)
    if kind != FMU_TYPE:
        raise SspError(f"{file}: component {name!r} has type {kind!r}; only FMUs ({FMU_TYPE}) "
                       "are supported")
    fmu = _resolve(element.get("source", ""), file.base)
    # An entry of the archive (its SSD extracted, the source relative, inside it): messages
    # name it as the archive's, not by its extracted copy.
    extracted = str(file.path) != file.label and fmu.is_relative_to(file.base.resolve())
    if not fmu.is_file():
        where = "in the archive" if extracted else f"({fmu})"
        raise SspError(f"{file}: component {name!r}: source {element.get('source')!r} not "
                       f"found {where}")
    for connector in element.iterfind("ssd:Connectors/ssd:Connector", NAMESPACES):
        _check_connector(connector, name, file)
    parameters: dict[str, ParameterValue] = {}
    for binding in element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NAMESPACES):
        parameters.update(_read_binding(binding, file, f"component {name!r}"))
    return Component(name, fmu, parameters,
                     f"{file}: {element.get('source')}" if extracted else "")


def _resolve(source: str, base: Path) -> Path:
    """A component source URI as a path: relative to the SSD's folder, or a file: URI."""
    uri = urlparse(source)
    if uri.scheme == "file":
        return Path(url2pathname(uri.path))
    return (base / unquote(uri.path)).resolve()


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


def _read_binding(binding: ET.Element, file: _Document, owner: str) -> dict[str, ParameterValue]:
    """The values of one ParameterBinding: its .ssv source, if any, then inline sets; names
    carry the binding's prefix."""
    kind = binding.get("type", PARAMETER_SET_TYPE)
    if kind != PARAMETER_SET_TYPE or binding.get("sourceBase", "SSD") != "SSD":
        raise SspError(f"{file}: {owner}: parameter binding of type {kind!r}, sourceBase "
                       f"{binding.get('sourceBase')!r} is not supported")
    sets = []
    source = binding.get("source")
    if source is not None:
        ssv = _Document(_resolve(source, file.base), f"{file}, {source}")
        if not ssv.path.is_file():
            raise SspError(f"{file}: {owner}: parameter file {source!r} not found")
        sets.append((_parse(ssv, "ParameterSet", SSV_NS), ssv))
    sets += [(s, file) for s in binding.iterfind("ssd:ParameterValues/ssv:ParameterSet",
                                                  NAMESPACES)]
    prefix = binding.get("prefix", "")
    values: dict[str, ParameterValue] = {}
    for parameter_set, where in sets:
        for parameter in parameter_set.iterfind("ssv:Parameters/ssv:Parameter", NAMESPACES):
            name = prefix + parameter.get("name", "")
            values[name] = _parameter_value(parameter, f"{where}: {owner}, parameter {name!r}")
    return values


BOOLEANS = {"true": True, "1": True, "false": False, "0": False}  # xs:boolean
PARSERS = {
    "Real": float,  # also takes xs:double's INF, -INF, NaN
    "Integer": int,
    "Boolean": lambda text: BOOLEANS[text.strip()],
    "String": str,
}


def _parameter_value(parameter: ET.Element, where: str) -> ParameterValue:
    """The typed value: float for Real, int for Integer, bool, str."""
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
            return PARSERS[kind](text)
        except (KeyError, ValueError):
            raise SspError(f"{where}: ssv:{kind} value {text!r} does not parse") from None
    raise SspError(f"{where}: no typed value (ssv:Real, ssv:Integer, ...)")


def _apply_system_bindings(system: ET.Element, components: list[Component],
                           file: _Document) -> None:
    """Bindings on the ssd:System, with names `component.variable`, override the components'."""
    by_name = {c.name: c for c in components}
    for binding in system.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NAMESPACES):
        for key, value in _read_binding(binding, file, "system").items():
            component, dot, variable = key.partition(".")
            if not dot or component not in by_name:
                raise SspError(f"{file}: system parameter {key!r} names no component; "
                               "components: " + ", ".join(by_name))
            by_name[component].parameters[variable] = value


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
    exponents = tuple(int(attributes.get(name, "0")) for name in BASE_UNIT_EXPONENTS)
    factor, offset = float(attributes.get("factor", "1")), float(attributes.get("offset", "0"))
    usable = math.isfinite(factor) and factor != 0 and math.isfinite(offset)
    return (exponents, factor, offset) if usable else None


def _finite(text: str, where: str) -> float:
    try:
        number = float(text)
    except ValueError:
        raise SspError(f"{where} {text!r} is not a number") from None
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
    values = {}
    for key, text in found.items():
        if text is None:
            continue
        try:
            values[key] = float(text)
        except ValueError:
            raise SspError(f"{file}: DefaultExperiment: {key} {text!r} is not a number") from None
        if not math.isfinite(values[key]):
            raise SspError(f"{file}: DefaultExperiment: {key} {text!r} is not finite")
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
