"""The study's figures, drawn from the files of earlier runs (so any run can be redrawn): each
run's results.csv, and from its summary.json the parameters it ran with and how it ended, when
it has them.

One colour per controller everywhere, each run named by its controller (from its summary, else
from the columns only one controller records); the reference in black, dashed (runs that follow
different references: one line style each); the force pulses as grey vertical lines on every
time plot and as stars on the path: a study's from its parameters, else every run's from the
disturbance's parameters in its summary.json, else from its recorded disturbance outputs (which
miss a pulse shorter than the recording interval between two rows: a run killed before writing
its summary). A run that did not complete says so in every figure's title and legend, and a red
line marks where it stopped. Angles are in degrees, position errors in centimetres, and every
time plot shows the first 10 s (the start transient) beside the rest (the settled run) on a
scale of its own.
"""

import json
import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: files only
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from quadcosim.orchestrator.engine.recorder import ResultsError, read_results  # noqa: E402
from quadcosim.orchestrator.engine.system import Experiment  # noqa: E402
from quadcosim.orchestrator.studies.metrics import SETTLED_AFTER, SETTLED_FOR, wrap  # noqa: E402
from quadcosim.orchestrator.studies.scenarios import (  # noqa: E402
    CONTROLLERS,
    LABELS,
    pulse_onsets,
)

COLOURS = {"idapbc": "tab:blue", "backstepping": "tab:orange"}
REFERENCE_STYLES = ("k--", "k:", "k-.")  # one per distinct reference among the runs drawn
EXTRA_COLOURS = ("tab:green", "tab:red", "tab:purple", "tab:brown")
STOPPED_COLOUR = "tab:red"
DPI = 100
FIGSIZE = (12.0, 9.0)  # inches: every PNG is 1200 x 900 px
FIGURES = ("fig3_path.png", "fig4_controlled_dof.png", "fig5_roll_pitch.png",
           "fig6_control.png", "energy.png")
NEEDED = ("time", *(f"plant.{n}" for n in ("x", "y", "z", "phi", "theta", "psi", "phi_dot",
                                           "theta_dot", "saturated")),
          *(f"reference.{n}_ref" for n in ("x", "y", "z", "psi")),
          *(f"controller.Omega2_{i}" for i in range(1, 5)))  # what the figures draw
FORCES = ("F_x", "F_y", "F_z")
# The symbols of the figures' axes, in mathtext.
SYMBOLS = {"x": "x", "y": "y", "z": "z", "psi": r"\psi", "phi": r"\phi", "theta": r"\theta",
           "phi_dot": r"\dot{\phi}", "theta_dot": r"\dot{\theta}"}
CM_PER_M = 100.0
NO_SUMMARY = "no summary.json"  # how a run without one is named: it may have completed
MIN_SPAN = 0.004  # of a panel's time range: the narrowest clamp shading drawn, to be seen


@dataclass(frozen=True)
class Pulse:
    """A force pulse: its onset [s], its world force [N] and width [s] where known."""

    time: float
    force: tuple[float, float, float] | None = None
    width: float | None = None

    @property
    def text(self) -> str:
        """'+X 10 N' (the axis it pushes along), or 'pulse' when its force is unknown."""
        if self.force is None or not any(self.force):
            return "pulse"
        axis = max(range(3), key=lambda i: abs(self.force[i]))
        sign = "+" if self.force[axis] > 0 else "-"
        return f"{sign}{'XYZ'[axis]} {math.hypot(*self.force):.3g} N"


@dataclass(frozen=True)
class Look:
    """How one run is drawn: its legend name (the controller, and how it ended when it did not
    complete), its colour, and its end time when it stopped early."""

    name: str
    colour: str
    stopped: str | None = None
    end: float | None = None

    @property
    def legend(self) -> str:
        return self.name if self.stopped is None else f"{self.name} ({self.stopped})"


@dataclass
class Runs:
    """The runs a figure draws, keyed by label, with what the figures need to know of them.

    Attributes
    ----------
    data : dict of str to numpy.ndarray
        Each run's results.csv as a structured array.
    looks : dict of str to Look
        Each run's legend name, colour and how it ended.
    pulses : list of Pulse
        The pulses every time plot marks.
    limits : dict of str to float or None
        Each run's Omega2_max, where its summary tells it.
    run_pulses : dict of str to list of Pulse
        Each run's own pulses (runs may be pushed differently).
    plants : dict of str to dict or None
        Each run's plant parameters as run, where its summary tells them.
    """

    data: dict[str, np.ndarray]
    looks: dict[str, Look]
    pulses: list[Pulse]
    limits: dict[str, float | None]
    run_pulses: dict[str, list[Pulse]]
    plants: dict[str, dict | None]

    @property
    def banner(self) -> str | None:
        """The line every figure's title adds when a run did not complete."""
        stopped = [look for look in self.looks.values() if look.stopped]
        if not stopped:
            return None
        known = any(not look.stopped.startswith(NO_SUMMARY) for look in stopped)
        return (("NOT COMPLETED: " if known else "")
                + "; ".join(f"{look.name} {look.stopped}" for look in stopped)
                + " (its curves end there)")


