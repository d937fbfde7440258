"""`quadcosim sweep --controller` with names and FMU paths, several of them: every pair of
laws compared on the same points, and a sweep over the plant's rotor lag."""

import itertools
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from quadcosim.orchestrator.cli.commands import run_command
from quadcosim.orchestrator.studies.sweep.results import read_rows

METRIC = "position_error_rms_m"


@pytest.fixture(scope="module")
def three_way(tmp_path_factory, fmu_dir) -> tuple[Path, str]:
    """A 1 s sweep of idapbc, backstepping and a controller FMU given by its path (a copy of
    IDA-PBC's, so that its pair with idapbc must be equal everywhere), over tau_rotor 0, 0.02."""
    folder = tmp_path_factory.mktemp("three_way")
    mine = folder / "Mine.fmu"
    shutil.copy(fmu_dir / "IdaPbcController.fmu", mine)
    code = run_command(["sweep", "--controller", "idapbc,backstepping", "--controller",
                        str(mine), "--vary", "plant.tau_rotor=0,0.02", "--stop-time", "1",
                        "--workers", "2", "--fmu-dir", str(fmu_dir),
                        "--output", str(folder / "out")])
    assert code == 0
    return folder / "out", str(mine)


@pytest.mark.slow
def test_every_law_runs_every_point_and_the_lag_changes_the_flight(three_way):
    out, mine = three_way
    _, rows = read_rows(out / "runs.csv")
    assert [r["controller"] for r in rows] == ["idapbc"] * 2 + ["backstepping"] * 2 + [mine] * 2
    assert [r["plant.tau_rotor"] for r in rows] == ["0.0", "0.02"] * 3
    assert all(r["status"] == "completed" for r in rows)
    for law in ("idapbc", "backstepping", mine):
        without, lagged = (float(r[METRIC]) for r in rows if r["controller"] == law)
        assert abs(lagged - without) > 1e-4  # 20 ms of lag is felt within 1 s


@pytest.mark.slow
def test_the_paired_statistics_compare_every_pair_on_the_same_points(three_way):
    out, mine = three_way
    _, rows = read_rows(out / "runs.csv")
    error = {(r["controller"], r["point"]): float(r[METRIC]) for r in rows}
    pairs = json.loads((out / "table.json").read_text())["paired"]
    laws = ["idapbc", "backstepping", mine]
    assert [(p["first"], p["second"]) for p in pairs] == list(itertools.combinations(laws, 2))
    for pair in pairs:
        differences = [error[pair["first"], point] - error[pair["second"], point]
                       for point in ("0", "1")]
        assert pair["pairs"] == 2
        assert pair["mean_difference"] == pytest.approx(np.mean(differences), abs=1e-15)
    same = pairs[1]  # idapbc against the copy of its own FMU: the same runs
    assert same["mean_difference"] == 0.0 and same["wilcoxon_p"] is None
    report = (out / "report.md").read_text()
    assert report.count("Paired over 2 points") == 3
    assert "IDA-PBC's `position_error_rms_m` is on average 0.000 cm" in report
    assert "| Mine | 2 | 2 |" in report  # a path is named by its FMU's stem


def test_controllers_that_cannot_run_are_refused_by_name(tmp_path, capsys, fmu_dir):
    other = tmp_path / "other"
    other.mkdir()
    for folder in (tmp_path, other):
        shutil.copy(fmu_dir / "IdaPbcController.fmu", folder / "Twin.fmu")
    common = ["--vary", "plant.m=2", "--fmu-dir", str(fmu_dir), "--output", str(tmp_path / "o")]
    code = run_command(["sweep", "--controller", f"lqr,{tmp_path / 'Twin.fmu'}",
                        "--controller", str(other / "Twin.fmu"), *common])
    error = capsys.readouterr().err
    assert code == 2 and "Traceback" not in error
    assert "controller 'lqr' is not one of idapbc, backstepping, both, nor the path" in error
    assert "two share the name Twin" in error
    absent = tmp_path / "absent.fmu"
    assert run_command(["sweep", "--controller", f"idapbc,{absent}", *common]) == 2
    error = capsys.readouterr().err
    assert f"controller {absent}: {absent} is not a readable FMU" in error
    assert "make fmus" not in error and not (tmp_path / "o").exists()
