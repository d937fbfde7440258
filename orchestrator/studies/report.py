"""The study's comparison table (table.md, table.json) and one-page report (report.md)."""

import json
import math
from collections.abc import Iterable
from pathlib import Path

from quadcosim.orchestrator.engine.system import Experiment
from quadcosim.orchestrator.studies.scenarios import LABELS, Scenario, pulse_onsets

TRANSIENT_M = 0.1  # an initial error from which the start transient is worth a sentence
DEG_PER_RAD = 180.0 / math.pi  # the figures and the table give every angle in degrees
WHOLE_RUN_MAX = "position_error_max_m"
HOVER_EFFORT = "control_effort_beyond_hover_rad2_per_s"

ROWS = (  # (key, label, scale, format)
    ("position_error_rms_m", "position error RMS, whole run [cm]", 100, ".2f"),
    ("position_error_max_m", "position error max, whole run [cm]", 100, ".1f"),
    ("position_error_rms_after_10s_m", "position error RMS after 10 s [cm]", 100, ".2f"),
    ("position_error_max_after_10s_m", "position error max after 10 s [cm]", 100, ".2f"),
    ("x_error_rms_after_10s_m", "x error RMS after 10 s [cm]", 100, ".2f"),
    ("y_error_rms_after_10s_m", "y error RMS after 10 s [cm]", 100, ".2f"),
    ("z_error_rms_after_10s_m", "z error RMS after 10 s [cm]", 100, ".2f"),
    ("yaw_error_rms_rad", "yaw error RMS, whole run [deg]", DEG_PER_RAD, ".3f"),
    ("yaw_error_rms_after_10s_rad", "yaw error RMS after 10 s [deg]", DEG_PER_RAD, ".3f"),
    ("max_abs_phi_deg", "max abs(phi) [deg]", 1, ".1f"),
    ("max_abs_theta_deg", "max abs(theta) [deg]", 1, ".1f"),
    ("saturated_steps", "steps with a clamped rotor command", 1, "d"),
    ("control_effort_rad2_per_s", "control effort, integral of sum Omega_i^2 [rad2/s]", 1, ".4g"),
    (HOVER_EFFORT,
     "control effort beyond hover, integral of sum abs(Omega_i^2 - m g / (4 b cos alpha)) "
     "[rad2/s]", 1, ".4g"),
    ("wall_time_s", "wall time of the run [s]", 1, ".2f"),
    ("real_time_factor", "real-time factor", 1, ".1f"),
)


def _cell(metrics: dict, key: str, scale: float, fmt: str) -> str:
    value = metrics.get(key)
    if value is None:
        return "n/a"
    return format(int(value) if fmt == "d" else value * scale, fmt)


def _stopped(metrics: dict) -> str | None:
    """'failed at t = 1.14 s' for a run that did not complete, else None."""
    status = metrics.get("status", "completed")
    if status == "completed":
        return None
    end = metrics.get("end_time_s")
    return status if end is None else f"{status} at t = {end:.4g} s"


def _heading(controller: str, metrics: dict) -> str:
    stopped = _stopped(metrics)
    label = LABELS.get(controller, controller)
    return label if stopped is None else f"{label} ({stopped})"


def max_is_start_offset(table: dict[str, dict]) -> bool:
    """True when every run's largest position error is the one it started with (to 0.1 mm):
    the whole-run maximum then tells only where the vehicles started."""
    def at_start(metrics: dict) -> bool:
        peak, initial = metrics.get(WHOLE_RUN_MAX), metrics.get("position_error_initial_m")
        return peak is not None and initial is not None and peak <= initial + 1e-4
    return bool(table) and all(at_start(m) for m in table.values())


def table_markdown(table: dict[str, dict], left_out: dict[str, str] | None = None) -> str:
    """The metrics, one column per controller; a run that did not complete is named in its
    column's heading and in a note under the table (its figures cover only the time it ran).
    The whole-run maximum of the position error is left out, and a note says why, when it is
    every run's start offset (max_is_start_offset); so are the rows of `left_out` (metric key
    -> why: the effort beyond hover of a plant that declares no m, g, b)."""
    left_out = left_out or {}
    controllers = list(table)
    lines = ["| metric | " + " | ".join(_heading(c, table[c]) for c in controllers) + " |",
             "|---|" + "---:|" * len(controllers)]
    offset = max_is_start_offset(table)
    for key, label, scale, fmt in ROWS:
        if key == WHOLE_RUN_MAX and offset or key in left_out:
            continue
        cells = [_cell(table[c], key, scale, fmt) for c in controllers]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    for note in _notes(table, offset) + _left_out_notes(left_out):
        lines += ["", note]
    return "\n".join(lines) + "\n"