def recorded_pulses(data: np.ndarray) -> list[Pulse]:
    """The pulses the recorded disturbance outputs show: where any F_x/F_y/F_z becomes
    non-zero (a failed run's last row may hold NaN where nothing was read: not a pulse), with
    the force of that row and the time until the force is zero again."""
    names = [n for n in data.dtype.names if n.rsplit(".", 1)[-1] in FORCES]
    if not names:
        return []
    on = np.zeros(len(data), dtype=bool)
    for n in names:
        on |= np.isfinite(data[n]) & (data[n] != 0.0)
    starts = np.flatnonzero(on & ~np.concatenate([[False], on[:-1]]))
    ends = np.flatnonzero(~on & np.concatenate([[False], on[:-1]]))
    time = data["time"]
    pulses = []
    for i in starts:
        force = [0.0, 0.0, 0.0]
        for n in names:
            force[FORCES.index(n.rsplit(".", 1)[-1])] += float(np.nan_to_num(data[n][i]))
        later = ends[ends > i]
        width = float(time[later[0]] - time[i]) if later.size else None
        pulses.append(Pulse(float(time[i]), tuple(force), width))
    return pulses


def pulse_instants(data: np.ndarray) -> list[float]:
    """Onsets of the disturbance pulses the recorded outputs show (recorded_pulses)."""
    return [p.time for p in recorded_pulses(data)]


def _run_pulses(data: dict[str, np.ndarray],
                summaries: dict[str, dict | None]) -> dict[str, list[Pulse]]:
    """Each run's pulses: from its parameters where its summary holds them, else recorded."""
    found = {label: _pulses_of(summaries.get(label)) for label in data}
    return {label: recorded_pulses(d) if found[label] is None else found[label]
            for label, d in data.items()}


def all_pulses(runs: dict[str, np.ndarray],
               summaries: dict[str, dict | None] | None = None) -> list[float]:
    """The pulse onsets of every run, each instant once: from the disturbance's parameters in
    its summary where that holds them (pulses_as_run), else from its recorded outputs."""
    per_run = _run_pulses(runs, summaries or {})
    return sorted({p.time for pulses in per_run.values() for p in pulses})


def pulses_at(times: list[float], runs: dict[str, np.ndarray],
              summaries: dict[str, dict | None]) -> list[Pulse]:
    """A Pulse per onset in `times`, with the force and width some run's parameters or
    recorded outputs give for it (to 1e-9 s), else unknown."""
    known = [p for pulses in _run_pulses(runs, summaries).values() for p in pulses
             if p.force is not None]
    found = []
    for t in times:
        same = [p for p in known if abs(p.time - t) <= 1e-9]
        agreed = same and all(p.force == same[0].force for p in same)
        found.append(same[0] if agreed else Pulse(t))  # runs pushed differently: no one force
    return found


REFERENCE_COLUMNS = tuple(f"reference.{n}_ref" for n in ("x", "y", "z", "psi"))


def same_reference(a: np.ndarray, b: np.ndarray) -> bool:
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
        group = next((g for g in groups if all(same_reference(r, d) for _, r in g)), None)
        if group is None:
            groups.append([(label, d)])
        else:
            group.append((label, d))
    chosen = [max(g, key=lambda run: len(run[1])) for g in groups]
    if len(chosen) == 1:
        return [("reference", chosen[0][1])]
    return [(f"reference, {LABELS.get(label, label)}", d) for label, d in chosen]


def controller_of(summary: dict | None, data: np.ndarray) -> str | None:
    """The run's controller ("idapbc", "backstepping"): its summary's controller FMU, else
    the outputs only that controller records; None when neither tells."""
    try:
        fmu = summary["components"]["controller"]["fmu"]
    except (KeyError, TypeError):
        fmu = None
    by_fmu = {name: kind for kind, name in CONTROLLERS.items()}
    if fmu in by_fmu:
        return by_fmu[fmu]
    names = data.dtype.names
    if "controller.H_d" in names:
        return "idapbc"
    return "backstepping" if "controller.phi_d" in names else None


def _last_time(data: np.ndarray) -> float:
    return float(data["time"][-1])


