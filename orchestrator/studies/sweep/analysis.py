"""A sweep's analysis from its runs.csv: distributions per controller, paired differences,
success against each varied dimension, heatmaps of 2-D grids, and report.md.

Everything is computed from the rows (sweep.json only names the varied parameters), so
`quadcosim sweep-report DIR` gives the same files for the same runs.csv. A run "succeeds" when
it completed and, where its settled position error is known, that error is below
`RECOVERED_M` (a run that ends on its feet far off the path has not recovered).
"""

import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadcosim.orchestrator.studies.scenarios import LABELS, controller_label
from quadcosim.orchestrator.studies.sweep.results import RUNS, SWEEP, read_rows

RECOVERED_M = 0.10  # settled RMS position error of a recovered run (the paper run's is 1-2 cm)
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0  # the confidence interval of a runs.csv is the same at every report
SIGNED_RANK_PAIRS = 6  # the fewest pairs whose exact two-sided test can reach p < 0.05
# The fewest pairs given a bootstrap interval: the percentile bootstrap only reshuffles the
# differences seen, so with few pairs its interval is too narrow (its spread is the sample's
# times sqrt((n - 1) / n), and the resamples take few distinct means: 3 for 2 pairs), and its
# coverage falls well short of 95 %; from about 10 pairs on it is a usable approximation.
BOOTSTRAP_PAIRS = 10
SETTLED = "position_error_rms_after_10s_m"
OVERALL = "position_error_rms_m"
FIGURE_METRICS = (("max_abs_phi_deg", "peak |phi| [deg]"),
                  ("control_effort_beyond_hover_rad2_per_s",
                   "control effort beyond hover [rad^2/s]"))


@dataclass
class Sweep:
    """A sweep's rows as numbers.

    Parameters
    ----------
    folder : Path
        The sweep's folder.
    columns : list of str
        The runs.csv columns.
    rows : list of dict
        One {column: text} per run.
    varied : list of str
        The varied `inst.param` columns.
    """

    folder: Path
    columns: list[str]
    rows: list[dict]
    varied: list[str]

    @property
    def controllers(self) -> list[str]:
        return list(dict.fromkeys(r["controller"] for r in self.rows))

    def of(self, controller: str) -> list[dict]:
        return [r for r in self.rows if r["controller"] == controller]

    @property
    def error_metric(self) -> str:
        """The settled RMS position error when the runs are long enough to have one, else
        the whole run's."""
        return SETTLED if any(r.get(SETTLED) for r in self.rows) else OVERALL


def load(folder: Path) -> Sweep:
    """The sweep in `folder` (runs.csv, and sweep.json for the varied names)."""
    folder = Path(folder)
    columns, rows = read_rows(folder / RUNS)
    try:
        varied = json.loads((folder / SWEEP).read_text(encoding="utf-8"))["varied"]
    except (OSError, ValueError, KeyError):
        varied = columns[3:columns.index("seed")] if "seed" in columns else []
    return Sweep(folder, columns, rows, varied)


def number(text: str) -> float:
    """A cell as a float (NaN when empty)."""
    return float(text) if text not in ("", None) else math.nan


def succeeded(row: dict) -> bool:
    """Completed, and recovered where the settled error tells."""
    if row["status"] != "completed":
        return False
    settled = number(row.get(SETTLED, ""))
    return math.isnan(settled) or settled < RECOVERED_M


def values(rows: list[dict], metric: str, completed_only: bool = True) -> np.ndarray:
    chosen = [r for r in rows if r["status"] == "completed" or not completed_only]
    found = np.array([number(r.get(metric, "")) for r in chosen], dtype=float)
    return found[np.isfinite(found)]


def controller_table(sweep: Sweep) -> dict[str, dict]:
    """Per controller: runs, counts by status, success rate, and the median / mean / 90th
    percentile of the position error over its completed runs."""
    metric = sweep.error_metric
    table = {}
    for controller in sweep.controllers:
        rows = sweep.of(controller)
        errors = values(rows, metric)
        entry = {"runs": len(rows), "success_rate": sum(map(succeeded, rows)) / len(rows),
                 **{status: sum(r["status"] == status for r in rows)
                    for status in ("completed", "failed", "diverged", "timeout")},
                 "metric": metric}
        if errors.size:
            entry.update(median=float(np.median(errors)), mean=float(errors.mean()),
                         p90=float(np.percentile(errors, 90)))
        table[controller] = entry
    return table


