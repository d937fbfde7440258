"""The paper study end to end: files, the paper's claims on the full scenario, repeatability."""

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator.plots import FIGURES, all_pulses, references
from orchestrator.report import _pulse_sentence
from orchestrator.study import pulse_response, run_study

REPO = Path(__file__).resolve().parents[2]
OUTPUTS = (*FIGURES, "table.md", "table.json", "report.md")
VOLATILE = ("wall_time_s", "real_time_factor")  # the only entries that may differ run to run


def png_size(path: Path) -> tuple[int, int]:
    header = path.read_bytes()[:24]
    assert header[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", header[16:24])


def stable_part(table: dict) -> dict:
    return {c: {k: v for k, v in m.items() if k not in VOLATILE} for c, m in table.items()}


@pytest.fixture(scope="module")
def short_study(fmu_dir, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("study_8s")
    run_study(fmu_dir=fmu_dir, out_dir=out, overrides={"plant.x0": 0.5}, stop=8.0,
              progress=False, echo=lambda _: None)
    return out


def test_a_short_study_writes_every_file(short_study):
    for name in OUTPUTS:
        assert (short_study / name).stat().st_size > 0, name
    for name in FIGURES:
        assert png_size(short_study / name) == (1200, 900), name
        assert (short_study / name).stat().st_size > 20_000, name  # drawn, not blank
    table = json.loads((short_study / "table.json").read_text())
    assert set(table) == {"idapbc", "backstepping"}
    markdown = (short_study / "table.md").read_text()
    assert "| metric | IDA-PBC | backstepping |" in markdown
    report = (short_study / "report.md").read_text()
    assert all(f"]({name})" in report for name in FIGURES)
    assert "docs/damping.md" in report and "Bouabdallah" in report
    # 8 s ends inside the transient: the report says what was run, the settled figures are n/a.
    # The start as run: --set's x0, the scenario's (or the FMU's) y0, z0; the change is named.
    assert ("Run: 8 s from t = 0 s, starting at (0.5, 1, 0) at rest, at a 1 ms communication "
            "step") in report
    assert "The runs are shorter than 11 s" in report
    assert "Changed from the scenario file: `plant.x0 = 0.5`." in report
    # The settings as run, not the scenario file's text: the paper's helix, noise and pulses.
    assert "the 'paper' helix is a smooth climbing helix" in report
    assert ("White noise of std 0.2 m/s2 on the x, y, z and 0.2 rad/s2 on the angular "
            "accelerations (seed 1), one draw per 1 ms step; force pulses of 10 N for 0.1 s "
            "along world +X at 4 s, +Y at 48 s, +Z at 80 s") in report
    # The 4 s pulse falls in the 8 s: one sentence per controller.
    assert report.count("- **Pulse at 4 s, ") == 2
    assert f"`quadcosim plot {short_study}/idapbc {short_study}/backstepping" in report
    assert table["idapbc"]["position_error_rms_after_10s_m"] is None
    assert "| position error RMS after 10 s [cm] | n/a | n/a |" in markdown
    assert table["idapbc"]["position_error_rms_m"] > 0.1  # the start is 1.1 m off the path


TABLE_ROWS = (  # the table the README shows, row for row
    "position error RMS, whole run [cm]", "position error max, whole run [cm]",
    "position error RMS after 10 s [cm]", "position error max after 10 s [cm]",
    "x error RMS after 10 s [cm]", "y error RMS after 10 s [cm]", "z error RMS after 10 s [cm]",
    "yaw error RMS, whole run [rad]", "yaw error RMS after 10 s [rad]", "max abs(phi) [deg]",
    "max abs(theta) [deg]", "steps with a clamped rotor command",
    "control effort, integral of sum Omega_i^2 [rad2/s]", "wall time of the run [s]",
    "real-time factor")


def test_the_table_has_every_row_with_the_values_of_table_json(short_study):
    table = json.loads((short_study / "table.json").read_text())
    lines = (short_study / "table.md").read_text().splitlines()[2:]
    cells = {line.split(" | ")[0].lstrip("| "): line.rstrip(" |").split(" | ")[1:]
             for line in lines}
    assert tuple(cells) == TABLE_ROWS
    for label, key, shown in (
            ("position error RMS, whole run [cm]", "position_error_rms_m",
             lambda v: f"{100 * v:.2f}"),
            ("yaw error RMS, whole run [rad]", "yaw_error_rms_rad", lambda v: f"{v:.4f}"),
            ("max abs(phi) [deg]", "max_abs_phi_deg", lambda v: f"{v:.1f}"),
            ("steps with a clamped rotor command", "saturated_steps", lambda v: f"{v:d}")):
        assert cells[label] == [shown(table[c][key]) for c in ("idapbc", "backstepping")]


def test_figures_are_redrawn_from_results_csv_alone(short_study, tmp_path):
    runs = []
    for controller in ("idapbc", "backstepping"):
        run = tmp_path / controller
        run.mkdir()
        (run / "results.csv").write_bytes((short_study / controller / "results.csv").read_bytes())
        runs.append(run)
    result = subprocess.run([sys.executable, "-m", "orchestrator", "plot", *map(str, runs),
                             "--output", str(tmp_path / "figs")], cwd=REPO,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    for name in FIGURES:
        assert png_size(tmp_path / "figs" / name) == (1200, 900)


@pytest.mark.slow
def test_the_full_paper_scenario_with_noise_meets_the_papers_claims(fmu_dir, tmp_path):
    first = run_study(fmu_dir=fmu_dir, out_dir=tmp_path / "a", progress=False,
                      echo=lambda _: None)
    for controller, m in first["table"].items():
        assert m["status"] == "completed", controller
        assert m["position_error_rms_after_10s_m"] < 0.03, controller
        assert m["max_abs_phi_deg"] < 40 and m["max_abs_theta_deg"] < 40, controller
    again = run_study(fmu_dir=fmu_dir, out_dir=tmp_path / "b", progress=False,
                      echo=lambda _: None)
    assert stable_part(again["table"]) == stable_part(first["table"])
    other = run_study(fmu_dir=fmu_dir, out_dir=tmp_path / "c", overrides={"plant.noise_seed": 2},
                      progress=False, echo=lambda _: None)
    assert stable_part(other["table"]) != stable_part(first["table"])
    for controller, m in other["table"].items():
        assert m["position_error_rms_after_10s_m"] < 0.03, controller
        assert m["max_abs_phi_deg"] < 40 and m["max_abs_theta_deg"] < 40, controller


def test_on_one_core_the_runs_go_one_after_the_other_with_their_progress(fmu_dir, tmp_path,
                                                                         monkeypatch):
    from orchestrator import batch
    from orchestrator.master import Observer
    from orchestrator.scenarios import PAPER

    seen: dict[str, int] = {}

    class Shown(Observer):
        def __init__(self, label: str) -> None:
            self.label = label

        def record(self, row: list) -> None:
            seen[self.label] = seen.get(self.label, 0) + 1

    monkeypatch.setattr(batch.os, "cpu_count", lambda: 1)
    monkeypatch.setattr(batch, "Progress", Shown)
    summaries = batch.run_controllers(PAPER, ("idapbc", "backstepping"), fmu_dir, tmp_path, {},
                                      0.1, labels={"idapbc": "IDA-PBC"})
    assert {c: s["status"] for c, s in summaries.items()} == {"idapbc": "completed",
                                                              "backstepping": "completed"}
    assert seen == {"IDA-PBC": 11, "backstepping": 11}  # rows at 0, 0.01, ..., 0.1 s


def error_run(t: np.ndarray, error: np.ndarray) -> np.ndarray:
    """A results table whose position error along x is `error` (m) at the times `t`."""
    names = ["time", "plant.x", "plant.y", "plant.z", "reference.x_ref", "reference.y_ref",
             "reference.z_ref"]
    data = np.zeros(len(t), dtype=[(n, float) for n in names])
    data["time"], data["plant.x"] = t, error
    return data


def test_a_pulse_is_measured_from_the_error_at_its_onset_not_the_second_before():
    # A transient decaying from 24 cm (3 s) to 4.5 cm (4 s), then a pulse at 4 s that lifts the
    # error to 16 cm at 4.5 s, then falls back to 4.5 cm by 5.2 s: the pulse shows, plainly.
    t = np.round(np.arange(300, 1000) * 0.01, 10)
    error = np.where(t < 4.0, 0.24 * np.exp(-(t - 3.0) * np.log(0.24 / 0.045)), 0.045)
    error += np.where((t >= 4.0) & (t <= 4.5), (t - 4.0) / 0.5 * 0.115, 0.0)
    error += np.where((t > 4.5) & (t < 5.2), 0.115 - (t - 4.5) / 0.7 * 0.115, 0.0)
    p = pulse_response(error_run(t, error), 4.0)
    assert p["error_at_onset_m"] == pytest.approx(0.045, rel=1e-9)
    assert p["peak_error_m"] == pytest.approx(0.16, rel=1e-9)
    assert p["left_band"] and p["band_m"] == pytest.approx(0.09, rel=1e-9)
    # Under 9 cm once 4.5 + 11.5 (1 - s / 0.7) <= 9 cm, s = 0.426 s after the peak: 4.93 s.
    assert p["recovery_s"] == pytest.approx(0.93, abs=1e-9)
    assert p["window_s"] == pytest.approx(5.0)
    sentence = _pulse_sentence("IDA-PBC", p)
    assert "rises from 4.50 cm at the pulse to 16.00 cm and is back within 9.00 cm" in sentence


def test_a_pulse_that_stays_in_its_band_has_no_recovery_and_one_near_the_end_says_its_window():
    t = np.round(np.arange(0, 1030) * 0.01, 10)  # the run ends 0.29 s after a pulse at 10 s
    error = 0.0102 + np.where((t >= 10.0) & (t <= 10.15), (t - 10.0) / 0.15 * 0.0065, 0.0)
    p = pulse_response(error_run(t, error), 10.0)
    assert not p["left_band"] and p["recovery_s"] is None
    assert p["window_s"] == pytest.approx(0.29, abs=1e-9)
    sentence = _pulse_sentence("backstepping", p)
    assert ("rises from 1.02 cm at the pulse to 1.67 cm in the 0.29 s after, within 2.04 cm "
            "(twice its value at the pulse, at least 1 cm)") in sentence
    flat = pulse_response(error_run(t, np.full(len(t), 0.05)), 10.0)
    assert _pulse_sentence("IDA-PBC", flat).startswith(
        "- **Pulse at 10 s, IDA-PBC**: hardly shows: the position error is 5.00 cm at the pulse")


def reference_run(t: np.ndarray, x_ref: np.ndarray, pulse_at: float | None = None) -> np.ndarray:
    names = ["time", "reference.x_ref", "reference.y_ref", "reference.z_ref",
             "reference.psi_ref", "disturbance.F_x"]
    data = np.zeros(len(t), dtype=[(n, float) for n in names])
    data["time"], data["reference.x_ref"] = t, x_ref
    if pulse_at is not None:
        data["disturbance.F_x"] = np.where((t >= pulse_at) & (t < pulse_at + 0.1), 10.0, 0.0)
    return data


def test_plots_draw_every_distinct_reference_and_every_runs_pulses():
    t = np.round(np.arange(2001) * 0.01, 10)
    helix = reference_run(t, np.cos(t), pulse_at=4.0)
    shorter = reference_run(t[:801], np.cos(t[:801]), pulse_at=6.0)  # the same path, 8 s of it
    hover = reference_run(t, np.ones(len(t)))
    # One path: drawn once, from the run that covers it longest.
    [(label, drawn)] = references({"short": shorter, "idapbc": helix})
    assert label == "reference" and drawn is helix
    # Two paths: one line each, named by the run it belongs to.
    assert [(label, len(d)) for label, d in references({"idapbc": helix, "hover": hover})] == [
        ("reference, IDA-PBC", 2001), ("reference, hover", 2001)]
    assert all_pulses({"idapbc": helix, "short": shorter, "hover": hover}) == [4.0, 6.0]