def stopped_note(summary: dict | None, data: np.ndarray) -> str | None:
    """'failed at t = 1.14 s' for a run that did not complete, else None: from its summary;
    without one (a run killed before it could write it), from its last row, which a failed
    step leaves with NaN where nothing was read."""
    if summary is None:
        last = data[-1]
        if any(not math.isfinite(float(last[n])) for n in NEEDED if n in data.dtype.names):
            return f"failed at t = {_last_time(data):.4g} s"
        return f"{NO_SUMMARY}: rows to t = {_last_time(data):.4g} s, status unknown"
    status = summary.get("status", "completed")
    if status == "completed":
        return None
    end = summary.get("end_time")
    return str(status) if not isinstance(end, int | float) else f"{status} at t = {end:.4g} s"


def looks(data: dict[str, np.ndarray], summaries: dict[str, dict | None]) -> dict[str, Look]:
    """Each run's legend name and colour: its controller's, with its label (the folder) added
    when another run has the same controller or none is known."""
    kinds = {label: controller_of(summaries.get(label), d) for label, d in data.items()}
    counts = {kind: list(kinds.values()).count(kind) for kind in kinds.values()}
    taken: set[str] = set()
    result = {}
    for index, (label, d) in enumerate(data.items()):
        kind = kinds[label]
        if kind is None:
            name = LABELS.get(label, label)
        else:
            name = LABELS[kind] if counts[kind] == 1 else f"{LABELS[kind]}, {label}"
        hue = COLOURS.get(kind) if kind is not None and COLOURS.get(kind) not in taken else None
        hue = hue or next((c for c in EXTRA_COLOURS if c not in taken),
                          EXTRA_COLOURS[index % len(EXTRA_COLOURS)])
        taken.add(hue)
        note = stopped_note(summaries.get(label), d)
        result[label] = Look(name, hue, note, _last_time(d) if note else None)
    return result


# --- drawing helpers -------------------------------------------------------------------------

def _windows(runs: Runs) -> list[tuple[float, float]]:
    """The time panels of every time plot: the start transient (the first 10 s) and the rest,
    when the runs last long enough for a settled part; else the whole run."""
    start = min(float(d["time"][0]) for d in runs.data.values())
    end = max(_last_time(d) for d in runs.data.values())
    split = start + SETTLED_AFTER
    if end < split + SETTLED_FOR:
        return [(start, end if end > start else start + 1.0)]
    return [(start, split), (split, end)]


def _window_title(window: tuple[float, float], windows: list[tuple[float, float]]) -> str:
    if len(windows) == 1:
        return "whole run"
    if window == windows[0]:
        return f"start: {window[0]:g} to {window[1]:g} s"
    return f"settled: from {window[0]:g} s (own scale)"


def _rows(d: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    t = d["time"]
    return (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)


def _scale_rows(runs: Runs, label: str) -> np.ndarray:
    """The rows a run's axes are scaled to: all but the last of a run that stopped (the state
    its failing step left, often far out of the model's domain: drawn, not scaled to)."""
    keep = np.ones(len(runs.data[label]), dtype=bool)
    if runs.looks[label].end is not None and len(keep) > 1:
        keep[-1] = False
    return keep


def _mark_events(ax, runs: Runs, window: tuple[float, float]) -> None:
    """The pulses (grey, dotted) and the ends of the runs that stopped (red) in `window`."""
    first = True
    for p in runs.pulses:
        if window[0] - 1e-9 <= p.time <= window[1] + 1e-9:
            ax.axvline(p.time, color="0.55", lw=0.9, ls=":",
                       label="force pulse" if first else None)
            first = False
    for look in runs.looks.values():
        if look.end is not None and window[0] <= look.end <= window[1] + 1e-9:
            ax.axvline(look.end, color=STOPPED_COLOUR, lw=1.2, ls="-",
                       label=f"{look.name} {look.stopped}")
    ax.set_xlim(*window)


def _fit_y(ax, arrays: list[np.ndarray], include: tuple[float, ...] = ()) -> None:
    """Y limits around the finite values of `arrays` (and `include`), with a margin."""
    values = [a[np.isfinite(a)] for a in arrays]
    values = [v for v in values if v.size]
    if not values and not include:
        return
    low = min([float(v.min()) for v in values] + list(include))
    high = max([float(v.max()) for v in values] + list(include))
    margin = 0.06 * (high - low) or max(abs(high) * 0.05, 1e-6)
    ax.set_ylim(low - margin, high + margin)


def _figure(runs: Runs, title: str, rows: int, cols: int, **kwargs):
    fig, axes = plt.subplots(rows, cols, figsize=FIGSIZE, dpi=DPI, squeeze=False, **kwargs)
    top = 0.89 if runs.banner is None else 0.86
    fig.subplots_adjust(left=0.075, right=0.985, top=top, bottom=0.12, hspace=0.22,
                        wspace=0.22)
    _title(fig, runs, title)
    return fig, axes


def _title(fig: Figure, runs: Runs, title: str) -> None:
    banner = runs.banner
    if banner is None:
        fig.suptitle(title)
    else:
        fig.suptitle(f"{title}\n{banner}", color=STOPPED_COLOUR)


def _legend(fig: Figure, axes, ncol: int = 6) -> None:
    """One legend for the figure, above its panels: every distinct entry of `axes`."""
    entries: dict[str, object] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(label, handle)
    fig.legend(list(entries.values()), list(entries), loc="lower center",
               ncol=min(ncol, len(entries)), fontsize="small", frameon=False)


def _time_axes(axes, windows) -> None:
    for ax, window in zip(axes[0], windows[-len(axes[0]):]):
        ax.set_title(_window_title(window, windows), fontsize="medium")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)