def every_pair(sweep: Sweep) -> list[dict]:
    """`paired` for every two controllers of the sweep, in run order (a, b), (a, c), (b, c):
    each pair on the points (same plant, seed and start) that both ran."""
    found = (paired(sweep, a, b) for a, b in itertools.combinations(sweep.controllers, 2))
    return [pair for pair in found if pair is not None]


def paired(sweep: Sweep, first: str | None = None, second: str | None = None) -> dict | None:
    """The paired difference first controller - second of the error metric, over the points
    both ran exactly once and both completed: the mean, its bootstrap 95 % confidence interval
    (percentile, resampled pairs; None below BOOTSTRAP_PAIRS pairs) and the Wilcoxon
    signed-rank test. Without `first` and `second`, the sweep's two controllers. None when
    there are not two controllers or fewer than two pairs."""
    from scipy import stats

    if first is None or second is None:
        if len(sweep.controllers) != 2:
            return None
        first, second = sweep.controllers
    metric = sweep.error_metric
    by_point = [_once_by_point(sweep.of(c)) for c in (first, second)]
    points = sorted(set(by_point[0]) & set(by_point[1]), key=int)
    pairs = [(number(by_point[0][p][metric]), number(by_point[1][p][metric])) for p in points
             if all(b[p]["status"] == "completed" for b in by_point)]
    pairs = [(a, b) for a, b in pairs if math.isfinite(a) and math.isfinite(b)]
    if len(pairs) < 2:
        return None
    difference = np.array([a - b for a, b in pairs])
    result = {"first": first, "second": second, "metric": metric, "pairs": len(pairs),
              "mean_difference": float(difference.mean()), "ci95": _bootstrap_ci95(difference),
              "first_better": int((difference < 0).sum()),
              "second_better": int((difference > 0).sum()), "wilcoxon_p": None}
    if np.count_nonzero(difference) >= 1:
        result["wilcoxon_p"] = float(stats.wilcoxon(difference).pvalue)
    return result


def _bootstrap_ci95(difference: np.ndarray) -> list[float] | None:
    """The percentile bootstrap 95 % interval of the mean of `difference`; None for fewer than
    BOOTSTRAP_PAIRS values."""
    if difference.size < BOOTSTRAP_PAIRS:
        return None
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    picks = rng.integers(0, difference.size, size=(BOOTSTRAP_RESAMPLES, difference.size))
    low, high = np.percentile(difference[picks].mean(axis=1), [2.5, 97.5])
    return [float(low), float(high)]


def _once_by_point(rows: list[dict]) -> dict[str, dict]:
    """The rows of one controller by point, leaving out points it ran more than once (a gain
    dimension of its own: no single partner there)."""
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["point"]] = counts.get(r["point"], 0) + 1
    return {r["point"]: r for r in rows if counts[r["point"]] == 1}


def by_dimension(sweep: Sweep) -> dict[str, dict[str, list[tuple[float, float, float]]]]:
    """For each varied parameter of more than one value (not the noise seed): per controller,
    (value, success rate, median error of the completed runs) at each value."""
    metric = sweep.error_metric
    found = {}
    for name in sweep.varied:
        if name == "plant.noise_seed" or name in _zipped_followers(sweep.folder):
            continue
        per = {}
        for controller in sweep.controllers:
            rows = [r for r in sweep.of(controller) if r.get(name, "") != ""]
            levels = sorted({number(r[name]) for r in rows})
            if len(levels) < 2:
                continue
            per[controller] = []
            for level in levels:
                at = [r for r in rows if number(r[name]) == level]
                errors = values(at, metric)
                per[controller].append((level, sum(map(succeeded, at)) / len(at),
                                        float(np.median(errors)) if errors.size else math.nan))
        if per:
            found[name] = per
    return found


