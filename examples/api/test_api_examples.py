"""The API examples run as a user runs them: each script in its own process, from a folder
outside the source tree (so the project's FMUs are found from the installed package, not the
working directory), and what each prints holds."""

import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def run_example(name: str, folder: Path) -> str:
    """The script's output; it ran from `folder` and wrote there."""
    run = subprocess.run([sys.executable, str(HERE / f"{name}.py")], cwd=folder,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert (folder / "results" / "api_examples").is_dir()
    return run.stdout


def test_a_heavier_plant_settles_lower(tmp_path):
    out = run_example("parameter_change", tmp_path)
    errors = {float(m): float(e) for m, e in re.findall(
        r"m = ([\d.]+) kg: completed, height error over the last second ([+-][\d.]+) cm", out)}
    assert set(errors) == {2.24, 2.6}, out
    assert errors[2.6] < errors[2.24] - 1.0  # no integral action: the extra weight sags


def test_a_custom_observer_sees_every_row_of_both_laws(tmp_path):
    out = run_example("custom_observer", tmp_path)
    found = re.findall(r"(\w+): completed, largest tilt ([\d.]+) deg, within 10 cm from "
                       r"t = ([\d.]+) s", out)
    assert [law for law, *_ in found] == ["idapbc", "backstepping"], out
    for _, tilt, settled in found:
        assert 5.0 < float(tilt) < 60.0  # the start offset of 1.4 m needs a tilt, not a flip
        assert 0.0 < float(settled) < 8.0


def test_an_ssp_written_and_read_back_runs_to_the_same_numbers(tmp_path):
    out = run_example("ssp_round_trip", tmp_path)
    assert "4 components, 31 connections, stop 2 s, plant.x0 = 0.5" in out
    assert "201 rows each; the two runs are identical" in out
    assert (tmp_path / "results" / "api_examples" / "loop.ssp").is_file()
