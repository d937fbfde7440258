"""Section 3: the cost against the stop time and against the number of vehicles in one
system (IDA-PBC), each run against floors taking turns beside it."""

import gc
import statistics
from dataclasses import dataclass
from pathlib import Path

from quadcosim.benchmarks import loops
from quadcosim.benchmarks.common import log
from quadcosim.benchmarks.section import Context, Section
from quadcosim.benchmarks.stats import (
    AffineFit,
    FitSummary,
    Summary,
    affine_fit,
    fit_summary,
    max_diff,
    spread,
    summary,
)
from quadcosim.orchestrator.engine.ssp import read_ssp, write_ssp
from quadcosim.orchestrator.engine.system import Component, Connection, Endpoint, System
from quadcosim.orchestrator.studies.scenarios import closed_loop

STOPS, QUICK_STOPS = [10.0, 20.0, 40.0], [1.0, 2.0, 4.0]  # s simulated (issue 7's, --quick's)
VEHICLES = [1, 2, 4, 8]  # paper loops in one system


@dataclass
class GrowthRow:
    """One growth point over its repetitions: (a)'s wall time, (a)'s and the floors' median
    turn per step, (a) over the floors (whole and steady, see over_floor), (a)'s setup."""

    wall_s: Summary
    steady_us_per_step: Summary
    floor_us_per_step: Summary
    a_over_b_whole: Summary
    a_over_b_steady: Summary
    setup_s: Summary


@dataclass
class StopRow(GrowthRow):
    """A stop time, with (a) over the floor in each segment (a floor's life) of the run."""

    a_over_b_whole_per_segment: list[Summary]
    a_over_b_steady_per_segment: list[Summary]


@dataclass
class VehicleRow(GrowthRow):
    """A vehicle count, with its number of FMUs."""

    fmus: int


@dataclass
class Spreads:
    """max/min - 1 of the median a/b across the stop times and across the longest run's
    segments."""

    stop_times: float
    segments: float


@dataclass
class StopTimeGrowth:
    """Against the stop time.

    Parameters
    ----------
    rows : dict
        Stop time [s] -> its row.
    segment_s : float
        The floor's life (the shortest stop time) [s].
    a_vs_floor_state : float
        Max abs difference of the plant states at the stop time, (a) against its floor.
    fmu_state_growth : float
        Largest growth of the floor's serialized FMU state from a run's first renewal.
    fit_wall_s_vs_stop_s : FitSummary
        wall = a + b T per repetition (no verdict: its free intercept can absorb a growth).
    spreads : dict
        'whole' and 'steady' -> Spreads.
    growth : float
        The verdict: the larger whole spread.
    us_spread : float
        Spread of (a)'s steady us per step across stop times (the machine's pace included).
    """

    rows: dict[float, StopRow]
    segment_s: float
    a_vs_floor_state: float
    fmu_state_growth: float
    fit_wall_s_vs_stop_s: FitSummary
    spreads: dict[str, Spreads]
    growth: float
    us_spread: float


@dataclass
class VehicleGrowth:
    """Against the number of vehicles.

    Parameters
    ----------
    stop_s : float
        Each run's horizon [s].
    rows : dict
        Vehicle count -> its row.
    a_vs_floor_state : float
        Max abs difference of the plant states at the stop time, (a) against its first floor.
    fit_medians, fit_steady_medians : AffineFit
        a/b = a + b FMUs fitted to the median whole (the verdict) and steady costs.
    fit_a_over_b_vs_fmus, fit_us_vs_fmus : FitSummary
        The same per repetition, in floors and in us per step.
    per_fmu_spread : float
        Spread of the median whole cost per FMU.
    """

    stop_s: float
    rows: dict[int, VehicleRow]
    a_vs_floor_state: float
    fit_medians: AffineFit
    fit_steady_medians: AffineFit
    fit_a_over_b_vs_fmus: FitSummary
    fit_us_vs_fmus: FitSummary
    per_fmu_spread: float


@dataclass
class Growth:
    """Section 3."""

    stop_time: StopTimeGrowth
    vehicles: VehicleGrowth


def run(context: Context) -> Growth:
    """Both growths with the IDA-PBC loop.

    Parameters
    ----------
    context : Context
        The run's settings (quick, vehicle_stop, growth_reps, stop_growth_reps), scenario and
        FMUs; the SSP files of the fleets go to its scratch folder.

    Returns
    -------
    Growth
    """
    s = context.settings
    base = closed_loop(context.scenario, context.fmu_dir, "idapbc")
    return Growth(stop_time_growth(base, QUICK_STOPS if s.quick else STOPS, s.stop_growth_reps),
                  vehicle_growth(base, VEHICLES, s.vehicle_stop, s.growth_reps,
                                 context.scratch))


