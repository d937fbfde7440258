"""The docs' generated sections are current (interface tables from the FMUs, the study table
from docs/figures: `make readme` / `make docs-figures` regenerate them) and their links and
figures exist."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from quadcosim.orchestrator.cli.doc_tables import with_generated_sections

REPO = Path(__file__).resolve().parents[2]
TABLE = REPO / "docs/figures/table.md"
ROBUSTNESS = REPO / "docs/figures/robustness/summary.md"


@pytest.mark.parametrize("doc, table", [("README.md", TABLE), ("docs/results.md", TABLE),
                                        ("docs/interfaces.md", None)])
def test_generated_sections_are_current(fmu_dir, doc, table):
    path = REPO / doc
    expected = with_generated_sections(path, fmu_dir, table, ROBUSTNESS)
    assert path.read_text(encoding="utf-8") == expected, "run `make readme`"


def test_results_page_shows_every_committed_figure():
    text = (REPO / "docs/results.md").read_text(encoding="utf-8")
    for figure in sorted((REPO / "docs/figures").rglob("*.png")):
        assert f"](figures/{figure.relative_to(REPO / 'docs/figures')})" in text


@pytest.mark.parametrize("doc", ["README.md", *(str(p.relative_to(REPO))
                                                for p in sorted((REPO / "docs").glob("*.md")))])
def test_relative_links_lead_to_files(doc):
    path = REPO / doc
    targets = re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", path.read_text(encoding="utf-8"))
    missing = [t for t in targets if not (path.parent / t).exists()]
    assert not missing, f"{doc} links to missing files: {missing}"


def test_readme_stays_short():
    size = len((REPO / "README.md").read_text(encoding="utf-8").encode())
    assert size <= 12 * 1024, f"README.md is {size} bytes; move detail to docs/"


def test_readme_python_example_runs_as_written_from_any_folder(tmp_path, fmu_dir):
    text = (REPO / "README.md").read_text(encoding="utf-8")
    (block,) = re.findall(r"```python\n(.*?)```", text, re.S)
    script = block + "\nprint(outcome.result.status, len(outcome.data))\n"
    env = {**os.environ, "QUADCOSIM_FMU_DIR": str(fmu_dir)}
    run = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    status, rows = run.stdout.split()
    assert status == "completed" and int(rows) == 2001  # 20 s recorded every 10 ms, both ends
    assert (tmp_path / "results" / "x" / "summary.json").exists()