def _save(fig: Figure, path: Path) -> None:
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


# --- the figures -----------------------------------------------------------------------------

def _index_at(d: np.ndarray, t: float) -> int | None:
    """The first row at or after `t` with a finite position (None past the run's end)."""
    finite = np.isfinite(d["plant.x"]) & np.isfinite(d["plant.y"]) & np.isfinite(d["plant.z"])
    rows = np.flatnonzero((d["time"] >= t - 1e-9) & finite)
    return int(rows[0]) if rows.size else None


def _last_finite(values: np.ndarray) -> int:
    rows = np.flatnonzero(np.isfinite(values))
    return int(rows[-1]) if rows.size else 0


def space_limits(runs: Runs, up_to: float | None = None) -> list[tuple[float, float]]:
    """The x, y, z limits of a view of the path (up to the time `up_to`, default the end):
    the references and the vehicles, but no farther than the references' span (at least
    1 m) beyond them (a run that left the model's domain leaves the view, instead of
    shrinking the path to a dot)."""
    limits = []
    for axis in "xyz":
        reference = np.concatenate([d[f"reference.{axis}_ref"][_until(d, up_to)]
                                    for d in runs.data.values()])
        reference = reference[np.isfinite(reference)]
        flown = np.concatenate([d[f"plant.{axis}"][_scale_rows(runs, label) & _until(d, up_to)]
                                for label, d in runs.data.items()])
        flown = flown[np.isfinite(flown)]
        both = np.concatenate([reference, flown])
        low, high = (float(both.min()), float(both.max())) if both.size else (-1.0, 1.0)
        if reference.size:
            reach = max(float(np.ptp(reference)), 1.0)
            low = max(low, float(reference.min()) - reach)
            high = min(high, float(reference.max()) + reach)
        margin = 0.04 * (high - low) or 0.5
        limits.append((low - margin, high + margin))
    return limits


def _until(d: np.ndarray, up_to: float | None) -> np.ndarray:
    return np.ones(len(d), dtype=bool) if up_to is None else d["time"] <= up_to + 1e-9


def _inside(d: np.ndarray, prefix: tuple[str, str], limits: list[tuple[float, float]],
            up_to: float | None = None) -> list[np.ndarray]:
    """x, y, z of `prefix` ("plant.", "") or ("reference.", "_ref") up to `up_to`, NaN
    outside `limits`: the 3-D axes do not clip what lies outside their box."""
    rows = _until(d, up_to)
    values = [np.array(d[f"{prefix[0]}{a}{prefix[1]}"][rows], dtype=float) for a in "xyz"]
    outside = np.zeros(int(rows.sum()), dtype=bool)
    for v, (low, high) in zip(values, limits):
        outside |= ~((v >= low) & (v <= high))
    for v in values:
        v[outside] = np.nan
    return values


def path_figure(runs: Runs) -> Figure:
    """Fig. 3: the path in space beside two views from above, of the whole run and of its
    start transient (where the laws part), with the start, the pulses (stars where each vehicle
    was at each onset, named by their force) and a red cross where a run stopped early."""
    fig = plt.figure(figsize=FIGSIZE, dpi=DPI)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.4, 1.0), left=0.0, right=0.97,
                            top=0.92 if runs.banner is None else 0.88, bottom=0.1, wspace=0.18,
                            hspace=0.28)
    space = fig.add_subplot(grid[:, 0], projection="3d")
    whole, start = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    limits = space_limits(runs)
    for k, (label, d) in enumerate(references(runs.data)):
        space.plot(*_inside(d, ("reference.", "_ref"), limits),
                   REFERENCE_STYLES[k % len(REFERENCE_STYLES)], lw=1.0, label=label)
    for label, d in runs.data.items():
        look = runs.looks[label]
        space.plot(*_inside(d, ("plant.", ""), limits), color=look.colour, lw=1.0,
                   label=look.legend, alpha=0.9)
    _space_marks(space, runs, limits)
    space.set_xlim(*limits[0])
    space.set_ylim(*limits[1])
    space.set_zlim(*limits[2])
    spans = [high - low for low, high in limits]
    space.set_box_aspect([max(s, 0.3 * max(spans)) for s in spans], zoom=1.12)
    space.set_xlabel("$x$ [m]")
    space.set_ylabel("$y$ [m]")
    space.set_zlabel("$z$ [m]")
    first = min(float(d["time"][0]) for d in runs.data.values())
    _plane(whole, runs, limits, None, "seen from above ($x$-$y$), the whole run")
    split = first + SETTLED_AFTER
    _plane(start, runs, space_limits(runs, split), split,
           f"the start, {first:g} to {split:g} s, from above")
    _title(fig, runs, "Fig. 3: path tracking")
    handles, labels = space.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)),
               fontsize="small", frameon=False)
    return fig