def vehicles_system(base: System, n: int) -> System:
    """n copies of the paper loop in one system (each its own reference, controller, plant and
    disturbance; copy i > 1 has its components renamed <name>_<i>)."""
    def name(component: str, i: int) -> str:
        return component if i == 1 else f"{component}_{i}"

    components, connections = [], []
    for i in range(1, n + 1):
        components += [Component(name(c.name, i), c.fmu, dict(c.parameters))
                       for c in base.components]
        connections += [Connection(Endpoint(name(c.source.component, i), c.source.variable),
                                   Endpoint(name(c.target.component, i), c.target.variable))
                        for c in base.connections]
    return System(components, connections, base.experiment, name=f"{base.name}_x{n}")


def over_floor(run: loops.Interleaved, lo: int = 0, hi: int | None = None
               ) -> tuple[float, float]:
    """(a)'s cost over its floors' in turns lo .. hi - 1 of an interleaved run.

    Parameters
    ----------
    run : loops.Interleaved
        The run.
    lo, hi : int
        The turns (default all).

    Returns
    -------
    tuple of (float, float)
        (whole, steady): all of (a)'s stepping time over all of the floors' mean time (rare
        costs included: a collection, a results.csv send; setup left out), and the median over
        the turns of the same ratio. The turns alternate every few ms of wall time, so both
        see the machine at the same pace.
    """
    n = len(run.turns)
    a = run.a_gaps[lo:hi]
    b = [sum(t) / n for t in zip(*(turns[lo:hi] for turns in run.turns))]
    return sum(a) / sum(b), statistics.median(x / y for x, y in zip(a, b))


def beside_row(runs: list[tuple[loops.Interleaved, tuple[float, float]]]) -> dict:
    """The GrowthRow fields over the repetitions of one growth point, each run with its
    over_floor."""
    return {"wall_s": summary([r.a.total for r, _ in runs]),
            "steady_us_per_step": summary([r.a.steady * 1e6 for r, _ in runs]),
            "floor_us_per_step": summary([statistics.mean(f.steady for f in r.floors) * 1e6
                                          for r, _ in runs]),
            "a_over_b_whole": summary([cost[0] for _, cost in runs]),
            "a_over_b_steady": summary([cost[1] for _, cost in runs]),
            "setup_s": summary([r.a.total - r.a.loop for r, _ in runs])}


def floor_state_check(run: loops.Interleaved) -> float:
    """Max abs difference of the plant state at the stop time, (a)'s against its first
    floor's: both ran the same loop (a renewed floor goes on with its old state)."""
    return max_diff(run.a.state, run.floors[0].state)


def stop_time_growth(base: System, stops: list[float], reps: int) -> StopTimeGrowth:
    """The cost against the stop time.

    Each repetition runs every stop time, ascending, then descending in the next. Each run is
    quadcosim's run_system with the floor taking turns beside it (loops.run_interleaved), the
    floor renewed every shortest stop time (`life`), its new instances given the old ones'
    state: a reference that is never older than that, does the same work on the same
    trajectory, sees the machine at the same pace and cannot grow with the run. A run's cost
    is (a)'s stepping time over the floor's, whole (all of it) and steady (median over the
    10 ms turns); a cost that rose along a run, in the master, its recording or the FMU
    instances, would raise it in the later segments (each `life` long) and in the longer runs.
    One that rose with the FMUs' state would not (the floor carries it): the serialized state's
    size at each renewal is reported instead. Verdict: the larger of the spread across stop
    times of the median whole cost and the spread across the longest run's segments.

    Parameters
    ----------
    base : System
        The paper loop.
    stops : list of float
        Stop times [s], ascending, each a whole number of the shortest.
    reps : int
        Repetitions.

    Returns
    -------
    StopTimeGrowth
    """
    life = min(stops)
    life_steps = round(life / base.experiment.step)
    per_segment = life_steps // round(0.01 / base.experiment.step)  # turns (a row per 10 ms)
    per_stop = {s: [] for s in stops}
    checks, state_growth = [], []
    for rep in range(reps):
        for s in stops if rep % 2 == 0 else stops[::-1]:
            gc.collect()
            run = loops.run_interleaved(base.with_experiment(stop=s), life=life_steps)
            checks.append(floor_state_check(run))
            if run.state_bytes:
                state_growth.append(max(run.state_bytes) / run.state_bytes[0] - 1.0)
            segments = [over_floor(run, i, i + per_segment)
                        for i in range(0, len(run.a_gaps), per_segment)]
            per_stop[s].append((run, over_floor(run), segments))
            log(f"  rep {rep + 1} stop {s:5.0f} s: {run.a.total:6.2f} s, steady "
                f"{run.a.steady * 1e6:6.1f} us/step, a/b whole {per_stop[s][-1][1][0]:.3f}, "
                f"per {life:g} s: {' '.join(f'{w:.3f}' for w, _ in segments)}")

    def row(runs: list) -> StopRow:
        per_segment = [[summary([x[i] for x in costs])
                        for costs in zip(*(segments for _, _, segments in runs))]
                       for i in range(2)]
        return StopRow(**beside_row([(r, cost) for r, cost, _ in runs]),
                       a_over_b_whole_per_segment=per_segment[0],
                       a_over_b_steady_per_segment=per_segment[1])

    rows = {s: row(runs) for s, runs in per_stop.items()}

    def spreads(kind: str) -> Spreads:
        return Spreads(
            spread([getattr(v, f"a_over_b_{kind}").median for v in rows.values()]),
            spread([x.median for x in getattr(rows[max(stops)],
                                              f"a_over_b_{kind}_per_segment")]))

    fits = [affine_fit(stops, [per_stop[s][rep][0].a.total for s in stops])
            for rep in range(reps)]
    whole = spreads("whole")
    return StopTimeGrowth(
        rows=rows, segment_s=life, a_vs_floor_state=max(checks),
        fmu_state_growth=max(state_growth, default=0.0), fit_wall_s_vs_stop_s=fit_summary(fits),
        spreads={"whole": whole, "steady": spreads("steady")},
        growth=max(whole.stop_times, whole.segments),
        us_spread=spread([v.steady_us_per_step.median for v in rows.values()]))


