"""The study's analysis on runs built by hand: force-pulse responses, the references and pulses
the figures draw, the report's sentences about the settings as run."""

import math

import numpy as np
import pytest

from quadcosim.orchestrator.engine.system import Experiment
from quadcosim.orchestrator.studies.plots import (
    FIGURES,
    NEEDED,
    Look,
    Pulse,
    Runs,
    all_pulses,
    clamped_rows,
    controller_of,
    figures,
    load_runs,
    read_summary,
    references,
    rotor_limit,
    space_limits,
    stopped_note,
)
from quadcosim.orchestrator.studies.report import (
    _disturbance_bullet,
    _motion,
    _path_bullet,
    _pulse_sentence,
    _settled,
    _whole_run,
    table_markdown,
)
from quadcosim.orchestrator.studies.scenarios import pulse_onsets
from quadcosim.orchestrator.studies.study import pulse_response
from tests.orchestrator.short_runs import COMPLETED, FAILED, make_runs

PULSES = {"amplitude": 10.0, "width": 0.1, "t_x": 4.0, "t_y": 48.0, "t_z": 80.0}
NOISY = {"noise_std_lin": 0.2, "noise_std_ang": 0.1, "noise_seed": 3}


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


def summary_with(disturbance: dict | None, plant: dict | None, stop: float = 20.0) -> dict:
    """A summary.json as `quadcosim run` writes it, as far as the figures read it."""
    components = {name: {"parameters": {}, "parameters_as_run": parameters}
                  for name, parameters in (("disturbance", disturbance), ("plant", plant))
                  if parameters is not None}
    return {"settings": {"start_time": 0.0, "stop_time": stop, "step": 0.001},
            "components": components}


def test_the_figures_take_a_runs_pulses_from_its_parameters_when_its_summary_holds_them():
    t = np.round(np.arange(2001) * 0.01, 10)
    # A 2 ms pulse at 4.003 s falls between two rows recorded every 10 ms: only the parameters
    # tell it.
    unseen = reference_run(t, np.cos(t))
    brief = {**PULSES, "width": 0.002, "t_x": 4.003, "t_y": 48.0, "t_z": 80.0}
    assert all_pulses({"a": unseen}) == []
    assert all_pulses({"a": unseen}, {"a": summary_with(brief, None)}) == [4.003]
    # Pulses after the run's stop time are not the run's; an older summary (no parameters as
    # run) or none at all leaves the recorded outputs to tell.
    seen = reference_run(t, np.cos(t), pulse_at=6.0)
    assert all_pulses({"a": unseen, "b": seen},
                      {"a": summary_with(brief, None, stop=4.0), "b": {"settings": {}}}) == [6.0]
    assert all_pulses({"b": seen}, {"b": None}) == [6.0]
    assert all_pulses({"a": unseen}, {"a": summary_with({**brief, "amplitude": 0.0}, None)}) == []
    # Parameters that hold them are the run's pulses, whatever the rows happened to catch; a
    # disturbance that is not a ForcePulses FMU leaves the rows to tell.
    assert all_pulses({"b": seen}, {"b": summary_with(brief, None)}) == [4.003]
    assert all_pulses({"b": seen}, {"b": summary_with({"force": 3.0}, None)}) == [6.0]
    # A run stopped early (interrupted at 30 s of 100 s): its pulses up to where it ended.
    stopped = {**summary_with({**brief, "t_y": 20.0}, None, stop=100.0), "end_time": 30.0}
    assert all_pulses({"a": unseen}, {"a": stopped}) == [4.003, 20.0]
    failed_at_a_pulse = {**stopped, "end_time": 20.0}  # its last row: the state the pulse left
    assert all_pulses({"a": unseen}, {"a": failed_at_a_pulse}) == [4.003, 20.0]


@pytest.mark.parametrize("content", [b"{not json", b"[1, 2]", b"\xff\xfe", b"[" * 200000],
                         ids=["garbage", "a list", "not UTF-8", "nested 200000 deep"])
def test_a_summary_that_cannot_be_read_is_none(tmp_path, content):
    (tmp_path / "summary.json").write_bytes(content)
    assert read_summary(tmp_path) is None
    assert read_summary(tmp_path / "no such run") is None


