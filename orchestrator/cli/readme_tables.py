"""The README's interface tables, generated from the built FMUs' modelDescription files so they
cannot drift from what the FMUs declare, and the study's table (`make readme` rewrites both;
a test compares)."""

import re
from pathlib import Path

from quadcosim.orchestrator.engine.interface import FmuInterface, read_interface

START, END = "<!-- interfaces:start -->", "<!-- interfaces:end -->"
TABLE_START, TABLE_END = "<!-- table:start -->", "<!-- table:end -->"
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


def _replace(text: str, start: str, end: str, body: str, where: Path) -> str:
    pattern = re.compile(re.escape(start) + ".*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise ValueError(f"{where} has no {start} ... {end} section")
    return pattern.sub(lambda _: f"{start}\n{body}{end}", text)


def readme_with_generated_sections(readme: Path, fmu_dir: Path, table: Path | None) -> str:
    """The README text with the interface tables (and the study table, if given) regenerated."""
    text = Path(readme).read_text(encoding="utf-8")
    text = _replace(text, START, END, interfaces_body(fmu_dir), readme)
    if table is not None:
        text = _replace(text, TABLE_START, TABLE_END, Path(table).read_text(), readme)
    return text


if __name__ == "__main__":
    import sys

    readme, fmu_dir = Path(sys.argv[1]), Path(sys.argv[2])
    table = Path(sys.argv[3]) if len(sys.argv) > 3 else None
    new = readme_with_generated_sections(readme, fmu_dir, table)
    changed = new != readme.read_text(encoding="utf-8")
    readme.write_text(new, encoding="utf-8")
    print(f"{readme}: generated sections {'updated' if changed else 'already current'}")
