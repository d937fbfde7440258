"""The study's comparison table (table.md, table.json) and one-page report (report.md)."""

import json
from collections.abc import Iterable
from pathlib import Path

from orchestrator.scenarios import LABELS, Scenario

ROWS = (  # (key, label, scale, format)
    ("position_error_rms_m", "position error RMS, whole run [cm]", 100, ".2f"),
    ("position_error_max_m", "position error max, whole run [cm]", 100, ".1f"),
    ("position_error_rms_after_10s_m", "position error RMS after 10 s [cm]", 100, ".2f"),
    ("position_error_max_after_10s_m", "position error max after 10 s [cm]", 100, ".2f"),
    ("x_error_rms_after_10s_m", "x error RMS after 10 s [cm]", 100, ".2f"),
    ("y_error_rms_after_10s_m", "y error RMS after 10 s [cm]", 100, ".2f"),
    ("z_error_rms_after_10s_m", "z error RMS after 10 s [cm]", 100, ".2f"),
    ("yaw_error_rms_rad", "yaw error RMS, whole run [rad]", 1, ".4f"),
    ("yaw_error_rms_after_10s_rad", "yaw error RMS after 10 s [rad]", 1, ".4f"),
    ("max_abs_phi_deg", "max abs(phi) [deg]", 1, ".1f"),
    ("max_abs_theta_deg", "max abs(theta) [deg]", 1, ".1f"),
    ("saturated_steps", "steps with a clamped rotor command", 1, "d"),
    ("control_effort_rad2_per_s", "control effort, integral of sum Omega_i^2 [rad2/s]", 1, ".4g"),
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


def table_markdown(table: dict[str, dict]) -> str:
    """The metrics, one column per controller; a run that did not complete is named in its
    column's heading and in a note under the table (its figures cover only the time it ran)."""
    controllers = list(table)
    lines = ["| metric | " + " | ".join(_heading(c, table[c]) for c in controllers) + " |",
             "|---|" + "---:|" * len(controllers)]
    for key, label, scale, fmt in ROWS:
        cells = [_cell(table[c], key, scale, fmt) for c in controllers]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    stopped = [f"{LABELS.get(c, c)} {_stopped(table[c])}" for c in controllers
               if _stopped(table[c])]
    if stopped:
        lines += ["", f"Not completed: {', '.join(stopped)}. Such a column covers its run up to "
                  "then only (why: report.md, the run's summary.json)."]
    return "\n".join(lines) + "\n"


def write_table(table: dict[str, dict], out_dir: Path) -> None:
    (Path(out_dir) / "table.md").write_text(table_markdown(table), encoding="utf-8")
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
    key = "position_error_rms_after_10s_m"
    if key not in ida or key not in bs:
        return ["One of the runs has no tracking metrics; see its summary.json."]
    if ida[key] is None or bs[key] is None:
        if _stopped(ida) or _stopped(bs):
            return ["No comparison after 10 s: a run stopped before it had 10 s to settle."]
        return [f"The runs end before 10 s, inside the transient from {start} onto the path: "
                "the settled figures need a longer run; the table gives the whole-run ones."]
    a, b = 100 * ida[key], 100 * bs[key]
    ratio = a / b if b > 0 else float("inf")
    verdict = ("tracks about as well as" if 0.67 <= ratio <= 1.5 else
               "tracks better than" if ratio < 0.67 else "tracks less tightly than")
    lines = [
        f"- **IDA-PBC tracks the path with a single loop.** After the first 10 s (the transient "
        f"from the start point {start} onto the path) its position error is {a:.2f} cm RMS "
        f"(max {100 * ida['position_error_max_after_10s_m']:.2f} cm); roll and pitch are only "
        f"stabilized, never commanded, and stay within {ida['max_abs_phi_deg']:.1f} deg and "
        f"{ida['max_abs_theta_deg']:.1f} deg.",
        f"- **Against backstepping**: the cascaded controller reaches {b:.2f} cm RMS (max "
        f"{100 * bs['position_error_max_after_10s_m']:.2f} cm) after 10 s, so IDA-PBC "
        f"{verdict} backstepping here (ratio {ratio:.2f}). Yaw error RMS after 10 s: "
        f"{ida['yaw_error_rms_after_10s_rad']:.4f} rad (IDA-PBC) vs "
        f"{bs['yaw_error_rms_after_10s_rad']:.4f} rad (backstepping).",
        f"- **The transient** from {start} onto the path dominates the whole-run figures "
        f"(RMS {100 * ida['position_error_rms_m']:.1f} cm for IDA-PBC, "
        f"{100 * bs['position_error_rms_m']:.1f} cm for backstepping); the plant clamped a rotor "
        f"command in {ida['saturated_steps']} steps of the IDA-PBC run and "
        f"{bs['saturated_steps']} of the backstepping run.",
    ]
    for name, metrics in (("IDA-PBC", ida), ("backstepping", bs)):
        lines += [_pulse_sentence(name, p) for p in metrics.get("pulses", [])]
    return lines


def _pulse_sentence(controller: str, p: dict) -> str:
    recovery = (f"back within twice its pre-pulse error after {p['recovery_s']:.2f} s"
                if p["recovery_s"] is not None else "not back within twice its pre-pulse "
                "error in the 5 s after")
    head = f"- **Pulse at {p['time_s']:g} s, {controller}**: "
    before, peak = 100 * p["error_before_m"], 100 * p["peak_error_m"]
    if peak <= 1.2 * before:
        text = (f"{head}hidden in the larger error of the moment (up to {before:.2f} cm in the "
                f"second before, at most {peak:.2f} cm in the 5 s after)")
    else:
        text = (f"{head}the position error rises from {before:.2f} cm to {peak:.2f} cm and is "
                f"{recovery}")
    if "H_d_peak" in p:
        text += (f"; H_d goes from {p['H_d_at_pulse']:.3g} J to {p['H_d_peak']:.3g} J and is "
                 f"{p['H_d_later']:.3g} J {p['later_s']:.3g} s after the pulse")
    return text + "."


def write_report(table: dict[str, dict], scenario: Scenario, out_dir: Path,
                 figures: Iterable[str], overrides: dict[str, object] | None = None,
                 start: tuple[float, float, float] = (1.0, 1.0, 0.0)) -> None:
    """report.md: `scenario` as run (its stop time already the one used), `overrides` the
    `--set` changes to its parameters, `start` the vehicle's initial position."""
    start_text = "(" + ", ".join(f"{v:g}" for v in start) + ")"
    captions = {
        "fig3_path.png": "Fig. 3: the path in space",
        "fig4_controlled_dof.png": "Fig. 4: x, y, z, psi and their errors",
        "fig5_roll_pitch.png": "Fig. 5: roll, pitch and their rates",
        "fig6_control.png": "Fig. 6: rotor commands",
        "energy.png": "IDA-PBC desired energy H_d",
    }
    experiment = scenario.experiment
    step_ms = 1000 * experiment.step
    changes = ", ".join(f"`{k} = {v}`" for k, v in (overrides or {}).items())
    text = [
        "# IDA-PBC vs. backstepping: the paper's study, co-simulated",
        "",
        f"Scenario `{scenario.name}`: {scenario.description}",
        f"Run: {experiment.stop - experiment.start:g} s at a {step_ms:g} ms communication step, "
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
        table_markdown(table),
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
        "- **Path.** Figure 3 gives no numbers; the 'paper' helix is a smooth climbing helix "
        "from the origin (2 m radius, 25 s period, climbing to 2 m and then 2 m + 0.5 (1 - "
        "cos(pi t / 100)), yaw 0.5 sin(2 pi t / 50)), defined in controllers/reference.py.",
        "- **Backstepping gains** c_1..c_12 are assigned in Bouabdallah's order (phi, theta, "
        "psi, z, x, y); in q order the inner loop is slower than the outer and the loop "
        "diverges.",
        f"- **Noise** is white noise on the six accelerations, one draw per {step_ms:g} "
        "ms step; the pulses act at the rotation centre B in the world frame.",
        "",
        f"Redraw the figures from these files with `quadcosim plot {out_dir}/idapbc "
        f"{out_dir}/backstepping --output {out_dir}`.",
    ]
    (Path(out_dir) / "report.md").write_text("\n".join(text) + "\n", encoding="utf-8")
