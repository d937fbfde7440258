"""Section 1: the paper closed loop per controller, in five columns (a)-(e), checked equal
where the algorithm is the same."""

import dataclasses
import gc
import statistics
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

from quadcosim.benchmarks import loops
from quadcosim.benchmarks.common import CONTROLLERS, EQUAL, log, shown
from quadcosim.benchmarks.section import Context, Section
from quadcosim.benchmarks.stats import Summary, max_diff, summary
from quadcosim.orchestrator.engine.master import Master
from quadcosim.orchestrator.engine.schedule import Get, Set
from quadcosim.orchestrator.engine.ssp import read_ssp, write_ssp
from quadcosim.orchestrator.studies.scenarios import Scenario, closed_loop

COLUMNS = {
    "a": "quadcosim: run_system (= `quadcosim run`), Gauss-Seidel; records every output every "
         "10 ms into results.csv (formatted by its writer process, the machine's other core), "
         "tracking metrics, summary.json",
    "b": "floor: raw ctypes (PyDLL handle, ready C arguments, as the master calls) over the "
         "same FMUs, same exchanges and order, preallocated arrays, no recording, no status "
         "checks; run interleaved with (a): at each row (a) records, the floor's own instances "
         "take the 10 steps (a) just took, each column timed without the other's turns",
    "c": "the same blocks in-process, no FMI, no recording",
    "d": "fmpy.ssp.simulate_ssp on the exported .ssp (Jacobi, records every step itself)",
    "e": "libcosimpy on the exported .ssp (Jacobi, last-value observer)",
}
# The floor (b) hard-codes quadcosim's Gauss-Seidel transfer order for the paper loop.
FLOOR_ORDER = [Get("reference", "Real"), Get("plant", "Real"), Get("disturbance", "Real"),
               Set("controller", "Real"), Get("controller", "Real"), Set("plant", "Real")]
# s idle after each libcosim run: the run right after one is slower until libcosim's threads
# wind down (docs/performance.md, "How long it takes").
LIBCOSIM_SETTLE = 2.0


@dataclass
class ColumnFigures:
    """One column's runs of one controller.

    Parameters
    ----------
    us_per_step : Summary
        The whole call (load, instantiate, initialize, simulate, free) per macro step.
    loop_us_per_step, setup_s : Summary or None
        The stepping loop alone per step, and the rest of the call; None where the column
        cannot time its loop apart.
    steps, rows_recorded : int
        Of its first run (0 rows: it records none).
    state : list of float
        The plant state at the stop time, of its first run.
    """

    us_per_step: Summary
    loop_us_per_step: Summary | None
    setup_s: Summary | None
    steps: int
    rows_recorded: int
    state: list[float]


@dataclass
class LoopChecks:
    """Max abs differences of the plant state at the stop time; the Jacobi ones are filled in
    once section 4 has run quadcosim's Jacobi reference."""

    a_vs_b: float
    a_vs_c: float
    a_repeatable: float
    d_repeatable: float
    e_repeatable: float
    d_vs_jacobi: float | None = None
    e_vs_jacobi: float | None = None


@dataclass
class ControllerLoop:
    """Section 1 for one controller: the columns, their ratios, the checks, the real-time
    factors of (a) (at the run's stop time, and projected for 100 s)."""

    columns: dict[str, ColumnFigures]
    ratios: dict[str, Summary]
    ratios_of_medians: dict[str, float]
    checks: LoopChecks
    real_time_factor: float
    real_time_factor_100s_projected: float
    jacobi_state: list[float] | None = None


@dataclass
class SspFile:
    """The SSP file (d) and (e) ran, and why that one."""

    path: str
    note: str


@dataclass
class ClosedLoop:
    """Section 1: per controller, and the SSP files used."""

    controllers: dict[str, ControllerLoop]
    ssp: dict[str, SspFile]


