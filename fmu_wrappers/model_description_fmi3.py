"""Complete the FMI 3.0 modelDescription.xml that pythonfmu3 writes, from the same variable
table as the FMI 2.0 one (model_description.py).

pythonfmu3 0.3.4 writes no units, no ranges, no output dependencies (read as "every output
depends on every input"), a fresh instantiationToken per build, and the value of its last
common option as canHandleVariableCommunicationStepSize. This module writes the units, display
units and declared ranges (with quadcosim's annotation of excluded ends and sub-step rules),
the direct feedthrough as value references, the capability flags of the FMI 2.0 build, and a
token derived from the bundled sources.
"""

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence

from quadcosim.fmu_wrappers.base import Var
from quadcosim.fmu_wrappers.binding_fmi3 import view
from quadcosim.fmu_wrappers.model_description import declarations, unit_definitions
from quadcosim.quantity import ANNOTATION_TOOL, SubstepRule

TIME = Var("time", "independent", "s", "Simulation time")
# FMI 3.0 spells "FMUState" where FMI 2.0 has "FMUstate".
FLAG_NAMES = {"canGetAndSetFMUstate": "canGetAndSetFMUState",
              "canSerializeFMUstate": "canSerializeFMUState"}


def complete(xml: bytes, variables: Sequence[Var], direct_feedthrough: bool, token: str,
             version: str, options: Mapping[str, bool],
             arrays: Sequence[tuple[str, str, int, str]] = (),
             rules: Sequence[SubstepRule] = ()) -> bytes:
    """The FMI 3.0 modelDescription with units, ranges, dependencies and a stable token, and
    in quadcosim's annotation the parameters' excluded ends and sub-step `rules` (as the FMI 2.0
    one: model_description.declarations).

    Parameters
    ----------
    xml : bytes
        pythonfmu3's modelDescription.xml.
    variables : sequence of Var
        The block's table, in value-reference order (`time` follows it).
    direct_feedthrough : bool
        Whether every output depends directly on every input.
    token : str
        The instantiationToken.
    version : str
        The model version.
    options : mapping of str to bool
        The co-simulation capability flags, by their FMI 2.0 names.
    arrays : sequence of tuple
        The array variant's arrays (binding_fmi3.view); none for the scalar interface.
    rules : sequence of SubstepRule
        The parameter set's sub-step rules (its SUBSTEP_RULES).

    Returns
    -------
    bytes
        The completed XML.
    """
    root = ET.fromstring(xml)
    root.set("instantiationToken", token)
    root.set("version", version)
    root.attrib.pop("generationDateAndTime", None)
    cosimulation = root.find("CoSimulation")
    for option, on in options.items():
        cosimulation.set(FLAG_NAMES.get(option, option), str(on).lower())
    root.insert(list(root).index(cosimulation) + 1, unit_definitions((*variables, TIME)))
    entries = view(variables, arrays)
    elements = {name: [variables[i] for i in indices] for name, indices, _ in entries}
    elements["time"] = [TIME]
    for element in root.find("ModelVariables"):
        covered = elements[element.get("name")]
        if len(covered) == 1:
            _describe(element, covered[0])
        else:
            _describe_array(element, covered)
    _write_structure(root.find("ModelStructure"),
                     [variables[indices[0]].causality for _, indices, _ in entries],
                     direct_feedthrough)
    declared = declarations(variables, rules)
    if declared is not None:  # after ModelStructure, as the schema has it
        annotations = ET.SubElement(root, "Annotations")
        ET.SubElement(annotations, "Annotation", type=ANNOTATION_TOOL).append(declared)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _describe(element: ET.Element, v: Var) -> None:
    """Unit, display unit, range and the shortest exact start of one variable element."""
    real = element.tag == "Float64"
    if real and element.get("start") is not None:
        element.set("start", repr(float(element.get("start"))))
    if real and v.unit:
        element.set("unit", v.unit)
        if v.display_unit:
            element.set("displayUnit", v.display_unit)
    for attribute, bound in (("min", v.minimum), ("max", v.maximum)):
        if bound is not None:
            element.set(attribute, repr(float(bound)) if real else str(bound))


def _describe_array(element: ET.Element, covered: Sequence[Var]) -> None:
    """The start values, and the unit and display unit its elements share (none where they
    differ: the state q mixes m and rad)."""
    if element.get("start") is not None:
        element.set("start", " ".join(repr(float(x)) for x in element.get("start").split()))
    for attribute, values in (("unit", {v.unit for v in covered}),
                              ("displayUnit", {v.display_unit for v in covered})):
        if len(values) == 1 and "" not in values:
            element.set(attribute, values.pop())


def _write_structure(structure: ET.Element, causalities: Sequence[str],
                     direct_feedthrough: bool) -> None:
    """Outputs with their dependencies (value references of the inputs) and InitialUnknowns;
    `causalities` by value reference."""
    for child in list(structure):
        structure.remove(child)
    inputs = [str(i) for i, c in enumerate(causalities) if c == "input"]
    outputs = [str(i) for i, c in enumerate(causalities) if c == "output"]
    attrib = {"dependencies": " ".join(inputs) if direct_feedthrough else ""}
    if direct_feedthrough and inputs:
        attrib["dependenciesKind"] = " ".join("dependent" for _ in inputs)
    for reference in outputs:
        ET.SubElement(structure, "Output", valueReference=reference, **attrib)
    for reference in outputs:
        # At initialization an output may depend on every parameter: say nothing narrower.
        ET.SubElement(structure, "InitialUnknown", valueReference=reference)
