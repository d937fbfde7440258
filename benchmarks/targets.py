"""Every target the benchmark judges (issue 7's, and the informational contrasts), in one
place: each with its name, its bound and why it is there, in the order of the report's table.

A label may name {bound} and, from section 3, {stops}, {segment} and {vehicles}."""

import operator
from collections.abc import Callable
from dataclasses import dataclass

from quadcosim.benchmarks.blocks import PLANT_STEP, QUIET_PLANT_STEP
from quadcosim.benchmarks.common import CONTROLLERS, EQUAL
from quadcosim.benchmarks.results import Results, Verdict
from quadcosim.benchmarks.sections.sweep import Sweep

RELATIONS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt}
IDA_PBC_US, PLANT_STEP_US = 15.0, 12.0  # issue 7's absolute in-process targets


@dataclass(frozen=True)
class Target:
    """A bound on one figure of a run.

    Parameters
    ----------
    name : str
        Its name (results.json's verdicts carry it).
    label : str
        The row's text in the targets table.
    relation : str
        '<=', '>=' or '<': value relation bound passes.
    bound : float
        In `unit`.
    unit : str
        Of the value ('' for a plain number).
    reason : str
        Why it is a target.
    value : callable
        Results -> the figure, None when its runs were left out.
    informational : bool
        Shown, not counted (a contrast, or a target of this machine only).
    not_run : str or None
        The row's text when the value is None; None: no row then.
    """

    name: str
    label: str
    relation: str
    bound: float
    unit: str
    reason: str
    value: Callable[[Results], float | None]
    informational: bool = False
    not_run: str | None = None

    @property
    def limit(self) -> str:
        """The bound as the table shows it, e.g. '<= 1.15'."""
        return f"{self.relation} {self.bound:g}"

    def judge(self, results: Results) -> Verdict | None:
        """This target on `results`.

        Parameters
        ----------
        results : Results
            A run with every section.

        Returns
        -------
        Verdict or None
            None when its runs were left out and it has no not-run row.
        """
        value = self.value(results)
        if value is None:
            if self.not_run is None:
                return None
            return Verdict(self.name, self.not_run, None, self.limit, self.unit, False, True,
                           self.reason)
        label = self.label.format(bound=self.bound, **label_fields(results))
        return Verdict(self.name, label, value, self.limit, self.unit,
                       bool(RELATIONS[self.relation](value, self.bound)), self.informational,
                       self.reason)


def label_fields(results: Results) -> dict[str, str]:
    """The growth points a label may name."""
    growth = results.growth
    if growth is None:
        return {}
    return {"stops": "/".join(f"{stop:g}" for stop in growth.stop_time.rows),
            "segment": f"{growth.stop_time.segment_s:g}",
            "vehicles": "/".join(str(n) for n in growth.vehicles.rows)}


def same_run(c: str) -> Target:
    """(a), (b) and (c) of controller c end in the same state."""
    def worst(r: Results) -> float:
        checks = r.closed_loop.controllers[c].checks
        return max(checks.a_vs_b, checks.a_vs_c)

    return Target(f"{c}_same_run", f"{c}: same run in a, b, c (plant state at the stop time, "
                  "max abs difference)", "<=", EQUAL, "",
                  "quadcosim, the floor and the in-process blocks compute the same algorithm: "
                  "a column that did less work, or other work, would show here", worst)


def libcosim_same(c: str) -> Target:
    """(e) of controller c ends in the state of quadcosim's Jacobi run."""
    return Target(f"{c}_libcosim_same", f"{c}: libcosim (e) ran the same system as "
                  "quadcosim's Jacobi (plant state at the stop time)", "<=", EQUAL, "",
                  "(e) must run the exported system, parameters and all, for e/a to compare "
                  "like with like",
                  lambda r: r.closed_loop.controllers[c].checks.e_vs_jacobi)


def ratio(c: str, which: str) -> Callable[[Results], float]:
    """One of section 1's paired ratios of controller c, median over repetitions."""
    def value(r: Results) -> float:
        return r.closed_loop.controllers[c].ratios[which].median
    return value


def over_floor(c: str) -> Target:
    """quadcosim over the floor, controller c."""
    return Target(f"{c}_a_over_b", f"{c}: a <= {{bound:g}} b (whole run per step, (a) and (b) "
                  "interleaved; median over repetitions)", "<=", 1.15, "",
                  "issue 7: quadcosim adds at most 15 % to the floor, a minimal raw-ctypes "
                  "loop over the same FMUs", ratio(c, "a/b"))