def run(context: Context) -> ClosedLoop:
    """Every column of both controllers, repetitions taking turns column by column.

    Parameters
    ----------
    context : Context
        The run's settings, scenario and FMUs.

    Returns
    -------
    ClosedLoop

    Raises
    ------
    RuntimeError
        quadcosim's Gauss-Seidel order is no longer the one the floor has written out, or a
        column's run failed.
    """
    s, scenario, fmu_dir = context.settings, context.scenario, context.fmu_dir
    systems = {c: closed_loop(scenario, fmu_dir, c).with_experiment(stop=s.stop)
               for c in CONTROLLERS}
    local = dataclasses.replace(scenario, experiment=systems["idapbc"].experiment)
    order = Master(systems["idapbc"]).order
    if order != FLOOR_ORDER:
        raise RuntimeError(f"quadcosim's Gauss-Seidel order changed to {order}; update the "
                           "floor loop (benchmarks/loops.py FloorLoop.advance) to match")
    ssps = {c: paper_ssp(scenario, fmu_dir, fmu_dir, c, context.scratch) for c in CONTROLLERS}
    runs = {c: {k: [] for k in COLUMNS} for c in CONTROLLERS}
    turn_ratios = {c: [] for c in CONTROLLERS}  # per repetition: a/b of each 10 ms turn

    def interleaved(c: str) -> tuple[loops.Run, loops.Run]:
        both = loops.run_interleaved(systems[c])
        turn_ratios[c].append(statistics.median(both.ratios))
        return both.a, both.floors[0]

    runners = {
        "ab": interleaved,
        "c": lambda c: (loops.run_in_process(local, c),),
        "d": lambda c: (loops.run_fmpy_ssp(ssps[c][0], systems[c]),),
        "e": lambda c: (loops.run_libcosim(ssps[c][0], systems[c]),),
    }
    for c in CONTROLLERS:
        # Untimed: the first instance of an FMU in this process imports its modules, and the
        # floor, opened first, would pay for that in the first repetition.
        loops.run_interleaved(systems[c].with_experiment(stop=0.05))
    for rep in range(max(s.reps, s.peer_reps)):
        for c in CONTROLLERS:
            for ks, column_run in runners.items():
                if rep >= (s.peer_reps if ks in "de" else s.reps):
                    continue
                gc.collect()  # every run starts from a collected heap
                for k, r in zip(ks, column_run(c)):
                    runs[c][k].append(r)
                    loop = f", loop {r.loop_us:7.1f}" if r.loop else ""
                    log(f"  rep {rep + 1} {c:12s} ({k}) {r.total / r.steps * 1e6:7.1f} us/step"
                        f"{loop}  [{r.total:5.2f} s]")
                if ks == "e":
                    # (a) of the next controller would otherwise pay for libcosim's wind-down
                    time.sleep(LIBCOSIM_SETTLE)
    out = {}
    for c in CONTROLLERS:
        out[c] = controller_figures(runs[c], turn_ratios[c], systems[c].experiment.step, s.stop)
        checks = out[c].checks
        if checks.a_vs_b > EQUAL or checks.a_vs_c > EQUAL:
            log(f"  WARNING {c}: (a), (b), (c) did not compute the same run: "
                f"{dataclasses.asdict(checks)} (are the FMUs built from the current sources? "
                "make fmus)")
    return ClosedLoop(out, {c: SspFile(shown(p), note) for c, (p, note) in ssps.items()})


