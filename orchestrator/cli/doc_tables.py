"""The generated sections of the docs: the interface tables, from the built FMUs'
modelDescription files so they cannot drift from what the FMUs declare, and the study's table
(`make readme` rewrites them; tests compare).

    python -m quadcosim.orchestrator.cli.doc_tables DOC.md FMU_DIR [TABLE.md [ROBUSTNESS.md]]
"""

import re
from pathlib import Path

from quadcosim.orchestrator.engine.interface import FmuInterface, read_interface

START, END = "<!-- interfaces:start -->", "<!-- interfaces:end -->"
TABLE_START, TABLE_END = "<!-- table:start -->", "<!-- table:end -->"
ROBUSTNESS_START, ROBUSTNESS_END = "<!-- robustness:start -->", "<!-- robustness:end -->"
ORDER = ("QuadrotorPlant", "IdaPbcController", "BacksteppingController", "ReferenceTrajectory",
         "ForcePulses")


def _cell(text) -> str:
    return str(text).replace("|", "\\|")


def interface_markdown(interface: FmuInterface) -> str:
    """One FMU's inputs, outputs and parameters as a markdown table."""
    feedthrough = ("outputs depend directly on the inputs (direct feedthrough)"
                   if interface.has_direct_feedthrough else "no output depends directly on an "
                   "input")
    lines = [f"#### {interface.model_identifier}", "", f"{interface.description}", "",
             f"*{feedthrough}; default step {interface.default_step} s*", "",
             "| variable | causality | type | unit | start | range | description |",
             "|---|---|---|---|---|---|---|"]
    for causality in ("input", "output", "parameter"):
        for v in interface.of_causality(causality):
            start = "" if v.start is None else v.start
            lines.append(f"| `{v.name}` | {causality} | {v.type} | {v.unit} | {start} | "
                         f"{v.range_text} | {_cell(v.description)} |")
    return "\n".join(lines) + "\n"


def interfaces_body(fmu_dir: Path) -> str:
    """The tables of every project FMU, in block-diagram order."""
    paths = [Path(fmu_dir) / f"{name}.fmu" for name in ORDER]
    return "\n".join(interface_markdown(read_interface(p)) for p in paths)


def _replace(text: str, start: str, end: str, body: str) -> str:
    pattern = re.compile(re.escape(start) + ".*?" + re.escape(end), re.S)
    return pattern.sub(lambda _: f"{start}\n{body}{end}", text)


def with_generated_sections(doc: Path, fmu_dir: Path, table: Path | None = None,
                            robustness: Path | None = None) -> str:
    """The text of `doc` with each generated section it has regenerated.

    Parameters
    ----------
    doc : Path
        A markdown file holding an interfaces section, a table section, or both.
    fmu_dir : Path
        The folder of the built FMUs the interface tables are read from.
    table : Path, optional
        The study's table.md, for the table section.
    robustness : Path, optional
        The robustness studies' summary.md, for the robustness section.

    Returns
    -------
    str
        The new text (the file is not written).

    Raises
    ------
    ValueError
        When `doc` holds no section that can be generated from what was given.
    """
    text = Path(doc).read_text(encoding="utf-8")
    found = False
    if START in text:
        text, found = _replace(text, START, END, interfaces_body(fmu_dir)), True
    if table is not None and TABLE_START in text:
        text, found = _replace(text, TABLE_START, TABLE_END, Path(table).read_text()), True
    if robustness is not None and ROBUSTNESS_START in text:
        text, found = _replace(text, ROBUSTNESS_START, ROBUSTNESS_END,
                               Path(robustness).read_text()), True
    if not found:
        raise ValueError(f"{doc} has no {START} section" + (
            "" if table is None else f" and no {TABLE_START} section"))
    return text


if __name__ == "__main__":
    import sys

    doc, fmu_dir = Path(sys.argv[1]), Path(sys.argv[2])
    table = Path(sys.argv[3]) if len(sys.argv) > 3 else None
    robustness = Path(sys.argv[4]) if len(sys.argv) > 4 else None
    new = with_generated_sections(doc, fmu_dir, table, robustness)
    changed = new != doc.read_text(encoding="utf-8")
    doc.write_text(new, encoding="utf-8")
    print(f"{doc}: generated sections {'updated' if changed else 'already current'}")