def _plane(ax, runs: Runs, limits: list[tuple[float, float]], up_to: float | None,
           title: str) -> None:
    """A view from above of the runs up to `up_to`, within `limits`, with its marks."""
    for k, (_, d) in enumerate(references(runs.data)):
        x, y, _ = _inside(d, ("reference.", "_ref"), limits, up_to)
        ax.plot(x, y, REFERENCE_STYLES[k % len(REFERENCE_STYLES)], lw=1.0)
    for label, d in runs.data.items():
        x, y, _ = _inside(d, ("plant.", ""), limits, up_to)
        ax.plot(x, y, color=runs.looks[label].colour, lw=1.0, alpha=0.9)
    for (x, y, _), marker in zip(_starts(runs), "os^v"):
        ax.scatter([x], [y], color="k", marker=marker, s=40, zorder=4)
    for pulse in runs.pulses:
        if up_to is not None and pulse.time > up_to:
            continue
        for label, d in runs.data.items():
            i = _index_at(d, pulse.time)
            if i is not None:
                ax.scatter([d["plant.x"][i]], [d["plant.y"][i]], **_star(runs, label))
        _annotate_pulse(ax, runs, pulse, limits)
    for label, d in runs.data.items():
        look = runs.looks[label]
        if look.end is not None and (up_to is None or look.end <= up_to):
            x, y, _ = (float(v[_last_finite(v)]) for v in _inside(d, ("plant.", ""), limits))
            ax.scatter([x], [y], marker="X", s=120, color=STOPPED_COLOUR, zorder=6)
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("$x$ [m]")
    ax.set_ylabel("$y$ [m]")
    ax.set_title(title, fontsize="medium")
    ax.grid(alpha=0.3)


def _starts(runs: Runs) -> list[tuple[float, float, float]]:
    return sorted({(float(d["plant.x"][0]), float(d["plant.y"][0]), float(d["plant.z"][0]))
                   for d in runs.data.values()})


def _star(runs: Runs, label: str) -> dict:
    return dict(marker="*", s=160, color=runs.looks[label].colour, edgecolor="k",
                linewidth=0.6, zorder=5)


def _space_marks(space, runs: Runs, limits: list[tuple[float, float]]) -> None:
    """The start points, the pulse stars and the red crosses where runs stopped (at their
    last position within `limits`), in the 3-D view and its legend."""
    for (x, y, z), marker in zip(_starts(runs), "os^v"):
        space.scatter([x], [y], [z], color="k", marker=marker, s=40,
                      label=f"start ({x:g}, {y:g}, {z:g})")
    for k, pulse in enumerate(runs.pulses):
        for n, (label, d) in enumerate(runs.data.items()):
            i = _index_at(d, pulse.time)
            if i is not None:
                space.scatter([d["plant.x"][i]], [d["plant.y"][i]], [d["plant.z"][i]],
                              **_star(runs, label), label="force pulse (where each vehicle "
                              "was)" if k == 0 and n == 0 else None)
    for label, d in runs.data.items():
        look = runs.looks[label]
        if look.end is None:
            continue
        x, y, z = (float(v[_last_finite(v)]) for v in _inside(d, ("plant.", ""), limits))
        space.scatter([x], [y], [z], marker="X", s=120, color=STOPPED_COLOUR, zorder=6,
                      label=f"{look.name} {look.stopped}")


def _annotate_pulse(plane, runs: Runs, pulse: Pulse, limits: list[tuple[float, float]]) -> None:
    """'+X 10 N at 4 s' beside the first run's star in a view from above, on the side of the
    view's middle (a label outside a closed path would leave the panel)."""
    middle = [(low + high) / 2 for low, high in limits[:2]]
    for d in runs.data.values():
        i = _index_at(d, pulse.time)
        if i is not None:
            at = (float(d["plant.x"][i]), float(d["plant.y"][i]))
            towards = (middle[0] - at[0], middle[1] - at[1])
            norm = math.hypot(*towards) or 1.0
            plane.annotate(f"{pulse.text} at {pulse.time:g} s", at,
                           xytext=(45 * towards[0] / norm, 45 * towards[1] / norm),
                           textcoords="offset points", fontsize="small", ha="center",
                           va="center", arrowprops=dict(arrowstyle="-", color="0.4", lw=0.6))
            return


