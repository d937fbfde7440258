"""The sweep report from a runs.csv made here: the statistics and the sentences are the
numbers of the table (no simulation)."""

import json

import pytest
from scipy import stats

from quadcosim.orchestrator.studies.sweep.analysis import RECOVERED_M, load, paired, write_report
from quadcosim.orchestrator.studies.sweep.results import RunsWriter, header

VARIED = ["plant.x0", "plant.y0"]


def make_sweep(folder, error_of):
    """Both laws over a 3 x 3 grid of starts; error_of(controller, x, y) -> (status, error)."""
    writer = RunsWriter(folder / "runs.csv", header(VARIED))
    run_id = 0
    for controller in ("idapbc", "backstepping"):
        for i, x in enumerate((-1.0, 0.0, 1.0)):
            for j, y in enumerate((-1.0, 0.0, 1.0)):
                status, error = error_of(controller, x, y)
                writer.append({"run_id": run_id, "point": 3 * i + j, "controller": controller,
                               "plant.x0": x, "plant.y0": y, "seed": 1, "status": status,
                               "end_time_s": 12.0, "message": "",
                               "position_error_rms_after_10s_m": error,
                               "position_error_rms_m": error, "max_abs_phi_deg": 10.0})
                run_id += 1
    writer.close()
    spec = {"grid": {"plant.x0": [-1, 0, 1], "plant.y0": [-1, 0, 1]}}
    (folder / "sweep.json").write_text(json.dumps({"spec": spec, "varied": VARIED}))


def test_paired_difference_bootstrap_and_wilcoxon(tmp_path):
    def error_of(controller, x, y):
        base = 0.01 + 0.001 * (x + 2) * (y + 3)
        return "completed", base + (0.002 + 0.0001 * x if controller == "idapbc" else 0.0)

    make_sweep(tmp_path, error_of)
    result = paired(load(tmp_path))
    differences = [0.002 + 0.0001 * x for x in (-1.0, 0.0, 1.0) for _ in range(3)]
    assert result["pairs"] == 9 and result["second_better"] == 9
    assert result["mean_difference"] == pytest.approx(sum(differences) / 9, rel=1e-9)
    low, high = result["ci95"]
    assert min(differences) - 1e-12 <= low <= result["mean_difference"] <= high <= max(
        differences) + 1e-12
    assert result["wilcoxon_p"] == pytest.approx(stats.wilcoxon(differences).pvalue)
    assert result["wilcoxon_p"] < 0.05


@pytest.mark.slow  # matplotlib: four figures
def test_report_sentences_and_basin_come_from_the_table(tmp_path):
    def error_of(controller, x, y):
        if controller == "idapbc" and x == 1.0:
            return "diverged", None  # one column of the grid lost
        if controller == "backstepping" and (x, y) == (-1.0, -1.0):
            return "completed", 2 * RECOVERED_M  # ended, far off: not recovered
        return "completed", 0.02

    make_sweep(tmp_path, error_of)
    written = {p.name for p in write_report(tmp_path)}
    assert {"report.md", "table.md", "table.json", "heatmap.png", "distributions.png",
            "by_plant_x0.png", "by_plant_y0.png"} <= written
    table = json.loads((tmp_path / "table.json").read_text())
    assert table["controllers"]["idapbc"]["success_rate"] == pytest.approx(6 / 9)
    assert table["controllers"]["backstepping"]["success_rate"] == pytest.approx(8 / 9)
    assert table["basin"]["idapbc"]["recovered_fraction"] == pytest.approx(6 / 9)
    report = (tmp_path / "report.md").read_text()
    assert "IDA-PBC: 6 of 9 runs completed (3 left the model's domain" in report
    assert "success rate 66.7 %" in report and "success rate 88.9 %" in report
    assert "IDA-PBC 66.7 % of 9 points, backstepping 88.9 % of 9 points" in report
    assert "IDA-PBC succeeds in every run from -1 to 0, and least at 1 (0 %)" in report