def _left_out_notes(left_out: dict[str, str]) -> list[str]:
    labels = {key: label for key, label, _, _ in ROWS}
    return [f"The {labels[key].split(',')[0]} is left out: {why}." for key, why in left_out.items()]


def _notes(table: dict[str, dict], offset: bool) -> list[str]:
    """The notes under the table: why the whole-run maximum is left out (`offset`), which runs
    did not complete."""
    controllers = list(table)
    notes = []
    if offset:
        starts = ", ".join(f"{100 * table[c]['position_error_initial_m']:.1f} cm "
                           f"({LABELS.get(c, c)})" for c in controllers)
        notes.append(f"The largest position error of each run is its start offset ({starts}), "
                     "so the whole-run maximum is left out; the whole-run RMS includes that "
                     "start transient, the rows after 10 s do not.")
    stopped = [f"{LABELS.get(c, c)} {_stopped(table[c])}" for c in controllers
               if _stopped(table[c])]
    if stopped:
        notes.append(f"Not completed: {', '.join(stopped)}. Such a column covers its run up to "
                     "then only (why: report.md, the run's summary.json).")
    return notes


def write_table(table: dict[str, dict], out_dir: Path,
                left_out: dict[str, str] | None = None) -> None:
    """table.md (without the rows of `left_out`, as table_markdown) and table.json."""
    (Path(out_dir) / "table.md").write_text(table_markdown(table, left_out), encoding="utf-8")
    (Path(out_dir) / "table.json").write_text(json.dumps(table, indent=2) + "\n",
                                             encoding="utf-8")


def _failures(table: dict[str, dict]) -> list[str]:
    """One paragraph per run that did not complete: when it stopped and why."""
    lines = []
    for controller, metrics in table.items():
        stopped = _stopped(metrics)
        if stopped:
            reason = metrics.get("message") or "see its summary.json"
            lines += [f"**The {LABELS.get(controller, controller)} run {stopped}**: {reason}. "
                      "Its figures and its column of the table cover the run up to then only.",
                      ""]
    return lines


def _compare(table: dict[str, dict], start: str) -> list[str]:
    ida, bs = table.get("idapbc", {}), table.get("backstepping", {})
    pulses = [_pulse_sentence(LABELS.get(c, c), p) for c, metrics in table.items()
              for p in metrics.get("pulses", [])]
    return _settled(ida, bs, start) + pulses


def _settled(ida: dict, bs: dict, start: str) -> list[str]:
    """What the settled figures say, or why there are none."""
    key = "position_error_rms_after_10s_m"
    if key not in ida or key not in bs:
        return ["One of the runs has no tracking metrics; see its summary.json."]
    if ida[key] is None or bs[key] is None:
        completed = [m for m in (ida, bs) if not _stopped(m)]
        if completed and all(m[key] is not None for m in completed):
            return ["No comparison after 10 s: a run stopped before it had 10 s to settle "
                    "and 1 s more to measure."]
        return ["The runs are shorter than 11 s: the settled figures (from 10 s after the "
                "start, over at least 1 s) need a longer run; the table gives the whole-run ones."]
    a, b = 100 * ida[key], 100 * bs[key]
    ratio = a / b if b > 0 else float("inf")
    verdict = ("tracks about as well as" if 0.67 <= ratio <= 1.5 else
               "tracks better than" if ratio < 0.67 else "tracks less tightly than")
    return [
        f"- **IDA-PBC tracks the path with a single loop.** From 10 s after the start on, its "
        f"position error is {a:.2f} cm RMS "
        f"(max {100 * ida['position_error_max_after_10s_m']:.2f} cm); roll and pitch are only "
        f"stabilized, never commanded, and stay within {ida['max_abs_phi_deg']:.1f} deg and "
        f"{ida['max_abs_theta_deg']:.1f} deg over the run.",
        f"- **Against backstepping**: the cascaded controller reaches {b:.2f} cm RMS (max "
        f"{100 * bs['position_error_max_after_10s_m']:.2f} cm) after 10 s, so IDA-PBC "
        f"{verdict} backstepping here (ratio {ratio:.2f}). Yaw error RMS after 10 s: "
        f"{DEG_PER_RAD * ida['yaw_error_rms_after_10s_rad']:.3f} deg (IDA-PBC) vs "
        f"{DEG_PER_RAD * bs['yaw_error_rms_after_10s_rad']:.3f} deg (backstepping).",
        _whole_run(ida, bs, start),
    ]