def test_a_rotor_is_shaded_where_its_own_command_lies_outside_the_plants_limits():
    names = ["time", "plant.saturated", *(f"controller.Omega2_{i}" for i in range(1, 5))]
    d = np.zeros(5, dtype=[(n, float) for n in names])
    d["time"] = np.arange(5) * 0.01
    d["controller.Omega2_1"] = [1.0, -2.0, 3.0, 7.0, math.nan]  # below 0, above 5; NaN: unread
    d["controller.Omega2_2"] = [0.0, 1.0, 5.0, 1.0, 1.0]  # the limits themselves pass unclamped
    d["plant.saturated"] = [0, 0, 1, 0, 1]  # the step before each row: rotor 1's, one late
    limit = rotor_limit(summary_with(None, {"Omega2_max": 5.0}))
    assert limit == 5.0 and rotor_limit(summary_with(None, {})) is None
    assert rotor_limit(summary_with(None, {"Omega2_max": math.nan})) is None
    assert clamped_rows(d, 1, limit).tolist() == [False, True, False, True, False]
    assert clamped_rows(d, 2, limit).tolist() == [False] * 5
    # Without the limit, every rotor shows the plant's own flag.
    assert clamped_rows(d, 2, None).tolist() == [False, False, True, False, True]


def failed_run(t: np.ndarray, x_ref: np.ndarray, end: float) -> np.ndarray:
    """`reference_run` cut where a run failed: a last row off the recording grid at `end`, with
    NaN where the failed step left nothing to read."""
    kept = reference_run(t[t < end], x_ref[t < end], pulse_at=1.0)
    last = np.zeros(1, dtype=kept.dtype)
    for name in last.dtype.names:
        last[name] = math.nan
    last["time"] = end
    return np.concatenate([kept, last])


def test_a_failed_runs_unread_last_row_is_no_pulse_and_no_other_reference():
    t = np.round(np.arange(2001) * 0.01, 10)
    broken = failed_run(t, np.cos(t), end=1.139)
    assert all_pulses({"idapbc": broken}) == [1.0]  # NaN forces are not a force
    whole = reference_run(t, np.cos(t))
    [(label, drawn)] = references({"idapbc": broken, "backstepping": whole})
    assert label == "reference" and drawn is whole
    # A run recorded every 0.1 s on the same path is the same reference, too.
    sparse = reference_run(t[::10], np.cos(t[::10]))
    assert len(references({"a": whole, "b": sparse})) == 1
    # Two paths that differ in z_ref only are two references.
    climbing = reference_run(t, np.cos(t))
    climbing["reference.z_ref"] = 0.1 * t
    assert len(references({"a": whole, "b": climbing})) == 2
    # The same instant in two runs is one pulse line.
    assert all_pulses({"a": reference_run(t, t, 4.0), "b": reference_run(t, t, 4.0)}) == [4.0]


def test_a_pulse_response_leaves_out_the_unread_row_and_needs_rows_around_the_onset():
    t = np.round(np.arange(0, 300) * 0.01, 10)
    data = error_run(t, 0.02 + np.where(t >= 1.0, 0.05 * (t - 1.0), 0.0))
    last = np.zeros(1, dtype=data.dtype)
    for name in last.dtype.names:
        last[name] = math.nan
    last["time"] = 2.995
    p = pulse_response(np.concatenate([data, last]), 1.0)
    assert p["peak_error_m"] == pytest.approx(0.02 + 0.05 * 1.99, rel=1e-9)  # finite, the last
    assert pulse_response(data, 3.5) is None  # after the last row
    assert pulse_response(error_run(t + 2.0, np.full(len(t), 0.02)), 1.0) is None  # before


def test_a_recovery_after_the_window_is_not_a_recovery_within_it():
    t = np.round(np.arange(0, 1200) * 0.01, 10)
    error = np.where((t > 2.0) & (t < 7.5), 0.2, 0.02)  # back in its band 5.5 s after
    p = pulse_response(error_run(t, error), 2.0)
    assert p["left_band"] and p["recovery_s"] is None
    assert "is not back within 4.00 cm (twice its value at the pulse, at least 1 cm) in the " \
           "5 s after" in _pulse_sentence("IDA-PBC", p)