def _zipped_followers(folder: Path) -> set[str]:
    """The parameters of zipped dimensions after their first: they move with it, so the
    first stands for the dimension."""
    try:
        spec = json.loads((folder / SWEEP).read_text(encoding="utf-8"))["spec"]
    except (OSError, ValueError, KeyError):
        return set()
    groups = spec.get("zip", [])
    groups = groups if isinstance(groups, list) else [groups]
    return {n for g in groups if isinstance(g, dict) for n in list(g)[1:]}


def grid_axes(sweep: Sweep) -> tuple[str, str] | None:
    """The two varied parameters a heatmap shows: the first two of the spec's grid with more
    than one value each."""
    try:
        spec = json.loads((sweep.folder / SWEEP).read_text(encoding="utf-8"))["spec"]
    except (OSError, ValueError, KeyError):
        return None
    grid = [n for n, v in spec.get("grid", {}).items()
            if len({r.get(n) for r in sweep.rows} - {""}) > 1]
    return (grid[0], grid[1]) if len(grid) >= 2 else None


def heatmap(sweep: Sweep, controller: str, axes: tuple[str, str]):
    """(x levels, y levels, success-rate matrix [y, x]) of one controller over `axes` (the
    other dimensions averaged over)."""
    rows = [r for r in sweep.of(controller) if r.get(axes[0]) and r.get(axes[1])]
    xs = sorted({number(r[axes[0]]) for r in rows})
    ys = sorted({number(r[axes[1]]) for r in rows})
    total = np.zeros((len(ys), len(xs)))
    good = np.zeros((len(ys), len(xs)))
    for r in rows:
        i, j = ys.index(number(r[axes[1]])), xs.index(number(r[axes[0]]))
        total[i, j] += 1
        good[i, j] += succeeded(r)
    with np.errstate(invalid="ignore"):
        return xs, ys, good / total


def write_report(folder: Path) -> list[Path]:
    """Figures, table.json, table.md and report.md of the sweep in `folder`.

    Parameters
    ----------
    folder : Path
        A folder written by `quadcosim sweep`.

    Returns
    -------
    list of Path
        The files written.
    """
    sweep = load(folder)
    if not sweep.rows:
        return []
    table, pairs = controller_table(sweep), every_pair(sweep)
    dimensions, axes = by_dimension(sweep), grid_axes(sweep)
    written = _figures(sweep, dimensions, axes)
    summary = {"controllers": table, "paired": pairs, "by_dimension": dimensions,
               "recovered_below_m": RECOVERED_M}
    if axes:
        summary["basin"] = {c: _basin(sweep, c, axes) for c in sweep.controllers}
    path = Path(folder) / "table.json"
    path.write_text(json.dumps(_finite(summary), indent=2, default=_plain) + "\n",
                    encoding="utf-8")
    written.append(path)
    path = Path(folder) / "table.md"
    path.write_text(_table_md(table), encoding="utf-8")
    written.append(path)
    path = Path(folder) / "report.md"
    path.write_text(_report_md(sweep, table, pairs, dimensions, summary.get("basin"), written),
                    encoding="utf-8")
    written.append(path)
    return written