def _whole_run(ida: dict, bs: dict, start: str) -> str:
    initial = ida.get("position_error_initial_m")
    clamps = (f"the plant clamped a rotor command in {ida['saturated_steps']} steps of the "
              f"IDA-PBC run and {bs['saturated_steps']} of the backstepping run"
              if ida.get("saturated_steps") is not None and bs.get("saturated_steps") is not None
              else "the runs did not record the plant's clamped steps")
    whole = (f"RMS {100 * ida['position_error_rms_m']:.1f} cm for IDA-PBC, "
             f"{100 * bs['position_error_rms_m']:.1f} cm for backstepping")
    if initial is None:
        return f"- **Whole run** ({whole}); {clamps}."
    if initial >= TRANSIENT_M:
        return (f"- **The transient** from {start}, {100 * initial:.0f} cm off the path, "
                f"dominates the whole-run figures ({whole}); {clamps}.")
    return (f"- **Whole run** ({whole}, from {start}, {100 * initial:.1f} cm off the path); "
            f"{clamps}.")


def _pulse_sentence(controller: str, p: dict) -> str:
    onset, peak, band = 100 * p["error_at_onset_m"], 100 * p["peak_error_m"], 100 * p["band_m"]
    seen = f"in the {p['window_s']:.3g} s after"
    band_text = f"{band:.2f} cm (twice its value at the pulse, at least 1 cm)"
    head = f"- **Pulse at {p['time_s']:g} s, {controller}**: "
    if peak <= 1.2 * onset:
        text = (f"{head}hardly shows: the position error is {onset:.2f} cm at the pulse and at "
                f"most {peak:.2f} cm {seen}")
    elif not p["left_band"]:
        text = (f"{head}the position error rises from {onset:.2f} cm at the pulse to "
                f"{peak:.2f} cm {seen}, within {band_text}")
    else:
        back = (f"back within {band_text} {p['recovery_s']:.2f} s after the pulse"
                if p["recovery_s"] is not None else f"not back within {band_text} {seen}")
        text = (f"{head}the position error rises from {onset:.2f} cm at the pulse to "
                f"{peak:.2f} cm and is {back}")
    if "H_d_peak" in p:
        text += (f"; H_d goes from {p['H_d_at_pulse']:.3g} J to {p['H_d_peak']:.3g} J and is "
                 f"{p['H_d_later']:.3g} J {p['later_s']:.3g} s after the pulse")
    return text + "."


def _path_bullet(reference: dict) -> str:
    path = reference.get("path", 0)
    if path == 1:
        shape = (f"the hover point ({reference['x_hover']:g}, {reference['y_hover']:g}, "
                 f"{reference['z_hover']:g}) m at yaw {reference['psi_hover']:g} rad (path 1)")
    elif path == 2:
        shape = (f"a figure eight (path 2) {reference['lemniscate_size']:g} m either side of "
                 f"the origin along x, one every {reference['lemniscate_period']:g} s, at "
                 f"{reference['lemniscate_height']:g} m, fading in over "
                 f"{reference['ramp_time']:g} s")
    else:
        return ("- **Path.** Figure 3 gives no numbers; the 'paper' helix is a smooth climbing "
                "helix from the origin (2 m radius, 25 s period, climbing to 2 m and then 2 m + "
                "0.5 (1 - cos(pi t / 100)), yaw 0.5 sin(2 pi t / 50)), defined in "
                "controllers/reference.py.")
    return f"- **Path.** These runs follow {shape}, defined in controllers/reference.py."