def controller_figures(runs: dict[str, list[loops.Run]], turn_ratios: list[float], step: float,
                       stop: float) -> ControllerLoop:
    """One controller's figures.

    Parameters
    ----------
    runs : dict
        Column (a)-(e) -> its runs, repetitions in order.
    turn_ratios : list of float
        Per repetition, the median a/b of its 10 ms turns.
    step, stop : float
        The communication step and the stop time [s].

    Returns
    -------
    ControllerLoop
    """
    res = {k: column_figures(rs) for k, rs in runs.items()}
    med = {k: res[k].us_per_step.median for k in res}
    loop_med = {k: res[k].loop_us_per_step.median for k in "abc"}

    def paired(x: str, y: str, loop: bool = False) -> Summary:
        """x/y of the runs of the same repetition, over repetitions: the VM's speed drifts
        between repetitions, much less within one ((a) and (b) take turns within a run)."""
        pairs = zip(runs[x], runs[y])  # zip stops at the shorter (d, e)
        return summary([(p.loop if loop else p.total) / p.steps
                        / ((q.loop if loop else q.total) / q.steps) for p, q in pairs])

    a_states = [r.state for r in runs["a"]]
    return ControllerLoop(
        columns=res,
        ratios={"a/b": paired("a", "b"), "a/c": paired("a", "c"),
                "d/a": paired("d", "a"), "e/a": paired("e", "a"),
                "a/b loop": paired("a", "b", True), "a/c loop": paired("a", "c", True),
                "a/b per turn": summary(turn_ratios)},
        ratios_of_medians={"a/b": med["a"] / med["b"], "a/c": med["a"] / med["c"],
                           "d/a": med["d"] / med["a"], "e/a": med["e"] / med["a"],
                           "a/b loop": loop_med["a"] / loop_med["b"],
                           "a/c loop": loop_med["a"] / loop_med["c"]},
        checks=LoopChecks(
            a_vs_b=max(max_diff(s, r.state) for s in a_states for r in runs["b"]),
            a_vs_c=max(max_diff(s, r.state) for s in a_states for r in runs["c"]),
            a_repeatable=max(max_diff(a_states[0], s) for s in a_states),
            d_repeatable=max(max_diff(runs["d"][0].state, r.state) for r in runs["d"]),
            e_repeatable=max(max_diff(runs["e"][0].state, r.state) for r in runs["e"])),
        real_time_factor=stop / (med["a"] * 1e-6 * res["a"].steps),
        real_time_factor_100s_projected=100.0 / (
            res["a"].setup_s.median + 100.0 / step * loop_med["a"] * 1e-6),
    )


def column_figures(rs: list[loops.Run]) -> ColumnFigures:
    """One column's runs: us per step, of the loop alone and of the setup where the column
    times its loop apart, and its first run's size and end state.

    Parameters
    ----------
    rs : list of loops.Run
        At least one.

    Returns
    -------
    ColumnFigures
    """
    timed_loop = all(r.loop is not None for r in rs)
    return ColumnFigures(
        us_per_step=summary([r.total / r.steps * 1e6 for r in rs]),
        loop_us_per_step=summary([r.loop_us for r in rs]) if timed_loop else None,
        setup_s=summary([r.total - r.loop for r in rs]) if timed_loop else None,
        steps=rs[0].steps, rows_recorded=rs[0].rows, state=rs[0].state)


def paper_ssp(scenario: Scenario, fmu_dir: Path, ssp_dir: Path, controller: str,
              scratch: Path) -> tuple[Path, str]:
    """fmus/paper_<controller>.ssp (`make ssp`) if it holds the same FMUs (byte for byte) and
    the same system as the scenario; else the same system exported afresh into `scratch`.

    Returns
    -------
    tuple of (Path, str)
        The SSP file to run, and a note saying which and why.
    """
    system = closed_loop(scenario, fmu_dir, controller)
    path = ssp_dir / f"paper_{controller}.ssp"
    problem = None
    if not path.exists():
        problem = "missing"
    else:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            for comp in system.components:
                entry = f"resources/{Path(comp.fmu).name}"
                if entry not in names or archive.read(entry) != Path(comp.fmu).read_bytes():
                    problem = f"its {Path(comp.fmu).name} differs from {shown(comp.fmu)}"
                    break
        if problem is None:
            theirs = read_ssp(path)
            same = (theirs.connections == system.connections and
                    {c.name: c.parameters for c in theirs.components}
                    == {c.name: c.parameters for c in system.components})
            problem = None if same else "its connections or parameters differ from the scenario"
    if problem is None:
        return path, f"{shown(path)} (make ssp): same FMUs and parameters as the scenario"
    fresh = write_ssp(system, scratch / path.name)
    return fresh, f"{shown(path)}: {problem}; exported afresh to a temporary file"


SECTION = Section("closed_loop", lambda s: f"1. closed loop, {s.stop:g} s at 1 ms", run)
