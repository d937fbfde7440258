"""The sweep report from a runs.csv made here: the statistics and the sentences are the
numbers of the table (no simulation)."""

import json
import math

import pytest
from scipy import stats

from quadcosim.orchestrator.studies.sweep.analysis import (
    RECOVERED_M,
    _dimension_sentence,
    _paired_sentence,
    load,
    paired,
    write_report,
)
from quadcosim.orchestrator.studies.sweep.results import RunsWriter, header
from quadcosim.orchestrator.studies.sweep.robustness import _seeds_sentence, _tilt_sentence

VARIED = ["plant.x0", "plant.y0"]


def make_sweep(folder, error_of, levels=(-1.0, 0.0, 1.0)):
    """Both laws over a grid of starts (`levels` x `levels`); error_of(controller, x, y) ->
    (status, error)."""
    writer = RunsWriter(folder / "runs.csv", header(VARIED))
    run_id = 0
    for controller in ("idapbc", "backstepping"):
        for i, x in enumerate(levels):
            for j, y in enumerate(levels):
                status, error = error_of(controller, x, y)
                writer.append({"run_id": run_id, "point": len(levels) * i + j,
                               "controller": controller,
                               "plant.x0": x, "plant.y0": y, "seed": 1, "status": status,
                               "end_time_s": 12.0, "message": "",
                               "position_error_rms_after_10s_m": error,
                               "position_error_rms_m": error, "max_abs_phi_deg": 10.0})
                run_id += 1
    writer.close()
    spec = {"grid": {"plant.x0": list(levels), "plant.y0": list(levels)}}
    (folder / "sweep.json").write_text(json.dumps({"spec": spec, "varied": VARIED}))


def test_paired_difference_bootstrap_and_wilcoxon(tmp_path):
    def error_of(controller, x, y):
        base = 0.01 + 0.001 * (x + 2) * (y + 3)
        return "completed", base + (0.002 + 0.0001 * x if controller == "idapbc" else 0.0)

    levels = (-1.0, 0.0, 1.0, 2.0)
    make_sweep(tmp_path, error_of, levels)
    result = paired(load(tmp_path))
    differences = [error_of("idapbc", x, y)[1] - error_of("backstepping", x, y)[1]
                   for x in levels for y in levels]  # 0.002 + 0.0001 x, to rounding
    assert result["pairs"] == 16 and result["second_better"] == 16
    assert result["mean_difference"] == pytest.approx(sum(differences) / 16, rel=1e-9)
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


def test_too_few_pairs_get_no_interval_and_no_verdict_resting_on_one(tmp_path):
    def error_of(controller, x, y):  # 4 pairs of 7.714 or 7.738 cm
        return "completed", 0.01 + (0.07714 + 0.00024 * (y > 0) if controller == "idapbc"
                                    else 0.0)

    make_sweep(tmp_path, error_of, levels=(0.0, 1.0))
    result = paired(load(tmp_path))
    assert result["pairs"] == 4 and result["ci95"] is None
    sentence = _paired_sentence(result)
    assert "no confidence interval: a bootstrap of 4 pairs, fewer than 10" in sentence
    assert "CI" not in sentence and "zero" not in sentence
    assert "Wilcoxon signed-rank p = 0.125" in sentence and "cannot go below" in sentence
    seeds = {"controllers": {}, "paired": [{**result, "first": "idapbc",
                                            "second": "backstepping"}]}
    verdict = _seeds_sentence(seeds)
    assert "too few seeds for a confidence interval or a verdict" in verdict
    assert "similar performance" not in verdict and "CI" not in verdict


def test_from_ten_pairs_on_the_interval_and_its_verdict_are_given(tmp_path):
    def error_of(controller, x, y):
        return "completed", 0.01 + (0.001 * (x + 2) if controller == "idapbc" else 0.0)

    make_sweep(tmp_path, error_of, levels=(0.0, 1.0, 2.0, 3.0))
    result = paired(load(tmp_path))
    assert result["pairs"] == 16
    assert "95 % bootstrap CI of IDA-PBC - backstepping: [" in _paired_sentence(result)
    assert _paired_sentence(result).endswith("the confidence interval excludes zero.")


def test_a_dimension_says_at_for_one_value_and_lists_a_broken_range():
    assert _dimension_sentence("idapbc", [(1.8, 1.0, 0.01), (2.2, 0.5, 0.02)]) == (
        "IDA-PBC succeeds in every run at 1.8, and least at 2.2 (50 %)")
    assert _dimension_sentence("idapbc", [(1.0, 1.0, 0.0), (2.0, 1.0, 0.0), (3.0, 0.0, 0.0)]
                               ) == ("IDA-PBC succeeds in every run from 1 to 2, and least at 3 "
                                     "(0 %)")
    assert _dimension_sentence("idapbc", [(1.0, 1.0, 0.0), (2.0, 0.2, 0.0), (3.0, 1.0, 0.0)]
                               ) == ("IDA-PBC succeeds in every run at 1 and 3, and least at 2 "
                                     "(20 %)")


def tilt_table(shares):
    points = [[math.radians(2 * i), share, 0.01] for i, share in enumerate(shares)]
    return {"by_dimension": {"controller.alpha_d": {"idapbc": points}}}


def test_the_tilt_verdict_describes_the_shape_not_only_the_ends():
    ups_and_downs = _tilt_sentence(tilt_table([0.0, 0.16, 0.20, 0.24, 0.20, 0.24]))
    assert "; it is not monotonic: highest at 6 and 10 deg, lowest at 0 deg." in ups_and_downs
    assert "grows" not in ups_and_downs
    assert "; it grows from 0 to 4 deg." in _tilt_sentence(tilt_table([0.0, 0.2, 0.2]))
    assert "; it shrinks from 0 to 4 deg." in _tilt_sentence(tilt_table([0.5, 0.2, 0.1]))
    assert "; it does not change from 0 to 2 deg." in _tilt_sentence(tilt_table([0.3, 0.3]))