def fmpy_slower(c: str) -> Target:
    """fmpy.ssp over quadcosim, controller c."""
    return Target(f"{c}_fmpy_over_a", f"{c}: d/a >= {{bound:g}} (fmpy.ssp {{bound:g}}x slower)",
                  ">=", 3, "", "issue 7: at least 3x faster than fmpy.ssp on the same system",
                  ratio(c, "d/a"))


def libcosim_slower(c: str) -> Target:
    """libcosimpy over quadcosim, controller c."""
    return Target(f"{c}_libcosim_over_a",
                  f"{c}: e/a >= {{bound:g}} (libcosim {{bound:g}}x slower)", ">=", 3, "",
                  "issue 7: at least 3x faster than libcosimpy on the same system",
                  ratio(c, "e/a"))


def real_time(c: str, bound: float) -> Target:
    """quadcosim's real-time factor for controller c (informational)."""
    return Target(f"{c}_real_time", f"{c}: real-time factor, 100 s at 1 kHz (projected from "
                  "section 1)", ">=", bound, "x",
                  "issue 7, informational on this machine: the paper's 100 s at 1 kHz 15x "
                  "faster than real time with IDA-PBC, 25x with backstepping",
                  lambda r: r.closed_loop.controllers[c].real_time_factor_100s_projected,
                  informational=True)


def in_process(key: str) -> Callable[[Results], float]:
    """A block method's median us per call in-process (section 2)."""
    def value(r: Results) -> float:
        return r.blocks.in_process[key].median
    return value


def stream_peak_mb(r: Results) -> float | None:
    """Peak RSS of the 1000 s streaming run, its process and its CSV writer together."""
    run = r.memory.runs.get("stream_1000")
    return None if run is None else (run.peak_rss_run_kb + run.writer_peak_rss_kb) / 1024


def stream_growth_percent(r: Results) -> float | None:
    """Growth of that peak from the 100 s run to the 1000 s one, in %."""
    runs = r.memory.runs
    if "stream_1000" not in runs:
        return None
    both = {k: runs[k].peak_rss_run_kb + runs[k].writer_peak_rss_kb
            for k in ("stream_100", "stream_1000")}
    return (both["stream_1000"] / both["stream_100"] - 1) * 100


def in_memory_peak_mb(r: Results) -> float | None:
    """Peak RSS of the 1000 s run with the in-memory recorder."""
    run = r.memory.runs.get("memory_1000")
    return None if run is None else run.peak_rss_run_kb / 1024


def sweep_figure(figure: Callable[[Sweep], float]) -> Callable[[Results], float | None]:
    """A figure of the sweep section, None when the run has none (an older record)."""
    def value(r: Results) -> float | None:
        return None if r.sweep is None else figure(r.sweep)
    return value


