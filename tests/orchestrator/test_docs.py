"""The README's generated sections are current: interface tables from the FMUs, the study table
from docs/figures (`make readme` / `make docs-figures` regenerate them)."""

from pathlib import Path

from quadcosim.orchestrator.cli.readme_tables import readme_with_generated_sections

REPO = Path(__file__).resolve().parents[2]


def test_readme_interface_tables_and_study_table_are_current(fmu_dir):
    readme = REPO / "README.md"
    expected = readme_with_generated_sections(readme, fmu_dir, REPO / "docs/figures/table.md")
    assert readme.read_text(encoding="utf-8") == expected, "run `make readme`"


def test_readme_shows_every_committed_figure():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    for figure in sorted((REPO / "docs/figures").glob("*.png")):
        assert f"](docs/figures/{figure.name})" in text
