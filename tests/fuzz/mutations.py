"""Hypothesis strategies that damage real inputs: bytes flipped, inserted, deleted or cut off;
an XML tree with attributes, names, numbers and namespaces changed and elements dropped,
duplicated or moved; a zip archive with entries added, doubled, renamed, dropped, turned into
links or folders, or its SSD replaced."""

import copy
import io
import xml.etree.ElementTree as ET
import zipfile

from hypothesis import strategies as st

# Numbers as Python's float() reads them and XML Schema does not.
PYTHON_ONLY = st.sampled_from(["0_2", "1_000", "\u0661", "\u0663.5", "infinity", "-Infinity",
                               "nan", "inf", "1e5_0"])
# Spellings a reader must refuse or read exactly: Python-only forms, overflows, non-ASCII
# digits, XML Schema's specials, empties, and plain good numbers.
NUMBERS = st.one_of(
    PYTHON_ONLY,
    st.sampled_from(["0", "-0", "1e-3", "1e999", "-1e999", "NaN", "INF", "-INF", "nan", "inf",
                     "0_2", "1_000", "0x10", "1,5", " 2 ", "\u0661", "1e", ".", "+", "",
                     "2147483648", "-2147483649", "9" * 40, "1e-400", "true", "0.5.5"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-2**40, 2**40).map(str),
)
URIS = st.sampled_from(["file://[x/a.fmu", "http://[::1", "file:///etc/passwd", "//host/a.fmu",
                        "resources/%00.fmu", "resources/%2e%2e/%2e%2e/a.fmu", "../../a.fmu",
                        "resources/Integrator.fmu?x#y", "data:,x", ""])
TEXT = st.one_of(NUMBERS, URIS, st.text(max_size=12),
                 st.text(alphabet="ab./:%_[]\\ ", max_size=30))
NAMESPACES = ["http://ssp-standard.org/SSP1/SystemStructureDescription",
              "http://ssp-standard.org/SSP1/SystemStructureCommon",
              "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
              "urn:quadcosim:ssp-annotations:1", "urn:other", ""]
ATTRIBUTES = ["name", "source", "type", "kind", "value", "startTime", "stopTime", "stepSize",
              "communicationStepSize", "baseStepSize", "algorithm", "startElement",
              "startConnector", "endElement", "endConnector", "factor", "offset", "unit",
              "prefix", "sourceBase", "version", "suppressUnitConversion", "implementation"]
TAGS = ["System", "Elements", "Component", "Connectors", "Connector", "Connections",
        "Connection", "ParameterBindings", "ParameterBinding", "ParameterValues",
        "ParameterSet", "Parameters", "Parameter", "Real", "Integer", "Boolean", "String",
        "Enumeration", "Binary", "DefaultExperiment", "Annotations", "Annotation", "Master",
        "LinearTransformation", "MapEntry", "Units", "Unit", "BaseUnit",
        "SignalDictionaryReference", "ParameterMapping", "Whatever"]
HOSTILE_XML = [
    b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;'
    b'&a;&a;&a;&a;&a;"><!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;"><!ENTITY d "&c;&c;&c;&c;'
    b'&c;&c;&c;&c;&c;&c;">]><r>&d;&d;&d;&d;&d;&d;&d;&d;</r>',
    b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><r>&x;</r>',
    b'<?xml version="1.0" encoding="no-such-encoding"?><r/>',
    b"<" + b"a" * 100_000 + b"/>",
    b"<!--" + b"-" * 100_000 + b"-->",
    b"\xef\xbb\xbf\x00\x00",
    b"",
]


@st.composite
def mutated_bytes(draw, data: bytes, max_operations: int = 4) -> bytes:
    """`data` after 1 to `max_operations` byte edits."""
    data = bytearray(data)
    for _ in range(draw(st.integers(1, max_operations))):
        operation = draw(st.sampled_from(["flip", "insert", "delete", "truncate", "overwrite"]))
        at = draw(st.integers(0, max(len(data) - 1, 0)))
        if operation == "flip" and data:
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif operation == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif operation == "delete":
            del data[at:at + draw(st.integers(1, 64))]
        elif operation == "truncate":
            del data[at:]
        elif operation == "overwrite":
            chunk = draw(st.binary(min_size=1, max_size=8))
            data[at:at + len(chunk)] = chunk
    return bytes(data)


def _tag(namespace: str, name: str) -> str:
    return f"{{{namespace}}}{name}" if namespace else name


@st.composite
def mutated_tree(draw, document: bytes, max_operations: int = 3) -> bytes:
    """The XML `document` after 1 to `max_operations` structural edits, serialized again."""
    root = ET.fromstring(document)
    for _ in range(draw(st.integers(1, max_operations))):
        elements = list(root.iter())
        element = draw(st.sampled_from(elements))
        parents = {child: parent for parent in elements for child in parent}
        parent = parents.get(element)
        operation = draw(st.sampled_from(["set", "delete_attribute", "rename", "namespace",
                                          "remove", "duplicate", "move", "text"]))
        if operation == "set":
            names = sorted(element.attrib) or ATTRIBUTES
            element.set(draw(st.sampled_from(names) | st.sampled_from(ATTRIBUTES)), draw(TEXT))
        elif operation == "delete_attribute" and element.attrib:
            del element.attrib[draw(st.sampled_from(sorted(element.attrib)))]
        elif operation == "rename":
            namespace = element.tag[1:].partition("}")[0] if element.tag[0] == "{" else ""
            element.tag = _tag(namespace, draw(st.sampled_from(TAGS)))
        elif operation == "namespace":
            local = element.tag.rpartition("}")[2]
            element.tag = _tag(draw(st.sampled_from(NAMESPACES)), local)
        elif operation == "remove" and parent is not None:
            parent.remove(element)
        elif operation == "duplicate" and parent is not None:
            parent.insert(draw(st.integers(0, len(parent))), copy.deepcopy(element))
        elif operation == "move" and parent is not None:
            target = draw(st.sampled_from(elements))
            if target is not element and element not in target.iter():
                parent.remove(element)
                target.append(element)
        elif operation == "text":
            element.text = draw(TEXT)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def entries(archive: bytes) -> list[tuple[zipfile.ZipInfo, bytes]]:
    """The archive's entries and their contents, in order."""
    with zipfile.ZipFile(io.BytesIO(archive)) as z:
        return [(info, z.read(info)) for info in z.infolist()]


def pack(items: list[tuple[zipfile.ZipInfo, bytes]]) -> bytes:
    """A zip archive of `items` (duplicates allowed, as a hostile archive may hold them)."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for info, data in items:
            z.writestr(info, data)
    return out.getvalue()


ENTRY_NAMES = st.one_of(
    st.sampled_from(["SystemStructure.ssd", "resources/extra.ssv", "../escape.ssd",
                     "/absolute.fmu", "resources/", "resources/a/../b.fmu", "a" * 300,
                     "resources/Integrator.fmu"]),
    st.text(alphabet="abc/._-", min_size=1, max_size=20))


def _entry(name: str, *, method: int = zipfile.ZIP_DEFLATED, mode: int = 0o644) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = method
    info.external_attr = mode << 16
    return info


@st.composite
def mutated_archive(draw, archive: bytes, ssd_name: str = "SystemStructure.ssd") -> bytes:
    """The zip `archive` with its SSD tree-mutated, byte-mutated or replaced, and/or entries
    added, doubled, renamed, dropped, made links or folders, or stored uncompressed."""
    items = entries(archive)
    for _ in range(draw(st.integers(1, 3))):
        operation = draw(st.sampled_from(["tree", "ssd_bytes", "hostile", "add", "double",
                                          "rename", "drop", "link", "folder", "stored"]))
        at = draw(st.integers(0, len(items) - 1)) if items else 0
        ssd = next((k for k, (info, _) in enumerate(items) if info.filename == ssd_name), None)
        if operation in ("tree", "ssd_bytes", "hostile") and ssd is not None:
            info, data = items[ssd]
            try:
                data = (draw(mutated_tree(data)) if operation == "tree"
                        else draw(mutated_bytes(data)) if operation == "ssd_bytes"
                        else draw(st.sampled_from(HOSTILE_XML)))
            except (ET.ParseError, LookupError):  # an earlier edit left no tree to edit
                data = draw(mutated_bytes(data))
            items[ssd] = (_entry(ssd_name), data)
        elif operation == "add":
            items.append((_entry(draw(ENTRY_NAMES)), draw(st.binary(max_size=64))))
        elif operation == "double" and items:
            items.append(items[at])
        elif operation == "rename" and items:
            items[at] = (_entry(draw(ENTRY_NAMES)), items[at][1])
        elif operation == "drop" and items:
            del items[at]
        elif operation == "link" and items:
            items[at] = (_entry(items[at][0].filename, mode=0o120777), b"../../../etc/passwd")
        elif operation == "folder" and items:
            items[at] = (_entry(items[at][0].filename.rstrip("/") + "/", mode=0o40755), b"")
        elif operation == "stored" and items:
            items[at] = (_entry(items[at][0].filename, method=zipfile.ZIP_STORED), items[at][1])
    return pack(items)