def test_the_path_bullet_describes_the_path_as_run():
    hover = {"path": 1, "x_hover": 1.0, "y_hover": 2.0, "z_hover": 1.5, "psi_hover": 0.3}
    assert _path_bullet(hover) == ("- **Path.** These runs follow the hover point (1, 2, 1.5) m "
                                   "at yaw 0.3 rad (path 1), defined in controllers/reference.py.")
    eight = {"path": 2, "lemniscate_size": 2.0, "lemniscate_period": 20.0,
             "lemniscate_height": 1.0, "ramp_time": 5.0}
    assert "a figure eight (path 2) 2 m either side of the origin along x, one every 20 s, at " \
           "1 m, fading in over 5 s" in _path_bullet(eight)
    assert "the 'paper' helix" in _path_bullet({"path": 0})


def test_the_disturbance_bullet_names_the_noise_and_the_pulses_within_the_run():
    run = Experiment(0.0, 100.0, 0.001)
    assert _disturbance_bullet(NOISY, PULSES, run) == (
        "- **Disturbances.** White noise of std 0.2 m/s2 on the x, y, z and 0.1 rad/s2 on the "
        "angular accelerations (seed 3), one draw per 1 ms step; force pulses of 10 N for 0.1 s "
        "along world +X at 4 s, +Y at 48 s, +Z at 80 s, acting at the rotation centre B.")
    quiet = {"noise_std_lin": 0.0, "noise_std_ang": 0.0}
    pushed_back = {**PULSES, "amplitude": -5.0}
    assert _disturbance_bullet(quiet, pushed_back, Experiment(40.0, 60.0, 0.002)) == (
        "- **Disturbances.** No acceleration noise; force pulses of 5 N for 0.1 s along world "
        "-Y at 48 s, acting at the rotation centre B.")
    assert _disturbance_bullet(quiet, PULSES, Experiment(0.0, 3.0, 0.001)).endswith(
        "No acceleration noise; no force pulse.")
    assert _disturbance_bullet(quiet, {**PULSES, "amplitude": 0.0}, run).endswith(
        "no force pulse.")


def test_the_start_and_the_whole_run_are_told_as_they_were():
    assert _motion({"x_dot0": 0.0}) == " at rest"
    assert _motion({"z_dot0": 0.5}) == " with the initial rates the plant is given"
    ida = {"position_error_rms_m": 0.142, "saturated_steps": 373}
    bs = {"position_error_rms_m": 0.095, "saturated_steps": 0}
    far = _whole_run({**ida, "position_error_initial_m": 1.414}, bs, "(1, 1, 0)")
    assert far.startswith("- **The transient** from (1, 1, 0), 141 cm off the path, dominates")
    near = _whole_run({**ida, "position_error_initial_m": 0.004}, bs, "(1, 1, 1)")
    assert near.startswith("- **Whole run** (RMS 14.2 cm for IDA-PBC, 9.5 cm for backstepping, "
                           "from (1, 1, 1), 0.4 cm off the path)")
    assert _whole_run(ida, bs, "(1, 1, 0)").startswith("- **Whole run** (RMS 14.2 cm")


def test_no_settled_comparison_is_blamed_on_a_failure_only_when_the_run_was_long_enough():
    key = "position_error_rms_after_10s_m"
    failed = {key: None, "status": "failed", "end_time_s": 5.0}
    assert _settled(failed, {key: 0.01}, "(1, 1, 0)")[0].startswith(
        "No comparison after 10 s: a run stopped before it had 10 s to settle")
    assert _settled(failed, {key: None}, "(1, 1, 0)")[0].startswith(
        "The runs are shorter than 11 s")


def test_pulse_onsets_are_the_parameters_pulses_within_the_run_in_time_order():
    late_x = {**PULSES, "t_x": 90.0}
    assert pulse_onsets(late_x, Experiment(0.0, 100.0, 0.001)) == [
        ("y", 48.0), ("z", 80.0), ("x", 90.0)]
    assert pulse_onsets(PULSES, Experiment(4.0, 48.0, 0.001)) == [("x", 4.0)]  # [start, stop)
    assert pulse_onsets({**PULSES, "width": 0.0}, Experiment(0.0, 100.0, 0.001)) == []
    # a foreign disturbance with an amplitude and a width but onsets on some axes only
    one_axis = {"amplitude": 5.0, "width": 0.2, "t_y": 3.0}
    assert pulse_onsets(one_axis, Experiment(0.0, 10.0, 0.001)) == [("y", 3.0)]


