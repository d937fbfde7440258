"""docs/importing.md stays true: its interface tables are the FMUs' current ones, and the
one-step-delay figures it quotes are the ones test_cross_tool measures."""

from pathlib import Path

import pytest

from orchestrator.docs import readme_with_generated_sections
from tests.interop.cosim import GAUSS_SEIDEL_VS_JACOBI

DOC = Path(__file__).resolve().parents[2] / "docs" / "importing.md"
pytestmark = pytest.mark.interop


def test_interface_tables_are_current(fmu_dir):
    expected = readme_with_generated_sections(DOC, fmu_dir, None)
    assert DOC.read_text(encoding="utf-8") == expected, (
        "run `python -m orchestrator.docs docs/importing.md fmus`")


def short(value: float) -> str:
    """6.2e-03 -> 6.2e-3, as the page writes them."""
    mantissa, exponent = f"{value:.1e}".split("e")
    return f"{mantissa}e{int(exponent)}"


@pytest.mark.parametrize("controller, label", [("idapbc", "IDA-PBC"),
                                               ("backstepping", "backstepping")])
def test_the_quoted_one_step_delay_is_the_measured_one(controller, label):
    rows = [line for line in DOC.read_text(encoding="utf-8").splitlines()
            if line.startswith(f"| {label} | ") and "[" in line and "engine" not in line
            and line.count("|") == 6]
    assert len(rows) == 1, rows
    cells = [c.split("[")[0].strip() for c in rows[0].strip("|").split("|")[1:]]
    expected = [short(v) for v in GAUSS_SEIDEL_VS_JACOBI[controller].values()]
    assert cells == expected