def vehicle_growth(base: System, vehicles: list[int], stop: float, reps: int,
                   scratch: Path) -> VehicleGrowth:
    """The cost against the number of vehicles.

    Each repetition runs every vehicle count, ascending, then descending in the next. Each
    run is quadcosim's run_system of n vehicles with n floors of one vehicle (the paper loop,
    each its own instances) taking turns beside it (loops.run_interleaved): a reference that
    does the same work as the n vehicles by n independent loops, at the same pace and with as
    much else in the caches. A run's cost is (a)'s time over one floor's (the floors' mean),
    in one-vehicle floors per step, whole and steady (see over_floor). Verdict: the largest
    residual of the fit cost = a + b FMUs to the median whole costs (the fits per repetition
    are kept too, and the same in us per step, which the machine's pace moves). The systems of
    n vehicles are written as SSP files and read back, as the issue has them.

    Parameters
    ----------
    base : System
        The paper loop.
    vehicles : list of int
        Vehicle counts, ascending.
    stop : float
        Each run's horizon [s].
    reps : int
        Repetitions.
    scratch : Path
        Where the SSP files go.

    Returns
    -------
    VehicleGrowth
    """
    one = base.with_experiment(stop=stop)
    fleets = {n: read_ssp(write_ssp(vehicles_system(one, n),
                                    scratch / f"paper_idapbc_x{n}.ssp")) for n in vehicles}
    per_n = {n: [] for n in vehicles}
    fmus = [4 * n for n in vehicles]
    checks = []
    for rep in range(reps):
        for n in vehicles if rep % 2 == 0 else vehicles[::-1]:
            gc.collect()
            run = loops.run_interleaved(fleets[n], floors=(True,) * n, floor_system=one)
            checks.append(floor_state_check(run))
            per_n[n].append((run, over_floor(run)))
            log(f"  rep {rep + 1} {n} vehicle(s) ({4 * n} FMUs): steady "
                f"{run.a.steady * 1e6:7.1f} us/step, over one floor {per_n[n][-1][1][0]:.3f} "
                f"whole, {per_n[n][-1][1][1]:.3f} steady, setup {run.a.total - run.a.loop:5.2f} s")

    rows = {n: VehicleRow(**beside_row(per_n[n]), fmus=f) for n, f in zip(vehicles, fmus)}
    medians = [v.a_over_b_whole.median for v in rows.values()]

    def fits(cost) -> FitSummary:
        return fit_summary([affine_fit(fmus, [cost(per_n[n][rep]) for n in vehicles])
                            for rep in range(reps)])

    return VehicleGrowth(
        stop_s=stop, rows=rows, a_vs_floor_state=max(checks),
        fit_medians=affine_fit(fmus, medians),
        fit_steady_medians=affine_fit(fmus, [v.a_over_b_steady.median for v in rows.values()]),
        fit_a_over_b_vs_fmus=fits(lambda run: run[1][0]),
        fit_us_vs_fmus=fits(lambda run: run[0].a.steady * 1e6),
        per_fmu_spread=spread([c / f for c, f in zip(medians, fmus)]))


SECTION = Section("growth", lambda s: "3. growth", run)