def _finite(value):
    """`value` with every NaN or infinity as None (strict JSON has neither)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def _plain(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value.item() if hasattr(value, "item") else str(value)


def _basin(sweep: Sweep, controller: str, axes: tuple[str, str]) -> dict:
    xs, ys, rate = heatmap(sweep, controller, axes)
    return {"axes": list(axes), "points": int(np.isfinite(rate).sum()),
            "recovered_fraction": float(np.nanmean(rate)) if np.isfinite(rate).any() else None}


def _label(controller: str) -> str:
    return LABELS.get(controller, controller_label(controller))


def _figures(sweep: Sweep, dimensions: dict, axes: tuple[str, str] | None) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    metrics = ((sweep.error_metric, f"{sweep.error_metric} [m]"), *FIGURE_METRICS)
    fig, panels = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 3.4),
                               layout="constrained")
    for panel, (metric, label) in zip(panels, metrics):
        for controller in sweep.controllers:
            found = np.sort(values(sweep.of(controller), metric))
            if found.size:
                panel.step(found, np.arange(1, found.size + 1) / found.size, where="post",
                           label=_label(controller))
        panel.set_xlabel(label)
        panel.set_ylabel("fraction of completed runs")
        panel.grid(alpha=0.3)
    panels[0].legend()
    fig.suptitle("distributions per controller (ECDF)")
    written.append(_save(fig, sweep.folder / "distributions.png"))
    for name, per in dimensions.items():
        fig, (rate_panel, error_panel) = plt.subplots(1, 2, figsize=(9, 3.4),
                                                     layout="constrained")
        for controller, points in per.items():
            level, rate, error = zip(*points)
            rate_panel.plot(level, rate, "o-", label=_label(controller))
            error_panel.plot(level, error, "o-", label=_label(controller))
        rate_panel.set(xlabel=name, ylabel="success rate", ylim=(-0.05, 1.05))
        error_panel.set(xlabel=name, ylabel=f"median {sweep.error_metric} [m]")
        error_panel.set_yscale("log")
        for panel in (rate_panel, error_panel):
            panel.grid(alpha=0.3)
        rate_panel.legend()
        written.append(_save(fig, sweep.folder / f"by_{name.replace('.', '_')}.png"))
    if axes:
        fig, panels = plt.subplots(1, len(sweep.controllers),
                                   figsize=(4.6 * len(sweep.controllers), 4), squeeze=False,
                                   layout="constrained")
        for panel, controller in zip(panels[0], sweep.controllers):
            xs, ys, rate = heatmap(sweep, controller, axes)
            image = panel.imshow(rate, origin="lower", vmin=0, vmax=1, cmap="RdYlGn",
                                 extent=_extent(xs, ys), aspect="auto")
            panel.set(xlabel=axes[0], ylabel=axes[1], title=_label(controller))
        fig.colorbar(image, ax=panels[0].tolist(), label="success rate")
        written.append(_save(fig, sweep.folder / "heatmap.png"))
    return written


def _extent(xs: list[float], ys: list[float]) -> list[float]:
    def edges(levels: list[float]) -> tuple[float, float]:
        half = (levels[-1] - levels[0]) / (2 * (len(levels) - 1)) if len(levels) > 1 else 0.5
        return levels[0] - half, levels[-1] + half

    return [*edges(xs), *edges(ys)]


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _table_md(table: dict) -> str:
    lines = ["| controller | runs | completed | diverged | failed | timeout | success rate | "
             "median error [cm] | mean [cm] | 90th pct [cm] |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for controller, e in table.items():
        cm = [f"{100 * e[k]:.2f}" if k in e else "n/a" for k in ("median", "mean", "p90")]
        lines.append(f"| {_label(controller)} | {e['runs']} | {e['completed']} | "
                     f"{e['diverged']} | {e['failed']} | {e['timeout']} | "
                     f"{100 * e['success_rate']:.1f} % | {' | '.join(cm)} |")
    return "\n".join(lines) + "\n"


def _report_md(sweep: Sweep, table: dict, pairs: list[dict], dimensions: dict,
               basin: dict | None, figures: list[Path]) -> str:
    metric = sweep.error_metric
    text = [f"# Sweep report: {sweep.folder.name}", "",
            f"{len(sweep.rows)} runs; varied: {', '.join(sweep.varied) or 'nothing'}. "
            f"Error metric: `{metric}`. A run succeeds when it completed and its settled "
            f"position error, where known, is below {100 * RECOVERED_M:g} cm.", "",
            _table_md(table)]
    for controller, e in table.items():
        sentence = (f"{_label(controller)}: {e['completed']} of {e['runs']} runs completed "
                    f"({e['diverged']} left the model's domain, {e['failed']} failed, "
                    f"{e['timeout']} timed out); success rate {100 * e['success_rate']:.1f} %")
        if "median" in e:
            sentence += f"; median error {100 * e['median']:.2f} cm"
        text.append(sentence + ".")
    for pair in pairs:
        text += ["", _paired_sentence(pair)]
    for name, per in dimensions.items():
        text += ["", f"Against `{name}`: " + "; ".join(
            _dimension_sentence(controller, points) for controller, points in per.items())
            + "."]
    if basin:
        text += ["", "Recovered share of the grid over " + " x ".join(
            f"`{a}`" for a in next(iter(basin.values()))["axes"]) + ": " + ", ".join(
            f"{_label(c)} {100 * b['recovered_fraction']:.1f} % of {b['points']} points"
            for c, b in basin.items() if b["recovered_fraction"] is not None) + "."]
    text += ["", "Figures: " + ", ".join(f"[{p.name}]({p.name})" for p in figures
                                         if p.suffix == ".png"), ""]
    return "\n".join(text)


def _paired_sentence(pair: dict) -> str:
    first, second = _label(pair["first"]), _label(pair["second"])
    mean, interval = pair["mean_difference"], pair["ci95"]
    direction = "lower" if mean < 0 else "higher"
    sentence = (f"Paired over {pair['pairs']} points (same plant, noise seed and start), "
                f"{first}'s `{pair['metric']}` is on average {100 * abs(mean):.3f} cm {direction} "
                f"than {second}'s ({_interval_text(pair)}); {first} is better at "
                f"{pair['first_better']} points, {second} at {pair['second_better']}.")
    p = pair["wilcoxon_p"]
    if p is None:
        return sentence + " The two are equal at every point."
    verdict = ("the difference is significant at the 5 % level" if p < 0.05
               else "the data do not show a difference at the 5 % level")
    few = (f" (with {pair['pairs']} pairs the signed-rank test cannot go below "
           f"p = {2 / 2 ** pair['pairs']:.3g})" if pair["pairs"] < SIGNED_RANK_PAIRS else "")
    if interval is None:
        return sentence + f" Wilcoxon signed-rank p = {p:.3g}: {verdict}{few}."
    excludes = interval[0] > 0 or interval[1] < 0
    return (sentence + f" Wilcoxon signed-rank p = {p:.3g}: {verdict}{few}; the confidence "
            f"interval {'excludes' if excludes else 'includes'} zero.")


def _interval_text(pair: dict) -> str:
    """The bootstrap interval of first - second, or why there is none."""
    first, second = _label(pair["first"]), _label(pair["second"])
    if pair["ci95"] is None:
        return (f"no confidence interval: a bootstrap of {pair['pairs']} pairs, fewer than "
                f"{BOOTSTRAP_PAIRS}, only reshuffles the few differences seen and gives one "
                "far too narrow")
    low, high = pair["ci95"]
    return f"95 % bootstrap CI of {first} - {second}: [{100 * low:.3f}, {100 * high:.3f}] cm"


def _dimension_sentence(controller: str, points: list[tuple[float, float, float]]) -> str:
    full = [level for level, rate, _ in points if rate == 1.0]
    lowest = min(points, key=lambda p: p[1])
    if len(full) == len(points):
        return (f"{_label(controller)} succeeds at every value ({points[0][0]:g} to "
                f"{points[-1][0]:g})")
    if not full:
        best = max(points, key=lambda p: p[1])
        return (f"{_label(controller)} fails somewhere at every value: at best {best[0]:g} "
                f"({100 * best[1]:.0f} %), at worst {lowest[0]:g} ({100 * lowest[1]:.0f} %)")
    return (f"{_label(controller)} succeeds in every run {_where(points, full)}, "
            f"and least at {lowest[0]:g} ({100 * lowest[1]:.0f} %)")


def _where(points: list[tuple[float, float, float]], full: list[float]) -> str:
    """'at a', 'from a to b' for an unbroken range of the levels, else 'at a, b and c'."""
    levels = [level for level, _, _ in points]
    first = levels.index(full[0])
    if len(full) > 1 and levels[first:first + len(full)] == full:
        return f"from {full[0]:g} to {full[-1]:g}"
    shown = [f"{level:g}" for level in full]
    return "at " + (", ".join(shown[:-1]) + " and " if len(shown) > 1 else "") + shown[-1]