def _disturbance_bullet(plant: dict, pulses: dict, experiment: Experiment) -> str:
    """The noise and the force pulses as run: only the pulses that begin within the run."""
    lin, ang = plant.get("noise_std_lin", 0.0), plant.get("noise_std_ang", 0.0)
    noise = ("No acceleration noise" if lin == 0 and ang == 0 else
             f"White noise of std {lin:g} m/s2 on the x, y, z and {ang:g} rad/s2 on the angular "
             f"accelerations (seed {plant.get('noise_seed')}), one draw per "
             f"{1000 * experiment.step:g} ms step")
    amplitude = pulses.get("amplitude", 0.0)
    sign = "+" if amplitude > 0 else "-"
    within = [f"{sign}{axis.upper()} at {t:g} s" for axis, t in pulse_onsets(pulses, experiment)]
    force = ("no force pulse" if not within else
             f"force pulses of {abs(amplitude):g} N for {pulses['width']:g} s along world "
             f"{', '.join(within)}, acting at the rotation centre B")
    return f"- **Disturbances.** {noise}; {force}."


def _start_text(plant: dict) -> str:
    """'(1, 1, 0)', the plant's initial position; in words for a plant that does not declare
    x0, y0, z0 (a foreign plant)."""
    try:
        return "(" + ", ".join(f"{float(plant[n]):g}" for n in ("x0", "y0", "z0")) + ")"
    except (KeyError, TypeError, ValueError):
        return "the plant's initial position"


def _motion(plant: dict) -> str:
    rates = [plant.get(f"{n}_dot0", 0.0) for n in ("x", "y", "z", "phi", "theta", "psi")]
    return " at rest" if not any(rates) else " with the initial rates the plant is given"


def write_report(table: dict[str, dict], scenario: Scenario, out_dir: Path,
                 figures: Iterable[str], overrides: dict[str, object],
                 as_run: dict[str, dict], left_out: dict[str, str] | None = None) -> None:
    """report.md: `scenario` as run (its stop time already the one used), `overrides` the
    `--set` changes to its parameters, `as_run` the reference's, plant's and disturbance's
    parameters as run (study.parameters_as_run), `left_out` the table's rows left out and
    why (table_markdown)."""
    plant, pulses = as_run["plant"], as_run["disturbance"]
    start_text = _start_text(plant)
    captions = {
        "fig3_path.png": "Fig. 3: the path in space",
        "fig4_controlled_dof.png": "Fig. 4: x, y, z, psi and their errors",
        "fig5_roll_pitch.png": "Fig. 5: roll, pitch and their rates",
        "fig6_control.png": "Fig. 6: rotor commands",
        "energy.png": "IDA-PBC desired energy H_d",
    }
    experiment = scenario.experiment
    step_ms = 1000 * experiment.step
    changes = ", ".join(f"`{k} = {v}`" for k, v in overrides.items())
    text = [
        "# IDA-PBC vs. backstepping: the paper's study, co-simulated",
        "",
        f"Scenario `{scenario.name}`"
        + (" (as its file describes it; the changes below apply)" if changes else "")
        + f": {scenario.description}",
        f"Run: {experiment.stop - experiment.start:g} s from t = {experiment.start:g} s, "
        f"starting at {start_text}{_motion(plant)}, at a {step_ms:g} ms communication step, "
        f"{scenario.algorithm} master, four FMUs per loop (reference, controller, plant, "
        "force pulses).",
        *([f"Changed from the scenario file: {changes}."] if changes else []),
        "",
        "## What the runs show",
        "",
        *_failures(table),
        *_compare(table, start_text),
        "",
        "## Table",
        "",
        table_markdown(table, left_out),
        "## Figures",
        "",
        *[f"![{captions.get(f, f)}]({f})" for f in figures],
        "",
        "## Interpretation choices of this product",
        "",
        "- **Damping.** Eq. (16) cannot be built as printed (six gains kv_1..kv_6 against a "
        "four-entry passive output); the controller uses u_aa = -B_J(q)' diag(kv_1..kv_6) "
        "q_dot_e, the dimensionally consistent reading that works with Table 2. The literal "
        "readings are available as the `damping` parameter and diverge: see "
        "docs/damping.md in the quadcosim repository.",
        _path_bullet(as_run["reference"]),
        "- **Backstepping gains** c_1..c_12 are assigned in Bouabdallah's order (phi, theta, "
        "psi, z, x, y); in q order the inner loop is slower than the outer and the loop "
        "diverges.",
        _disturbance_bullet(plant, pulses, experiment),
        "",
        f"Redraw the figures from these files with `quadcosim plot {out_dir} --output "
        f"{out_dir}`; watch the flights side by side with `quadcosim animate {out_dir} -o "
        f"{out_dir}/flight.gif`.",
    ]
    (Path(out_dir) / "report.md").write_text("\n".join(text) + "\n", encoding="utf-8")