@pytest.fixture(scope="module")
def drawn(fmu_dir, tmp_path_factory):
    """The figures of a completed 12 s IDA-PBC run and a backstepping run that failed at 2 s,
    from folders not named after their controllers; closed after the tests."""
    import matplotlib.pyplot as plt

    runs = load_runs(make_runs(fmu_dir, tmp_path_factory.mktemp("flights")))
    made = figures(runs)
    yield runs, made
    for fig in made.values():
        plt.close(fig)


def legend_texts(fig) -> list[str]:
    return [t.get_text() for legend in [*fig.legends, *(ax.get_legend() for ax in fig.axes)]
            if legend is not None for t in legend.get_texts()]


def test_every_figure_names_the_controllers_and_marks_the_failed_run(drawn):
    _, made = drawn
    assert set(made) == set(FIGURES)
    for name, fig in made.items():
        title = fig._suptitle.get_text()
        assert "NOT COMPLETED: backstepping failed at t = 2 s" in title, name
        texts = " / ".join(legend_texts(fig))
        assert COMPLETED not in texts and FAILED not in texts, name  # no folder names
        if name != "energy.png":  # H_d: IDA-PBC's only
            assert "backstepping (failed at t = 2 s)" in texts, name
        assert "IDA-PBC" in texts, name
    # Where it stopped: a red cross on the path, a red line on the time plots.
    assert "backstepping failed at t = 2 s" in legend_texts(made["fig3_path.png"])
    assert "backstepping failed at t = 2 s" in legend_texts(made["fig5_roll_pitch.png"])


def ylabels(fig) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes]


def test_the_axes_carry_mathtext_symbols_one_angle_unit_and_errors_in_cm(drawn):
    _, made = drawn
    dof = ylabels(made["fig4_controlled_dof.png"])
    assert dof[:3] == ["$x$ [m]", "$x - x_\\mathrm{ref}$ [cm]", "$x - x_\\mathrm{ref}$ [cm]"]
    assert "$\\psi$ [deg]" in dof and "$\\psi - \\psi_\\mathrm{ref}$ [deg]" in dof
    attitude = ylabels(made["fig5_roll_pitch.png"])
    assert attitude[::2] == ["$\\phi$ [deg]", "$\\theta$ [deg]", "$\\dot{\\phi}$ [deg/s]",
                             "$\\dot{\\theta}$ [deg/s]"]
    assert ylabels(made["fig6_control.png"])[::2] == [
        f"$\\Omega_{i}^2$ [rad$^2$/s$^2$]" for i in range(1, 5)]
    every = [label for fig in made.values() for label in ylabels(fig)]
    assert not any("rad]" in label or "rad/s]" in label for label in every)
    space, plane = made["fig3_path.png"].axes[:2]
    assert space.name == "3d" and space.get_zlabel() == "$z$ [m]"
    assert (plane.get_xlabel(), plane.get_ylabel()) == ("$x$ [m]", "$y$ [m]")


def test_the_time_plots_show_the_start_beside_the_settled_run_on_its_own_scale(drawn):
    runs, made = drawn
    for name in ("fig5_roll_pitch.png", "fig6_control.png"):
        start, settled = made[name].axes[:2]
        assert start.get_xlim() == pytest.approx((0.0, 10.0))
        assert settled.get_xlim() == pytest.approx((10.0, 12.0))
    dof = made["fig4_controlled_dof.png"].axes
    start, settled = dof[1], dof[2]  # x - x_ref: the start transient from 1 m off, then cm
    span = {ax: np.subtract(*ax.get_ylim()[::-1]) for ax in (start, settled)}
    assert span[start] > 50.0 and span[settled] < 0.2 * span[start]
    # The settled scale fits the data drawn there, not the failed run's last, absurd row.
    data = runs.data[COMPLETED]
    late = data["time"] >= 10.0
    error = 100 * (data["plant.x"][late] - data["reference.x_ref"][late])
    low, high = settled.get_ylim()
    assert low <= error.min() and error.max() <= high
    assert high - low < 1.3 * (error.max() - error.min())