def _error(d: np.ndarray, name: str) -> np.ndarray:
    """The tracking error of `name` in the figures' unit: cm, or deg for psi (wrapped)."""
    e = d[f"plant.{name}"] - d[f"reference.{name}_ref"]
    if name == "psi":
        return np.degrees(np.vectorize(wrap)(e))
    return CM_PER_M * e


def _value(d: np.ndarray, column: str) -> np.ndarray:
    """A recorded pose value in the figures' unit: m, or deg for an angle."""
    name = column.rsplit(".", 1)[-1]
    angle = name.startswith(("phi", "theta", "psi"))
    return np.degrees(d[column]) if angle else d[column]


DOF = (("x", "m", "cm"), ("y", "m", "cm"), ("z", "m", "cm"), ("psi", "deg", "deg"))


def controlled_dof_figure(runs: Runs) -> Figure:
    """Fig. 4: x, y, z, psi over the whole run (left), their errors in the start transient and,
    on a scale of their own, in the settled run (right)."""
    windows = _windows(runs)
    fig, axes = _figure(runs, "Fig. 4: the controlled degrees of freedom (left) and their "
                        "tracking errors", 4, 1 + len(windows), sharex="col")
    whole = (windows[0][0], windows[-1][1])
    for row, (name, unit, error_unit) in enumerate(DOF):
        value = axes[row][0]
        scale = []
        for k, (label, d) in enumerate(references(runs.data)):
            reference = _value(d, f"reference.{name}_ref")
            value.plot(d["time"], reference, REFERENCE_STYLES[k % len(REFERENCE_STYLES)],
                       lw=1.0, label=label)
            scale.append(reference)
        for label, d in runs.data.items():
            look, values = runs.looks[label], _value(d, f"plant.{name}")
            value.plot(d["time"], values, color=look.colour, lw=0.9, label=look.legend)
            scale.append(values[_scale_rows(runs, label)])
        _fit_y(value, scale)
        value.set_ylabel(f"${SYMBOLS[name]}$ [{unit}]")
        _mark_events(value, runs, whole)
        for ax, window in zip(axes[row][1:], windows):
            _draw_series(ax, runs, window, lambda d, n=name: _error(d, n))
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_ylabel(f"${SYMBOLS[name]} - {SYMBOLS[name]}_\\mathrm{{ref}}$ [{error_unit}]")
            _mark_events(ax, runs, window)
    axes[0][0].set_title("whole run", fontsize="medium")
    for ax, window in zip(axes[0][1:], windows):
        ax.set_title(f"error, {_window_title(window, windows)}", fontsize="medium")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    _legend(fig, axes[:, 0])
    return fig


def _draw_series(ax, runs: Runs, window: tuple[float, float], values, desired=None,
                 include: tuple[float, ...] = ()) -> None:
    """Each run's `values(d)` over `window` in its colour (the first run on top), and its
    `desired(d)` dashed where that gives one; the y axis fitted to what was drawn (the rows of
    _scale_rows) and `include`."""
    scale = []
    for i, (label, d) in enumerate(runs.data.items()):
        look, rows = runs.looks[label], _rows(d, window)
        on_top = len(runs.data) - i
        for series, style, name in ((values(d), "-", look.legend),
                                    (desired(d) if desired else None, "--", None)):
            if series is None:
                continue
            ax.plot(d["time"][rows], series[rows], style, color=look.colour, lw=0.8,
                    zorder=on_top, alpha=0.9, label=name or desired.label(look))
            scale.append(series[rows & _scale_rows(runs, label)])
    _fit_y(ax, scale, include)


ROLL_PITCH = (("phi", "deg"), ("theta", "deg"), ("phi_dot", "deg/s"), ("theta_dot", "deg/s"))


