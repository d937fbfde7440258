"""The study's figures, drawn from the files of earlier runs (so any run can be redrawn): each
run's results.csv, and from its summary.json the parameters it ran with, when it has them.

One colour per controller everywhere; the reference in black, dashed (runs that follow
different references: one line style each); the force-pulse instants as grey vertical lines on
every time plot: a study's from its parameters, else every run's from the disturbance's
parameters in its summary.json, else from its recorded disturbance outputs (which miss a pulse
shorter than the recording interval between two rows: a run killed before writing its summary).
"""

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: files only
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quadcosim.orchestrator.engine.recorder import ResultsError, read_results  # noqa: E402
from quadcosim.orchestrator.engine.system import Experiment  # noqa: E402
from quadcosim.orchestrator.studies.metrics import wrap  # noqa: E402
from quadcosim.orchestrator.studies.scenarios import LABELS, pulse_onsets  # noqa: E402

COLOURS = {"idapbc": "tab:blue", "backstepping": "tab:orange"}
REFERENCE_STYLES = ("k--", "k:", "k-.")  # one per distinct reference among the runs drawn
EXTRA_COLOURS = ("tab:green", "tab:red", "tab:purple", "tab:brown")
DPI = 100
FIGSIZE = (12.0, 9.0)  # inches: every PNG is 1200 x 900 px
FIGURES = ("fig3_path.png", "fig4_controlled_dof.png", "fig5_roll_pitch.png",
           "fig6_control.png", "energy.png")
NEEDED = ("time", *(f"plant.{n}" for n in ("x", "y", "z", "phi", "theta", "psi", "phi_dot",
                                           "theta_dot", "saturated")),
          *(f"reference.{n}_ref" for n in ("x", "y", "z", "psi")),
          *(f"controller.Omega2_{i}" for i in range(1, 5)))  # what the figures draw


def colour(label: str, index: int) -> str:
    return COLOURS.get(label, EXTRA_COLOURS[index % len(EXTRA_COLOURS)])


def pulse_instants(data: np.ndarray) -> list[float]:
    """Onsets of the disturbance pulses: where any recorded F_x/F_y/F_z becomes non-zero (a
    failed run's last row may hold NaN where nothing was read: not a pulse)."""
    names = [n for n in data.dtype.names if n.rsplit(".", 1)[-1] in ("F_x", "F_y", "F_z")]
    if not names:
        return []
    on = np.zeros(len(data), dtype=bool)
    for n in names:
        on |= np.isfinite(data[n]) & (data[n] != 0.0)
    starts = np.flatnonzero(on & ~np.concatenate([[False], on[:-1]]))
    return [float(data["time"][i]) for i in starts]


def all_pulses(runs: dict[str, np.ndarray],
               summaries: dict[str, dict | None] | None = None) -> list[float]:
    """The pulse onsets of every run, each instant once: from the disturbance's parameters in
    its summary where that holds them (pulses_as_run), else from its recorded outputs."""
    found = {label: pulses_as_run((summaries or {}).get(label)) for label in runs}
    return sorted({t for label, d in runs.items()
                   for t in (pulse_instants(d) if found[label] is None else found[label])})


REFERENCE_COLUMNS = tuple(f"reference.{n}_ref" for n in ("x", "y", "z", "psi"))


def _same_reference(a: np.ndarray, b: np.ndarray) -> bool:
    """True when two runs follow the same reference at the recorded instants they share
    (to 1e-9 s: a failed run's last row lies off the recording grid) and share some."""
    times_a, times_b = np.round(a["time"], 9), np.round(b["time"], 9)
    _, in_a, in_b = np.intersect1d(times_a, times_b, assume_unique=True, return_indices=True)
    ref_a = np.column_stack([a[c][in_a] for c in REFERENCE_COLUMNS])
    ref_b = np.column_stack([b[c][in_b] for c in REFERENCE_COLUMNS])
    both = np.isfinite(ref_a).all(axis=1) & np.isfinite(ref_b).all(axis=1)
    return bool(both.any()) and bool(np.allclose(ref_a[both], ref_b[both], rtol=1e-9,
                                                 atol=1e-12))


