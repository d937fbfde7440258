"""docs/importing.md stays true: the
one-step-delay figures it quotes are the ones test_cross_tool measures, and its Python examples
print what it says they print."""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from quadcosim.orchestrator.engine.ssp import write_ssp
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario
from tests.interop.cosim import GAUSS_SEIDEL_VS_JACOBI

DOC = Path(__file__).resolve().parents[2] / "docs" / "importing.md"
pytestmark = pytest.mark.interop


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


def printed_examples() -> list[tuple[str, str]]:
    """(code, what the page says it printed) for every Python example that has its output."""
    text = DOC.read_text(encoding="utf-8")
    return re.findall(r"```python\n(.*?)```\n\nPrinted here: `([^`]*)`", text, re.S)


def test_the_page_has_its_printed_examples():
    assert len(printed_examples()) == 2  # fmpy.ssp and libcosimpy


@pytest.mark.parametrize("index", [0, 1], ids=["fmpy.ssp", "libcosimpy"])
def test_an_example_prints_what_the_page_says(fmu_dir, tmp_path, index):
    # Exactly, digit for digit: the page quotes this machine's output (another libm could move
    # the last digit; rerun the example and update the page then).
    code, printed = printed_examples()[index]
    ssp = write_ssp(closed_loop(load_scenario(), fmu_dir, "idapbc"), tmp_path / "loop.ssp")
    assert '"fmus/paper_idapbc.ssp"' in code
    code = code.replace('"fmus/paper_idapbc.ssp"', repr(str(ssp)))
    env = {**os.environ, "TMPDIR": str(tmp_path)}  # fmpy leaves its unzipped copies there
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == printed


def test_fmpy_simulate_ends_where_the_page_says(fmu_dir, tmp_path):
    text = DOC.read_text(encoding="utf-8")
    command = re.search(r"\.venv/bin/python -m fmpy simulate (.*?--output-file \S+)", text,
                        re.S).group(1).replace("\\\n", " ")
    args = shlex.split(command)
    args[0] = str(fmu_dir / "QuadrotorPlant.fmu")
    args[-1] = str(tmp_path / "plant.csv")
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    run = subprocess.run([sys.executable, "-m", "fmpy", "simulate", *args], capture_output=True,
                         text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stderr
    quoted = re.search(r"`fmpy simulate` above ends\n`([^`]*)`", text).group(1)
    last = (tmp_path / "plant.csv").read_text().strip().splitlines()[-1].split(",")
    assert [float(v) for v in last[1:]] == [float(v) for v in quoted.split()]