class _Desired:
    """The dashed attitude a cascaded controller commands (backstepping's phi_d, theta_d)."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __call__(self, d: np.ndarray) -> np.ndarray | None:
        column = f"controller.{self.name}_d"
        return _value(d, column) if column in d.dtype.names else None

    def label(self, look: Look) -> str:
        return f"${SYMBOLS[self.name]}_d$, {look.name}"


def roll_pitch_figure(runs: Runs) -> Figure:
    """Fig. 5: roll, pitch and their rates, in the start transient and in the settled run."""
    windows = _windows(runs)
    fig, axes = _figure(runs, r"Fig. 5: roll $\phi$, pitch $\theta$ and their rates (IDA-PBC "
                        "only stabilizes them; backstepping tracks its $\\phi_d$, $\\theta_d$, "
                        "dashed)", 4, len(windows), sharex="col")
    for row, (name, unit) in enumerate(ROLL_PITCH):
        for ax, window in zip(axes[row], windows):
            _draw_series(ax, runs, window, lambda d, n=name: _value(d, f"plant.{n}"),
                         _Desired(name))
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_ylabel(f"${SYMBOLS[name]}$ [{unit}]")
            _mark_events(ax, runs, window)
    _time_axes(axes, windows)
    _legend(fig, axes.flat)
    return fig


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


def _shade_clamps(ax, runs: Runs, rotor: int, window: tuple[float, float],
                  per_rotor: bool) -> None:
    """The clamped stretches of each run: shaded in its colour (at least MIN_SPAN of the panel
    wide, to be seen) and the clamped samples of its command drawn over in red."""
    width = MIN_SPAN * (window[1] - window[0])
    for label, d in runs.data.items():
        look, rows = runs.looks[label], _rows(d, window)
        time = d["time"][rows]
        clamped = clamped_rows(d, rotor, runs.limits[label] if per_rotor else None)[rows]
        for k, (a, b) in enumerate(_spans(time, clamped)):
            ax.axvspan(a, max(b, a + width), color=look.colour, alpha=0.3, lw=0,
                       label=f"{look.name}: clamped" if k == 0 else None)
        if per_rotor and clamped.any():
            command = d[f"controller.Omega2_{rotor}"][rows]
            ax.plot(time, np.where(clamped, command, np.nan), ".", color=STOPPED_COLOUR, ms=3,
                    label="command the plant clamps")


OMEGA2_MAX = r"$\Omega_\mathrm{max}^2$"


def _sci(value: float) -> str:
    """2.5e6 as mathtext: '$2.5 \\times 10^{6}$'."""
    if value == 0:
        return "0"
    exponent = math.floor(math.log10(abs(value)))
    return f"${value / 10 ** exponent:.3g} \\times 10^{{{exponent}}}$"


def _name_limits(ax, ceilings: list[float]) -> None:
    """'0' and 'Omega2_max' written on their lines, at the panel's right end."""
    for level, text, below in ((0.0, "0", False), *((c, OMEGA2_MAX, True) for c in ceilings)):
        ax.annotate(text, (1.0, level), xycoords=("axes fraction", "data"),
                    xytext=(-4, -2 if below else 2), textcoords="offset points", ha="right",
                    va="top" if below else "bottom", fontsize="small", color=STOPPED_COLOUR)


def control_figure(runs: Runs) -> Figure:
    """Fig. 6: the four commands as the controllers output them, with the plant's limits 0 and
    Omega2_max; shaded where the plant clamps them: per rotor, the rows whose command lies
    outside [0, Omega2_max] (clamped_rows), when every run's Omega2_max is known, else the steps
    in which any rotor was clamped."""
    per_rotor = all(runs.limits.get(label) is not None for label in runs.data)
    shading = (f"where the plant clamps that rotor's command to [0, {OMEGA2_MAX}]"
               if per_rotor else "steps in which the plant clamped any rotor's command")
    windows = _windows(runs)
    fig, axes = _figure(runs, "Fig. 6: rotor commands $\\Omega_i^2$ as the controllers output "
                        f"them\n(shaded: {shading})", 4, len(windows), sharex="col")
    ceilings = sorted({v for v in runs.limits.values() if v is not None})
    for rotor in range(1, 5):
        for column, (ax, window) in enumerate(zip(axes[rotor - 1], windows)):
            # The start panel shows both limits; the settled one its own scale (a limit it
            # does not reach stays off it).
            _draw_series(ax, runs, window, lambda d, r=rotor: d[f"controller.Omega2_{r}"],
                         include=(0.0, *ceilings) if column == 0 else ())
            _shade_clamps(ax, runs, rotor, window, per_rotor)
            ax.axhline(0.0, color=STOPPED_COLOUR, lw=0.9, ls="--", label="the plant's limits: "
                       + ", ".join(["0", *(f"{OMEGA2_MAX} = {_sci(c)}" for c in ceilings)]))
            for ceiling in ceilings:
                ax.axhline(ceiling, color=STOPPED_COLOUR, lw=0.9, ls="--")
            if column == 0:
                _name_limits(ax, ceilings)
            ax.ticklabel_format(axis="y", style="sci", scilimits=(0, 0), useMathText=True)
            ax.set_ylabel(f"$\\Omega_{rotor}^2$ [rad$^2$/s$^2$]")
            _mark_events(ax, runs, window)
    _time_axes(axes, windows)
    _legend(fig, axes.flat, ncol=4)
    return fig