def references(runs: dict[str, np.ndarray]) -> list[tuple[str, np.ndarray]]:
    """One (legend label, run) per distinct reference among the runs, the run the longest of
    those that share it: "reference" when all runs share one, else "reference, <run>"."""
    groups: list[list[tuple[str, np.ndarray]]] = []
    for label, d in runs.items():
        group = next((g for g in groups if all(_same_reference(r, d) for _, r in g)), None)
        if group is None:
            groups.append([(label, d)])
        else:
            group.append((label, d))
    chosen = [max(g, key=lambda run: len(run[1])) for g in groups]
    if len(chosen) == 1:
        return [("reference", chosen[0][1])]
    return [(f"reference, {LABELS.get(label, label)}", d) for label, d in chosen]


def _mark_pulses(ax, pulses: list[float]) -> None:
    for k, t in enumerate(pulses):
        ax.axvline(t, color="0.6", lw=0.8, ls=":", label="force pulse" if k == 0 else None)


def _figure(rows: int, cols: int, title: str, **kwargs):
    fig, axes = plt.subplots(rows, cols, figsize=FIGSIZE, dpi=DPI, squeeze=False, **kwargs)
    fig.suptitle(title)
    return fig, axes


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def path_figure(runs: dict[str, np.ndarray], path: Path) -> None:
    fig = plt.figure(figsize=FIGSIZE, dpi=DPI)
    ax = fig.add_subplot(projection="3d")
    for k, (label, d) in enumerate(references(runs)):
        ax.plot(d["reference.x_ref"], d["reference.y_ref"], d["reference.z_ref"],
                REFERENCE_STYLES[k % len(REFERENCE_STYLES)], lw=1.2, label=label)
    for i, (label, d) in enumerate(runs.items()):
        ax.plot(d["plant.x"], d["plant.y"], d["plant.z"], color=colour(label, i), lw=1.0,
                label=LABELS.get(label, label))
    starts = sorted({(float(d["plant.x"][0]), float(d["plant.y"][0]), float(d["plant.z"][0]))
                     for d in runs.values()})
    for k, (x, y, z) in enumerate(starts):
        ax.scatter([x], [y], [z], color="k", marker="os^v"[k % 4], s=40,
                   label=f"start ({x:g}, {y:g}, {z:g})")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("Fig. 3: path tracking in space")
    ax.legend(loc="upper left")
    _save(fig, path)


def _after_transient(errors: list[tuple[np.ndarray, np.ndarray]]) -> tuple[float, float] | None:
    """Error-axis limits that show the errors from 5 s after each run's start, when the start
    transient would otherwise squash them (its range 3 times theirs or more); else None."""
    late = [e[(t >= t[0] + 5.0) & np.isfinite(e)] for t, e in errors]
    late = [e for e in late if e.size]
    if not late:
        return None
    low, high = min(float(e.min()) for e in late), max(float(e.max()) for e in late)
    whole = [e[np.isfinite(e)] for _, e in errors]
    span = max(float(e.max()) for e in whole if e.size) - min(float(e.min()) for e in whole
                                                             if e.size)
    margin = 0.1 * (high - low) or 1e-3
    return (low - margin, high + margin) if span >= 3 * (high - low) else None


def controlled_dof_figure(runs: dict[str, np.ndarray], path: Path, pulses: list[float]) -> None:
    fig, axes = _figure(4, 2, "Fig. 4: controlled degrees of freedom (left) and their errors "
                        "(right)", sharex=True)
    for row, (name, unit) in enumerate((("x", "m"), ("y", "m"), ("z", "m"), ("psi", "rad"))):
        value, error = axes[row]
        errors: list[tuple[np.ndarray, np.ndarray]] = []
        for k, (label, d) in enumerate(references(runs)):
            value.plot(d["time"], d[f"reference.{name}_ref"],
                       REFERENCE_STYLES[k % len(REFERENCE_STYLES)], lw=1.0, label=label)
        for i, (label, d) in enumerate(runs.items()):
            e = d[f"plant.{name}"] - d[f"reference.{name}_ref"]
            if name == "psi":
                e = np.vectorize(wrap)(e)
            value.plot(d["time"], d[f"plant.{name}"], color=colour(label, i), lw=1.0,
                       label=LABELS.get(label, label))
            error.plot(d["time"], e, color=colour(label, i), lw=0.8)
            errors.append((d["time"], e))
        value.set_ylabel(f"{name} [{unit}]")
        error.set_ylabel(f"{name} - {name}_ref [{unit}]")
        limits = _after_transient(errors)
        if limits is not None:
            error.set_ylim(*limits)
            error.text(0.99, 0.96, "scale: the errors from 5 s on", transform=error.transAxes,
                       ha="right", va="top", fontsize="small", color="0.4")
        for ax in (value, error):
            _mark_pulses(ax, pulses)
            ax.grid(alpha=0.3)
    axes[0][0].legend(loc="best", fontsize="small")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    _save(fig, path)


