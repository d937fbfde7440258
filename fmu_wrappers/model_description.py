"""Complete the modelDescription.xml that pythonfmu writes, from the wrapper's variable table.

pythonfmu 0.7 writes no units, no output dependencies (which importers read as "every output
depends on every input"), no InitialUnknowns, and a fresh GUID per build. This module adds
UnitDefinitions, unit/displayUnit attributes, the parameters' declared ranges (min/max, and
which of those ends are excluded, and the rules tying parameters to the step, as a vendor
annotation: FMI's min and max are inclusive),
truthful ModelStructure dependencies and InitialUnknowns, and sets a GUID derived from the
bundled sources, so rebuilding the same source gives the same GUID.
"""

import uuid
import xml.etree.ElementTree as ET
from collections.abc import Sequence

from quadcosim.fmu_wrappers.base import Var
from quadcosim.quantity import ANNOTATION_TOOL, DISPLAY_UNITS, SubstepRule

# SI base-unit exponents of every unit the wrappers use (FMI 2.0 BaseUnit attributes).
BASE_UNITS: dict[str, dict[str, int]] = {
    "m": {"m": 1},
    "kg": {"kg": 1},
    "s": {"s": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "rad2/s2": {"rad": 2, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m/rad2": {"kg": 1, "m": 2, "s": -2, "rad": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "kg.m2": {"kg": 1, "m": 2},
    "N.s2/rad2": {"kg": 1, "m": 1, "rad": -2},
    "N.m.s2/rad2": {"kg": 1, "m": 2, "rad": -2},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "kg/s2": {"kg": 1, "s": -2},
    "kg/s": {"kg": 1, "s": -1},
    "kg.m2/s2": {"kg": 1, "m": 2, "s": -2},
    "kg.m2/s": {"kg": 1, "m": 2, "s": -1},
    "J.s2/rad2": {"kg": 1, "m": 2, "rad": -2},
}
GUID_NAMESPACE = uuid.UUID("6f1c3f9e-5d1e-4c55-9a53-2f3c6b1f7a10")


def stable_guid(digest: str) -> str:
    return "{" + str(uuid.uuid5(GUID_NAMESPACE, digest)) + "}"


def unit_definitions(variables) -> ET.Element:
    """FMI UnitDefinitions (the same in 2.0 and 3.0) for the units of `variables`."""
    units = sorted({v.unit for v in variables if v.unit})
    unknown = [u for u in units if u not in BASE_UNITS]
    if unknown:
        raise ValueError(f"units without a base-unit definition: {unknown}")
    node = ET.Element("UnitDefinitions")
    for name in units:
        unit = ET.SubElement(node, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in BASE_UNITS[name].items()})
        for display, (base, factor) in DISPLAY_UNITS.items():
            if base == name:
                ET.SubElement(unit, "DisplayUnit", name=display, factor=repr(factor))
    return node


def _excluded_ends(variables: Sequence[Var]) -> ET.Element | None:
    """<ExcludedBounds><Variable name="m" min="excluded"/>...: the variables whose declared min
    or max is an open end (None when no variable has one)."""
    node = ET.Element("ExcludedBounds")
    for v in variables:
        ends = {end: "excluded" for end, excluded in (("min", v.excludes_minimum),
                                                      ("max", v.excludes_maximum)) if excluded}
        if ends:
            ET.SubElement(node, "Variable", name=v.name, **ends)
    return node if len(node) else None


def declarations(variables: Sequence[Var],
                 rules: Sequence[SubstepRule]) -> ET.Element | None:
    """<Parameters>: the excluded ends, then <SubstepRule substeps="n_substeps"
    lag="tau_rotor"/> per rule (None when there is neither), in quadcosim's annotation of
    either FMI version. One element: FMI 2.0's schema lets a Tool annotation hold one, of any
    content."""
    node = ET.Element("Parameters")
    excluded = _excluded_ends(variables)
    if excluded is not None:
        node.append(excluded)
    for rule in rules:
        ET.SubElement(node, "SubstepRule", substeps=rule.substeps, lag=rule.lag)
    return node if len(node) else None


def complete(xml: bytes, variables: Sequence[Var], direct_feedthrough: bool, digest: str,
             version: str, rules: Sequence[SubstepRule] = ()) -> bytes:
    """The modelDescription with units, dependencies, InitialUnknowns and a stable GUID, and
    in quadcosim's vendor annotation the parameters' excluded ends and sub-step `rules`."""
    root = ET.fromstring(xml)
    root.set("guid", stable_guid(digest))
    root.set("version", version)
    root.attrib.pop("generationDateAndTime", None)
    position = list(root).index(root.find("CoSimulation")) + 1
    root.insert(position, unit_definitions(variables))

    scalars = root.find("ModelVariables").findall("ScalarVariable")
    by_name = {v.name: v for v in variables}
    for element in scalars:
        v = by_name[element.get("name")]
        typed = element[0]
        if typed.tag == "Real" and typed.get("start") is not None:
            typed.set("start", repr(float(typed.get("start"))))  # shortest exact form
        if typed.tag == "Real" and v.unit:
            typed.set("unit", v.unit)
            if v.display_unit:
                typed.set("displayUnit", v.display_unit)
        for attribute, bound in (("min", v.minimum), ("max", v.maximum)):
            if bound is not None:
                typed.set(attribute, repr(float(bound)) if typed.tag == "Real" else str(bound))

    declared = declarations(variables, rules)
    if declared is not None:
        annotations = ET.Element("VendorAnnotations")
        ET.SubElement(annotations, "Tool", name=ANNOTATION_TOOL).append(declared)
        root.insert(list(root).index(root.find("ModelVariables")), annotations)

    inputs = [str(i + 1) for i, v in enumerate(variables) if v.causality == "input"]
    dependencies = " ".join(inputs) if direct_feedthrough else ""
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = [str(i + 1) for i, v in enumerate(variables) if v.causality == "output"]
    if outputs:
        out_node = ET.SubElement(structure, "Outputs")
        initial_node = ET.SubElement(structure, "InitialUnknowns")
        for index in outputs:
            attrib = {"index": index, "dependencies": dependencies}
            if dependencies:
                attrib["dependenciesKind"] = " ".join("dependent" for _ in inputs)
            ET.SubElement(out_node, "Unknown", attrib)
            # At initialization an output may depend on every parameter: say nothing narrower.
            ET.SubElement(initial_node, "Unknown", index=index)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