def test_the_command_figure_draws_both_limits_and_the_clamped_samples(drawn):
    runs, made = drawn
    assert set(runs.limits.values()) == {2.5e6}  # the plant's Omega2_max, from the summaries
    start = made["fig6_control.png"].axes[0]
    levels = {float(line.get_ydata()[0]) for line in start.get_lines()
              if len(set(line.get_ydata())) == 1 and line.get_color() == "tab:red"}
    assert {0.0, 2.5e6} <= levels
    low, high = start.get_ylim()
    assert low < 0.0 and high > 2.5e6
    assert any(text.get_text() == "$\\Omega_\\mathrm{max}^2$" for text in start.texts)


def test_the_path_figure_stars_the_pulses_and_names_their_force(drawn):
    runs, made = drawn
    # Both runs were pushed at 2 s, by different forces: no one force is named for it.
    assert [(p.time, p.text) for p in runs.pulses] == [(2.0, "pulse"), (11.0, "+Y 10 N")]
    plane = made["fig3_path.png"].axes[1]
    assert {t.get_text() for t in plane.texts} == {"pulse at 2 s", "+Y 10 N at 11 s"}
    # The view holds the path, not the failed run's flight out of the model's domain.
    (x_low, x_high), (y_low, y_high), _ = space_limits(runs)
    assert x_high - x_low < 6.0 and y_high - y_low < 8.0
    assert plane.get_xlim() == pytest.approx((x_low, x_high))
    # Beside it the start, where the laws part, on a scale of its own.
    start = made["fig3_path.png"].axes[2]
    assert start.get_title() == "the start, 0 to 10 s, from above"
    assert np.ptp(start.get_ylim()) < np.ptp(plane.get_ylim())


def test_a_pulse_is_named_by_its_axis_and_force():
    assert Pulse(4.0, (10.0, 0.0, 0.0), 0.1).text == "+X 10 N"
    assert Pulse(48.0, (0.0, -5.0, 0.0)).text == "-Y 5 N"
    assert Pulse(80.0).text == "pulse"


def test_the_table_leaves_out_a_whole_run_maximum_that_is_the_start_offset():
    far = {"position_error_initial_m": 1.414, "position_error_max_m": 1.414,
           "position_error_rms_m": 0.14}
    table = table_markdown({"idapbc": far, "backstepping": far})
    assert "position error max, whole run" not in table
    assert ("The largest position error of each run is its start offset (141.4 cm (IDA-PBC), "
            "141.4 cm (backstepping)), so the whole-run maximum is left out") in table
    pushed = {**far, "position_error_initial_m": 0.004, "position_error_max_m": 0.12}
    table = table_markdown({"idapbc": pushed, "backstepping": far})
    assert "| position error max, whole run [cm] | 12.0 | 141.4 |" in table
    assert "start offset" not in table
    assert "| yaw error RMS, whole run [deg] | n/a | n/a |" in table


def test_how_a_run_ended_and_its_controller_are_read_without_a_summary_too():
    names = [*NEEDED, "controller.H_d"]
    d = np.zeros(3, dtype=[(n, float) for n in names])
    d["time"] = [0.0, 0.01, 0.02]
    assert stopped_note({"status": "completed"}, d) is None
    assert stopped_note({"status": "interrupted", "end_time": 31.25}, d) == (
        "interrupted at t = 31.25 s")
    # No summary.json (a killed run): an unread last row is a failed step; else it is not known.
    assert stopped_note(None, d) == "no summary.json: rows to t = 0.02 s, status unknown"
    unknown = Runs({}, {"a": Look("IDA-PBC", "tab:blue", stopped_note(None, d), 0.02)}, [],
                   {}, {}, {})
    assert unknown.banner == ("IDA-PBC no summary.json: rows to t = 0.02 s, status unknown "
                              "(its curves end there)")  # not called a failure
    d["plant.x"][-1] = math.nan
    assert stopped_note(None, d) == "failed at t = 0.02 s"
    assert controller_of(None, d) == "idapbc"  # only IDA-PBC records H_d
    assert controller_of({"components": {"controller": {"fmu": "BacksteppingController.fmu"}}},
                         d) == "backstepping"
    plain = np.zeros(3, dtype=[(n, float) for n in NEEDED])
    assert controller_of(None, plain) is None