def roll_pitch_figure(runs: dict[str, np.ndarray], path: Path, pulses: list[float]) -> None:
    fig, axes = _figure(2, 2, "Fig. 5: roll, pitch and their rates\n(IDA-PBC only stabilizes "
                        "them; backstepping tracks its phi_d, theta_d, dashed)", sharex=True)
    panels = (("phi", "deg"), ("theta", "deg"), ("phi_dot", "deg/s"), ("theta_dot", "deg/s"))
    for ax, (name, unit) in zip(axes.flat, panels):
        for i, (label, d) in enumerate(runs.items()):
            on_top = len(runs) - i  # the first run drawn last: it is not hidden by the others
            ax.plot(d["time"], np.degrees(d[f"plant.{name}"]), color=colour(label, i), lw=0.8,
                    label=LABELS.get(label, label), zorder=on_top, alpha=0.85)
            if f"controller.{name}_d" in d.dtype.names:
                ax.plot(d["time"], np.degrees(d[f"controller.{name}_d"]), "--",
                        color=colour(label, i), lw=0.8, zorder=on_top,
                        label=f"{LABELS.get(label, label)} {name}_d")
        _mark_pulses(ax, pulses)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0][0].legend(loc="best", fontsize="small")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    _save(fig, path)


def _spans(time: np.ndarray, on: np.ndarray) -> list[tuple[float, float]]:
    """The [start, end] time intervals where `on` holds."""
    edges = np.diff(np.concatenate([[0], on.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(time[a]), float(time[b])) for a, b in zip(starts, ends)]


def clamped_rows(d: np.ndarray, rotor: int, limit: float | None) -> np.ndarray:
    """The rows whose command to `rotor` lies outside [0, limit], so that the plant clamps it
    (Gauss-Seidel: over the step from that row; Jacobi: over the step after, as the plant gets
    a command one exchange late); with no limit known, the rows after a step in which any
    rotor was clamped (the plant's `saturated`)."""
    if limit is None:
        return d["plant.saturated"] > 0
    command = d[f"controller.Omega2_{rotor}"]
    return (command < 0.0) | (command > limit)


def control_figure(runs: dict[str, np.ndarray], path: Path, pulses: list[float],
                   limits: dict[str, float | None]) -> None:
    """The four commands; shaded where the plant clamps them: per rotor, the rows whose command
    lies outside [0, Omega2_max] (clamped_rows), when every run's Omega2_max is known
    (`limits`), else the steps in which any rotor was clamped."""
    per_rotor = all(limits.get(label) is not None for label in runs)
    shading = ("rows whose command to that rotor the plant clamps to [0, Omega2_max]"
               if per_rotor else "steps in which the plant clamped any of the four to "
               "[0, Omega2_max]")
    fig, axes = _figure(4, 1, f"Fig. 6: rotor commands Omega_i^2, raw controller output\n"
                        f"(shaded: {shading})", sharex=True)
    for rotor, ax in enumerate(axes[:, 0], 1):
        for i, (label, d) in enumerate(runs.items()):
            command = d[f"controller.Omega2_{rotor}"]
            ax.plot(d["time"], command, color=colour(label, i), lw=0.8,
                    label=LABELS.get(label, label))
            clamped = clamped_rows(d, rotor, limits[label] if per_rotor else None)
            for k, (a, b) in enumerate(_spans(d["time"], clamped)):
                ax.axvspan(a, b + 1e-3, color=colour(label, i), alpha=0.2, lw=0,
                           label=f"{LABELS.get(label, label)} clamped" if k == 0 else None)
        ax.axhline(0.0, color="r", lw=0.8, ls="--", label="lower limit 0")
        _mark_pulses(ax, pulses)
        ax.set_ylabel(f"Omega2_{rotor} [rad2/s2]")
        ax.grid(alpha=0.3)
    axes[0][0].legend(loc="upper right", fontsize="small", ncol=3)
    axes[-1][0].set_xlabel("time [s]")
    _save(fig, path)


def energy_figure(runs: dict[str, np.ndarray], path: Path, pulses: list[float]) -> None:
    fig, axes = _figure(1, 1, "IDA-PBC desired energy H_d\n(not a Lyapunov function of this "
                        "loop: it rises between pulses too, see docs/damping.md)")
    ax = axes[0][0]
    drawn = False
    for i, (label, d) in enumerate(runs.items()):
        if "controller.H_d" in d.dtype.names:
            ax.semilogy(d["time"], np.maximum(d["controller.H_d"], 1e-12),
                        color=colour(label, i), lw=1.0, label=f"H_d, {LABELS.get(label, label)}")
            drawn = True
    _mark_pulses(ax, pulses)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("H_d [J]")
    ax.grid(alpha=0.3, which="both")
    if drawn:
        ax.legend(loc="best")
    else:
        ax.text(0.5, 0.5, "no controller.H_d recorded (not an IDA-PBC run)", ha="center",
                transform=ax.transAxes)
    _save(fig, path)


def read_run(csv: Path) -> np.ndarray:
    """A results.csv with a row and every column the figures draw (else ResultsError)."""
    data = read_results(csv)
    missing = [n for n in NEEDED if n not in data.dtype.names]
    if missing:
        raise ResultsError(f"{csv} lacks the columns {', '.join(missing)} that the figures "
                           "draw (a run of the paper loop records them)")
    if len(data) == 0:
        raise ResultsError(f"{csv} holds no rows")
    return data


PULSE_PARAMETERS = {"amplitude", "width", "t_x", "t_y", "t_z"}  # ForcePulses' own


def read_summary(run_dir: Path) -> dict | None:
    """The run's summary.json, or None when it has none (a killed run) or it cannot be read."""
    try:
        summary = json.loads((Path(run_dir) / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):  # RecursionError: absurdly nested JSON
        return None
    return summary if isinstance(summary, dict) else None


def _as_run(summary: dict | None, component: str) -> dict | None:
    """A component's parameters as run, from a summary (None when it does not record them:
    written before quadcosim did, or the system has no such component)."""
    try:
        parameters = summary["components"][component]["parameters_as_run"]
    except (KeyError, TypeError):
        return None
    return parameters if isinstance(parameters, dict) else None


def pulses_as_run(summary: dict | None) -> list[float] | None:
    """The pulse onsets the run's disturbance parameters give before the run ended (a run
    that failed or was interrupted ends before its stop time), or None when its summary does
    not hold them (nor when its disturbance is not a ForcePulses FMU)."""
    disturbance = _as_run(summary, "disturbance")
    if disturbance is None or not disturbance.keys() >= PULSE_PARAMETERS:
        return None
    try:
        settings = summary["settings"]
        experiment = Experiment(float(settings["start_time"]), float(settings["stop_time"]),
                                float(settings["step"]))
        end = float(summary.get("end_time", experiment.stop))
        return until(end, [t for _, t in pulse_onsets(disturbance, experiment)])
    except (KeyError, TypeError, ValueError):
        return None


def until(end: float, pulses: list[float]) -> list[float]:
    """The pulses a run that ended at `end` lived to: one at `end` itself is the step that
    failed, and its row (the state the failure left) is recorded."""
    return [t for t in pulses if t <= end]


def rotor_limit(summary: dict | None) -> float | None:
    """The plant's Omega2_max as run, or None when the summary does not hold a valid one."""
    plant = _as_run(summary, "plant")
    try:
        limit = float(plant["Omega2_max"])
    except (KeyError, TypeError, ValueError):
        return None
    return limit if math.isfinite(limit) and limit >= 0.0 else None


def draw_figures(run_dirs: dict[str, Path], out_dir: Path,
                 pulses: list[float] | None = None) -> list[Path]:
    """Every figure for the runs {label: folder with results.csv}; returns the files. The
    pulse lines are at `pulses` when given (a study knows its parameters), else where each
    run's parameters (its summary.json) or, failing those, its recorded disturbance outputs
    put them."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = {label: read_run(Path(d) / "results.csv") for label, d in run_dirs.items()}
    summaries = {label: read_summary(Path(d)) for label, d in run_dirs.items()}
    pulses = all_pulses(runs, summaries) if pulses is None else pulses
    limits = {label: rotor_limit(summary) for label, summary in summaries.items()}
    path_figure(runs, out_dir / FIGURES[0])
    controlled_dof_figure(runs, out_dir / FIGURES[1], pulses)
    roll_pitch_figure(runs, out_dir / FIGURES[2], pulses)
    control_figure(runs, out_dir / FIGURES[3], pulses, limits)
    energy_figure(runs, out_dir / FIGURES[4], pulses)
    return [out_dir / f for f in FIGURES]