LINEAR = "issue 7: the cost grows linearly within 10 %"
TARGETS: tuple[Target, ...] = (
    *(t for c in CONTROLLERS for t in (same_run(c), libcosim_same(c))),
    *(t for c in CONTROLLERS for t in (over_floor(c), fmpy_slower(c), libcosim_slower(c))),
    real_time("idapbc", 15), real_time("backstepping", 25),
    Target("ida_pbc_us", "IDA-PBC evaluation in-process", "<=", IDA_PBC_US, "us",
           "issue 7: IDA-PBC control evaluation <= 15 us in-process",
           in_process("idapbc.command")),
    Target("plant_step_us", "plant doStep (RK4, 1 substep) in-process, noise on (the paper "
           "scenario)", "<=", PLANT_STEP_US, "us",
           "issue 7: plant doStep (RK4, 1 sub-step) <= 12 us in-process", in_process(PLANT_STEP)),
    Target("quiet_plant_step_us", "contrast: the same, noise off", "<=", PLANT_STEP_US, "us",
           "how much of the plant's step the noise takes", in_process(QUIET_PLANT_STEP),
           informational=True),
    Target("growth_same_run", "growth runs: quadcosim and the floors beside it ran the same "
           "loop (plant state at the stop time, max abs difference)", "<=", EQUAL, "",
           "the growth verdicts compare quadcosim with floors doing the same work",
           lambda r: max(r.growth.stop_time.a_vs_floor_state,
                         r.growth.vehicles.a_vs_floor_state)),
    Target("growth_stop_time", "growth with stop time {stops} s: quadcosim's whole stepping "
           "time over a floor renewed every {segment} s beside it (a/b), the larger spread "
           "(max/min - 1) across stop times and across the longest run's segments", "<=", 10,
           "%", LINEAR + " in the stop time", lambda r: r.growth.stop_time.growth * 100),
    Target("growth_stop_time_us", "contrast: steady us per step, spread across stop times "
           "(the VM's pace flips included)", "<=", 10, "%",
           "what the same verdict in microseconds would say, the machine's pace included",
           lambda r: r.growth.stop_time.us_spread * 100, informational=True),
    Target("growth_vehicles", "growth with vehicles {vehicles}: quadcosim's whole stepping "
           "time over one of the n one-vehicle floors beside it, median = a + b FMUs (largest "
           "residual)", "<=", 10, "%", LINEAR + " in the number of FMUs",
           lambda r: r.growth.vehicles.fit_medians.max_relative_residual * 100),
    Target("growth_vehicles_us", "contrast: the fit in us per step, per repetition (the VM's "
           "pace flips included)", "<=", 10, "%",
           "what the same verdict in microseconds would say, the machine's pace included",
           lambda r: r.growth.vehicles.fit_us_vs_fmus.max_relative_residual.median * 100,
           informational=True),
    Target("peak_rss_mb", "peak RSS of the 1000 s run (streaming): the run's process + its "
           "CSV writer's", "<", 200, "MB", "issue 7: peak RSS of the 1000 s run below 200 MB",
           stream_peak_mb, not_run="peak RSS of the 1000 s run (streaming): not run (--long)"),
    Target("peak_rss_growth", "peak RSS growth 100 s -> 1000 s (streaming, the run's process + "
           "its CSV writer's)", "<=", 10, "%",
           "issue 7: streaming must not grow with the run length", stream_growth_percent),
    Target("in_memory_peak_rss_mb", "contrast: peak RSS of the 1000 s run, in-memory recorder",
           "<", 200, "MB", "what keeping every row in memory costs instead",
           in_memory_peak_mb, informational=True),
    Target("sweep_efficiency", "sweep: speed-up of 2 workers over 1, over 2 (start-up "
           "included)", ">=", 0.9, "", "issue 26: 2 workers on this 2-core machine reach >= "
           "1.8x the throughput of 1", sweep_figure(lambda w: w.efficiency_2_workers)),
    Target("sweep_over_pool", "sweep: throughput with the cluster up over a bare "
           "ProcessPoolExecutor of 2 doing the same runs", ">=", 0.95, "",
           "issue 26: the sweep within 5 % of a bare process pool",
           sweep_figure(lambda w: w.sweep_over_pool)),
    Target("sweep_over_pool_with_start_up", "contrast: the same, the cluster's start-up and "
           "close included", ">=", 0.95, "", "the cluster's start-up is paid once per sweep",
           sweep_figure(lambda w: w.sweep_over_pool_with_start_up), informational=True),
    Target("sweep_overhead", "sweep: one worker's wall time for the runs, the cluster up, over "
           "the same runs in one plain process, minus 1", "<=", 5, "%",
           "issue 26: scheduling and set-up <= 5 % of a 20 s paper run's own time",
           sweep_figure(lambda w: w.overhead_per_run * 100)),
    Target("sweep_rss_growth_mb", "sweep: a worker's RSS growth over the second half of its "
           "runs", "<=", 1, "MB", "issue 26: a worker's RSS flat over 500 runs",
           sweep_figure(lambda w: w.rss_growth_mb)),
    Target("sweep_over_run_loop", "contrast: sweep throughput over a loop of `quadcosim run` "
           "subprocesses", ">=", 1, "", "issue 26: far ahead of a loop of quadcosim run",
           sweep_figure(lambda w: w.sweep_over_run_loop), informational=True),
)


def judge(results: Results) -> list[Verdict]:
    """Every target on `results`, in table order.

    Parameters
    ----------
    results : Results
        A run with every section.

    Returns
    -------
    list of Verdict
    """
    return [v for v in (t.judge(results) for t in TARGETS) if v is not None]