def energy_figure(runs: Runs) -> Figure:
    """The IDA-PBC desired energy H_d, on a log scale."""
    fig, axes = _figure(runs, "IDA-PBC desired energy $H_d$ (not a Lyapunov function of this "
                        "loop: it rises between pulses too, see docs/damping.md)", 1, 1)
    ax = axes[0][0]
    drawn = False
    for label, d in runs.data.items():
        if "controller.H_d" in d.dtype.names:
            ax.semilogy(d["time"], np.maximum(d["controller.H_d"], 1e-12),
                        color=runs.looks[label].colour, lw=1.0,
                        label=f"$H_d$, {runs.looks[label].legend}")
            drawn = True
    start = min(float(d["time"][0]) for d in runs.data.values())
    _mark_events(ax, runs, (start, max(_last_time(d) for d in runs.data.values())))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("$H_d$ [J]")
    ax.grid(alpha=0.3, which="both")
    if drawn:
        ax.legend(loc="best")
    else:
        ax.text(0.5, 0.5, "no controller.H_d recorded (not an IDA-PBC run)", ha="center",
                transform=ax.transAxes)
    return fig


# --- the files -------------------------------------------------------------------------------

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


def _pulses_of(summary: dict | None) -> list[Pulse] | None:
    """The pulses the run's disturbance parameters give before the run ended, or None when
    its summary does not hold them (nor when its disturbance is not a ForcePulses FMU)."""
    disturbance = _as_run(summary, "disturbance")
    if disturbance is None or not disturbance.keys() >= PULSE_PARAMETERS:
        return None
    try:
        settings = summary["settings"]
        experiment = Experiment(float(settings["start_time"]), float(settings["stop_time"]),
                                float(settings["step"]))
        end = float(summary.get("end_time", experiment.stop))
        amplitude, width = float(disturbance["amplitude"]), float(disturbance["width"])
        onsets = pulse_onsets(disturbance, experiment)
    except (KeyError, TypeError, ValueError):
        return None
    return [Pulse(t, tuple(amplitude if a == axis else 0.0 for a in "xyz"), width)
            for axis, t in onsets if until(end, [t])]


def pulses_as_run(summary: dict | None) -> list[float] | None:
    """The pulse onsets the run's disturbance parameters give before the run ended (a run
    that failed or was interrupted ends before its stop time), or None when its summary does
    not hold them (nor when its disturbance is not a ForcePulses FMU)."""
    pulses = _pulses_of(summary)
    return None if pulses is None else [p.time for p in pulses]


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


def load_runs(run_dirs: dict[str, Path], pulses: list[float] | None = None) -> Runs:
    """The runs {label: folder with results.csv} as the figures and the animation draw them.

    Parameters
    ----------
    run_dirs : dict of str to Path
        Each run's label (its folder name, or the controller in a study) and folder.
    pulses : list of float, optional
        The pulse onsets, when the caller knows them (a study, from its parameters); else
        from each run's summary.json, or failing that its recorded disturbance outputs.

    Returns
    -------
    Runs
        The data, legend names and colours, pulses, rotor limits and plant parameters.

    Raises
    ------
    ResultsError
        When a results.csv cannot be read or lacks a column the figures draw.
    """
    data = {label: read_run(Path(d) / "results.csv") for label, d in run_dirs.items()}
    summaries = {label: read_summary(Path(d)) for label, d in run_dirs.items()}
    times = all_pulses(data, summaries) if pulses is None else list(pulses)
    return Runs(data, looks(data, summaries), pulses_at(times, data, summaries),
                {label: rotor_limit(summary) for label, summary in summaries.items()},
                _run_pulses(data, summaries),
                {label: _as_run(summary, "plant") for label, summary in summaries.items()})


def figures(runs: Runs) -> dict[str, Figure]:
    """Every figure of `runs`, by file name (FIGURES); the caller saves or closes them."""
    return dict(zip(FIGURES, (path_figure(runs), controlled_dof_figure(runs),
                              roll_pitch_figure(runs), control_figure(runs),
                              energy_figure(runs))))


def draw_figures(run_dirs: dict[str, Path], out_dir: Path,
                 pulses: list[float] | None = None) -> list[Path]:
    """Every figure for the runs {label: folder with results.csv}, written to `out_dir`.

    Parameters
    ----------
    run_dirs : dict of str to Path
        Each run's label and folder.
    out_dir : Path
        Where the PNGs go (made when missing).
    pulses : list of float, optional
        The pulse onsets when the caller knows them (see load_runs).

    Returns
    -------
    list of Path
        The files written, in the order of FIGURES.

    Raises
    ------
    ResultsError
        When a results.csv cannot be read or lacks a column the figures draw.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, fig in figures(load_runs(run_dirs, pulses)).items():
        _save(fig, out_dir / name)
    return [out_dir / f for f in FIGURES]
