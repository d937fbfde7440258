"""The paper study end to end: files, the paper's claims on the full scenario, repeatability."""

import json
import math
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from quadcosim.orchestrator.studies.batch import study_system
from quadcosim.orchestrator.studies.plots import FIGURES
from quadcosim.orchestrator.studies.report import max_is_start_offset
from quadcosim.orchestrator.studies.scenarios import load_scenario
from quadcosim.orchestrator.studies.study import check_study, run_study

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
            "along world +X at 4 s, acting at the rotation centre B.") in report  # in the 8 s
    # The 4 s pulse falls in the 8 s: one sentence per controller.
    assert report.count("- **Pulse at 4 s, ") == 2
    assert f"`quadcosim plot {short_study} --output {short_study}`" in report
    assert table["idapbc"]["position_error_rms_after_10s_m"] is None
    assert "| position error RMS after 10 s [cm] | n/a | n/a |" in markdown
    assert table["idapbc"]["position_error_rms_m"] > 0.1  # the start is 1.1 m off the path


TABLE_ROWS = (  # the table the README shows, row for row
    "position error RMS, whole run [cm]", "position error max, whole run [cm]",
    "position error RMS after 10 s [cm]", "position error max after 10 s [cm]",
    "x error RMS after 10 s [cm]", "y error RMS after 10 s [cm]", "z error RMS after 10 s [cm]",
    "yaw error RMS, whole run [deg]", "yaw error RMS after 10 s [deg]", "max abs(phi) [deg]",
    "max abs(theta) [deg]", "steps with a clamped rotor command",
    "control effort, integral of sum Omega_i^2 [rad2/s]",
    "control effort beyond hover, integral of sum abs(Omega_i^2 - m g / (4 b cos alpha)) "
    "[rad2/s]",
    "wall time of the run [s]",
    "real-time factor")


def test_the_table_has_every_row_with_the_values_of_table_json(short_study):
    table = json.loads((short_study / "table.json").read_text())
    lines = [line for line in (short_study / "table.md").read_text().splitlines()[2:]
             if line.startswith("|")]
    cells = {line.split(" | ")[0].lstrip("| "): line.rstrip(" |").split(" | ")[1:]
             for line in lines}
    # The whole-run maximum is left out when it is each run's start offset (the 8 s run
    # starts 1.1 m off the path and never strays farther).
    assert max_is_start_offset(table)
    assert tuple(cells) == tuple(r for r in TABLE_ROWS
                                 if r != "position error max, whole run [cm]")
    assert "so the whole-run maximum is left out" in (short_study / "table.md").read_text()
    for label, key, shown in (
            ("position error RMS, whole run [cm]", "position_error_rms_m",
             lambda v: f"{100 * v:.2f}"),
            ("yaw error RMS, whole run [deg]", "yaw_error_rms_rad",
             lambda v: f"{math.degrees(v):.3f}"),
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
    result = subprocess.run([sys.executable, "-m", "quadcosim", "plot", *map(str, runs),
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
    from quadcosim.orchestrator.engine.master import Observer
    from quadcosim.orchestrator.studies import batch
    from quadcosim.orchestrator.studies.scenarios import PAPER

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


def test_a_pulse_between_two_recorded_rows_is_still_analysed(fmu_dir, tmp_path):
    # Hovering where it starts, no noise; 4 ms of 100 N from 2.005 s: no 10 ms row sees the
    # force, the vehicle does (its error more than doubles).
    narrow = {"reference.path": 1, "plant.z0": 1.0, "plant.noise_std_lin": 0.0,
              "plant.noise_std_ang": 0.0, "disturbance.t_x": 2.005, "disturbance.width": 0.004,
              "disturbance.amplitude": 100.0}
    outcome = run_study(fmu_dir=fmu_dir, out_dir=tmp_path, overrides=narrow, stop=3.0,
                        progress=False, echo=lambda _: None)
    for controller, metrics in outcome["table"].items():
        [pulse] = metrics["pulses"]
        assert pulse["time_s"] == 2.005 and pulse["left_band"], controller
    report = (tmp_path / "report.md").read_text()
    assert report.count("- **Pulse at 2.005 s, ") == 2
    assert "force pulses of 100 N for 0.004 s along world +X at 2.005 s" in report


def test_a_study_gives_a_controller_parameter_to_the_controllers_that_have_it(fmu_dir):
    # One --set for both loops: IDA-PBC's kp_3 and backstepping's c_1 in the same study, the
    # model parameters both controllers have to both.
    overrides = {"controller.kp_3": 60.0, "controller.c_1": 3.0, "controller.m": 2.5}
    given = {c: study_system(load_scenario(), fmu_dir, c, overrides, None)
             .component("controller").parameters for c in ("idapbc", "backstepping")}
    assert given == {"idapbc": {"kp_3": 60.0, "m": 2.5}, "backstepping": {"c_1": 3.0, "m": 2.5}}
    check_study(load_scenario(), fmu_dir, overrides, None)  # no loop refuses the other's gain


def test_a_study_whose_runs_both_fail_early_draws_only_the_pulses_they_lived_to(
        fmu_dir, tmp_path, monkeypatch):
    # A 1e9 N pulse at 1 s throws both vehicles out of the model's domain in that step: the
    # pulses at 2 and 25 s of the 30 s planned are no part of either run, and their lines
    # stretched the figures' time axis to 25 s.
    import quadcosim.orchestrator.studies.study as study

    drawn = []
    monkeypatch.setattr(study, "draw_figures", lambda _runs, _out, pulses: drawn.append(pulses))
    overrides = {"disturbance.amplitude": 1e9, "disturbance.t_x": 1.0, "disturbance.t_y": 2.0,
                 "disturbance.t_z": 25.0}
    outcome = run_study(fmu_dir=fmu_dir, out_dir=tmp_path, overrides=overrides, stop=30.0,
                        progress=False, echo=lambda _line: None)
    assert set(outcome["failed"]) == {"idapbc", "backstepping"}
    assert drawn == [[1.0]]  # the failing step's own pulse, whose state the last row holds
