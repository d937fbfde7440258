"""The performance benchmark of issue 7: quadcosim against its floor and its peers, in one run.

    make bench                       # = .venv/bin/python benchmarks/bench.py (after fmus, ssp)
    python benchmarks/bench.py --long yes         # always the two 1000 s memory runs
    python benchmarks/bench.py --long no          # never (default auto: only if they fit)
    python benchmarks/bench.py --reps 7 --peer-reps 3

Sections (every figure a median over repetitions, with min and max):
 1. the paper closed loop (4 FMUs, 1 ms, 20 s) per controller, by (a) quadcosim's run_system,
    (b) a raw-ctypes floor loop over the same FMUs (taking turns with (a) in one run, every
    10 ms of simulated time, so that both see the machine at the same pace), (c) the same blocks
    in-process, (d) fmpy.ssp and (e) libcosim on the exported SSP; outputs checked equal where
    the algorithm is the same;
 2. per block, in-process and through FMI;
 3. growth with the stop time and with the number of vehicles in one system;
 4. peak memory of 100 s and 1000 s runs (streaming and in-memory), each in its own process;
plus a cProfile of (a). Writes benchmarks/results.json and benchmarks/results.md; a run that
fails or is interrupted keeps the sections before it in benchmarks/results.partial.json.
"""

import argparse
import dataclasses
import datetime
import gc
import hashlib
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
import zipfile
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


def shown(path: Path) -> str:
    """A path as the results files show it: relative to the repository (no machine paths)."""
    path = Path(path).resolve()
    return str(path.relative_to(REPO)) if path.is_relative_to(REPO) else path.name


sys.path.insert(0, str(REPO))

import blocks  # noqa: E402
import loops  # noqa: E402

from quadcosim.orchestrator.engine.master import Master  # noqa: E402
from quadcosim.orchestrator.engine.schedule import Get, Set  # noqa: E402
from quadcosim.orchestrator.engine.ssp import read_ssp, write_ssp  # noqa: E402
from quadcosim.orchestrator.engine.system import (  # noqa: E402
    Component,
    Connection,
    Endpoint,
    Experiment,
    System,
)
from quadcosim.orchestrator.studies.scenarios import (  # noqa: E402
    Scenario,
    ScenarioError,
    closed_loop,
    load_scenario,
)

CONTROLLERS = ("idapbc", "backstepping")
IDA_PBC_US, PLANT_STEP_US = 15.0, 12.0  # issue 7's absolute in-process targets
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
EQUAL = 1e-9  # a, b, c end states must agree to this
LIBCOSIM_SETTLE = 2.0  # s idle after each libcosim run, before the next timed run
COUNTS = ("reps", "peer_reps", "block_reps", "block_steps", "growth_reps", "stop_growth_reps")
HORIZONS = ("stop", "breakdown_stop", "vehicle_stop", "profile_stop")  # simulated seconds
PARTIAL_RESULTS = "results.partial.json"  # what a failed or interrupted run measured
PLANT_STEP = blocks.PLANT_STEP


def summary(values: list[float]) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values),
            "n": len(values)}


def fmt(s: dict | None, digits: int = 1) -> str:
    if not s:
        return "-"
    if s["n"] == 1:
        return f"{s['median']:.{digits}f} (n=1)"
    return f"{s['median']:.{digits}f} [{s['min']:.{digits}f}, {s['max']:.{digits}f}]"


def scaled(s: dict, factor: float = 100.0) -> dict:
    """A summary() in other units (default: fractions as %)."""
    return {k: v * factor if k != "n" else v for k, v in s.items()}


STARTED = time.perf_counter()


def log(text: str) -> None:
    """A progress line, with the seconds since the benchmark started."""
    print(f"[{time.perf_counter() - STARTED:4.0f} s] {text}", flush=True)


def machine() -> dict:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {"python": platform.python_version()}
    for package in ("fmpy", "pythonfmu", "libcosimpy", "numpy"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    commit = code_version()
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(),
            "versions": versions, "commit": commit, "load_average_at_start": os.getloadavg()}


def code_version() -> str:
    """HEAD, and whether the project's sources differ from it."""
    try:
        commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--",
                                "plant", "controllers", "fmu_wrappers", "orchestrator"],
                               capture_output=True, text=True, check=True).stdout.strip()
        commit += " (with uncommitted changes)" if dirty else ""
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return commit


def fmu_hashes(fmu_dir: Path) -> dict[str, str]:
    """sha256 of every FMU and SSP file the benchmark uses."""
    return {f.name: hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted([*fmu_dir.glob("*.fmu"), *fmu_dir.glob("*.ssp")])}


def fmus_current(fmu_dir: Path) -> dict[str, bool]:
    """Whether each FMU in fmu_dir was built from the current sources (as the tests check)."""
    try:
        from quadcosim.fmu_wrappers.build import is_current
        from quadcosim.fmu_wrappers.catalog import CATALOG
    except ImportError:
        return {}
    return {spec.name: is_current(spec, fmu_dir / f"{spec.name}.fmu") for spec in CATALOG}


def max_diff(a: list[float], b: list[float]) -> float:
    return max(abs(x - y) for x, y in zip(a, b, strict=True))


# --- 1. the closed loop -------------------------------------------------------------------------


def closed_loop_section(scenario, fmu_dir: Path, ssp_dir: Path, stop: float, reps: int,
                        peer_reps: int, scratch: Path) -> dict:
    out = {}
    systems = {c: closed_loop(scenario, fmu_dir, c).with_experiment(stop=stop)
               for c in CONTROLLERS}
    local = dataclasses.replace(scenario, experiment=systems["idapbc"].experiment)
    order = Master(systems["idapbc"]).order
    if order != FLOOR_ORDER:
        raise RuntimeError(f"quadcosim's Gauss-Seidel order changed to {order}; update the "
                           "floor loop (benchmarks/loops.py FloorLoop.advance) to match")
    ssps, ssp_notes = {}, {}
    for c in CONTROLLERS:
        ssps[c], ssp_notes[c] = paper_ssp(scenario, fmu_dir, ssp_dir, c, scratch)
    runs = {c: {k: [] for k in COLUMNS} for c in CONTROLLERS}
    turn_ratios = {c: [] for c in CONTROLLERS}  # per repetition: a/b of each 10 ms turn

    def interleaved(c: str) -> tuple[loops.Run, loops.Run]:
        both = loops.run_interleaved(systems[c])
        turn_ratios[c].append(statistics.median(both.ratios))
        return both.a, both.floors[0]

    runners = {
        "ab": interleaved,
        "c": lambda c: (loops.run_in_process(local, c),),
        "d": lambda c: (loops.run_fmpy_ssp(ssps[c], systems[c]),),
        "e": lambda c: (loops.run_libcosim(ssps[c], systems[c]),),
    }
    for c in CONTROLLERS:
        # Untimed: the first instance of an FMU in this process imports its modules (tenths of
        # a second), and the floor, opened first, would pay for that in the first repetition.
        loops.run_interleaved(systems[c].with_experiment(stop=0.05))
    for rep in range(max(reps, peer_reps)):
        for c in CONTROLLERS:
            for ks, run in runners.items():
                if rep >= (peer_reps if ks in "de" else reps):
                    continue
                gc.collect()  # every run starts from a collected heap
                for k, r in zip(ks, run(c)):
                    runs[c][k].append(r)
                    loop = f", loop {r.loop_us:7.1f}" if r.loop else ""
                    log(f"  rep {rep + 1} {c:12s} ({k}) {r.total / r.steps * 1e6:7.1f} us/step"
                        f"{loop}  [{r.total:5.2f} s]")
                if ks == "e":
                    # Measured: the first run after a libcosim execution is about 40 % slower
                    # when it starts at once, normal after 2 s idle (libcosim's threads wind
                    # down); without the pause, (a) of the next controller would pay for it.
                    time.sleep(LIBCOSIM_SETTLE)
    for c in CONTROLLERS:
        out[c] = closed_loop_figures(runs[c], turn_ratios[c], systems[c].experiment.step, stop)
        checks = out[c]["checks"]
        if checks["a_vs_b"] > EQUAL or checks["a_vs_c"] > EQUAL:
            log(f"  WARNING {c}: (a), (b), (c) did not compute the same run: {checks} "
                "(are the FMUs built from the current sources? make fmus)")
    out["ssp"] = {c: {"path": shown(p), "note": ssp_notes[c]} for c, p in ssps.items()}
    return out


def closed_loop_figures(runs: dict[str, list], turn_ratios: list[float], step: float,
                        stop: float) -> dict:
    """One controller's section 1 figures from its runs per column (a)-(e), repetitions in
    order, and the median a/b of the 10 ms turns of each repetition."""
    res = {k: column_figures(rs) for k, rs in runs.items()}
    med = {k: res[k]["us_per_step"]["median"] for k in res}
    loop_med = {k: res[k]["loop_us_per_step"]["median"] for k in "abc"}

    def paired(x: str, y: str, loop: bool = False) -> dict:
        """x/y of the runs of the same repetition, over repetitions: the VM's speed drifts
        between repetitions, much less within one ((a) and (b) take turns within a run)."""
        pairs = zip(runs[x], runs[y])  # zip stops at the shorter (d, e)
        return summary([(p.loop if loop else p.total) / p.steps
                        / ((q.loop if loop else q.total) / q.steps) for p, q in pairs])

    a_states = [r.state for r in runs["a"]]
    return {
        "columns": res,
        "ratios": {"a/b": paired("a", "b"), "a/c": paired("a", "c"),
                   "d/a": paired("d", "a"), "e/a": paired("e", "a"),
                   "a/b loop": paired("a", "b", True), "a/c loop": paired("a", "c", True),
                   "a/b per turn": summary(turn_ratios)},
        "ratios_of_medians": {"a/b": med["a"] / med["b"], "a/c": med["a"] / med["c"],
                              "d/a": med["d"] / med["a"], "e/a": med["e"] / med["a"],
                              "a/b loop": loop_med["a"] / loop_med["b"],
                              "a/c loop": loop_med["a"] / loop_med["c"]},
        "checks": {
            "a_vs_b": max(max_diff(s, r.state) for s in a_states for r in runs["b"]),
            "a_vs_c": max(max_diff(s, r.state) for s in a_states for r in runs["c"]),
            "a_repeatable": max(max_diff(a_states[0], s) for s in a_states),
            "d_repeatable": max(max_diff(runs["d"][0].state, r.state) for r in runs["d"]),
            "e_repeatable": max(max_diff(runs["e"][0].state, r.state) for r in runs["e"]),
        },
        "real_time_factor": stop / (med["a"] * 1e-6 * res["a"]["steps"]),
        "real_time_factor_100s_projected": 100.0 / (
            res["a"]["setup_s"]["median"] + 100.0 / step * loop_med["a"] * 1e-6),
    }


def column_figures(rs: list) -> dict:
    """One column's runs: us per step, of the loop alone and of the setup where the column
    times its loop apart, and its first run's size and end state."""
    timed_loop = all(r.loop is not None for r in rs)
    return {
        "us_per_step": summary([r.total / r.steps * 1e6 for r in rs]),
        "loop_us_per_step": summary([r.loop_us for r in rs]) if timed_loop else None,
        "setup_s": summary([r.total - r.loop for r in rs]) if timed_loop else None,
        "steps": rs[0].steps, "rows_recorded": rs[0].rows, "state": rs[0].state,
    }


def paper_ssp(scenario, fmu_dir: Path, ssp_dir: Path, controller: str,
              scratch: Path) -> tuple[Path, str]:
    """fmus/paper_<controller>.ssp (`make ssp`) if it holds the same FMUs (byte for byte) and
    the same system as the scenario; else the same system exported afresh into `scratch`."""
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


BREAKDOWN = {  # variant: (the master's record argument, the floors beside it: keep_gil each)
    "a0 Master.run, record=[] (no recording)": ([], (True, False)),
    "a1 Master.run, every output read every 10 ms, no observer": (None, (True,)),
    "a  run_system (+ results.csv, metrics, summary)": ("run_system", (True,)),
}
FLOORS = ("b  floor (PyDLL handle: calls keep the GIL)",
          "b' floor through fmpy's CDLL handle (argtypes, GIL released per call)")


def breakdown_section(scenario, fmu_dir: Path, stop: float, reps: int) -> dict:
    """Where (a) - (b) goes, loop only, IDA-PBC: the master with nothing recorded, the master
    reading every output every 10 ms (rows handed to no one), run_system (CSV + metrics), each
    run with the floor (b) taking turns beside it (loops.run_interleaved); beside the first, also
    the floor through fmpy's own handle (b')."""
    system = closed_loop(scenario, fmu_dir, "idapbc").with_experiment(stop=stop)
    found = {k: [] for k in (FLOORS[0], FLOORS[1], *BREAKDOWN)}  # (run, the floor beside it)
    names = list(BREAKDOWN)
    for rep in range(reps):
        # Each repetition starts one variant later: a drift of the VM's pace within a
        # repetition then favours no variant.
        for k in names[rep % len(names):] + names[:rep % len(names)]:
            gc.collect()
            record, floors = BREAKDOWN[k]
            both = loops.run_interleaved(system, record, floors)
            floor = both.floors[0]
            found[k].append((both.a, floor))
            if len(floors) > 1:
                found[FLOORS[0]].append((floor, floor))
                found[FLOORS[1]].append((both.floors[1], floor))
    out = {k: {"loop_us_per_step": summary([r.loop_us for r, _ in pairs]),
               "minus_floor_us_per_step": summary([(r.loop - f.loop) / r.steps * 1e6
                                                   for r, f in pairs]),
               "over_floor": summary([r.loop / f.loop for r, f in pairs]),
               "setup_s": summary([r.total - r.loop for r, _ in pairs])}
           for k, pairs in found.items()}
    for k, v in out.items():
        log(f"  {k:60s} loop {fmt(v['loop_us_per_step'])} us/step, over (b) "
            f"{fmt(v['over_floor'], 3)}")
    return {"stop_s": stop, "rows": out}


# --- 2. per block -------------------------------------------------------------------------------


def blocks_section(scenario, fmu_dir: Path, steps: int, reps: int) -> dict:
    systems = {c: closed_loop(scenario, fmu_dir, c) for c in CONTROLLERS}
    traces = {c: blocks.record_trace(scenario, c, steps) for c in CONTROLLERS}
    inproc, fmi = [], []
    for rep in range(reps):
        inproc.append(blocks.in_process_costs(scenario, traces["idapbc"], traces))
        fmi.append(blocks.fmi_costs(systems["idapbc"], traces["idapbc"], traces, systems))
        plant_step = inproc[-1][PLANT_STEP]
        log(f"  rep {rep + 1}: plant.step {plant_step:.1f} us in-process, "
            f"{fmi[-1]['plant']['per step']:.1f} us via FMI")
    probe = blocks.SPEED_PROBE
    result = {"steps_replayed": steps, "speed_probe": probe,
              "in_process": {k: summary([r[k] for r in inproc]) for k in inproc[0]},
              "in_probes": {k: summary([r[k] / r[probe] for r in inproc]) for k in inproc[0]},
              "fmi": {b: {k: summary([r[b][k] for r in fmi]) for k in fmi[0][b]}
                      for b in fmi[0]}}
    return result


# --- 3. growth ----------------------------------------------------------------------------------


def affine_fit(xs: list[float], ys: list[float]) -> dict:
    """Least-squares y = intercept + slope x and the largest |residual| / y over the points:
    'linear within 10 %' means that is <= 0.10 (a superlinear cost would leave the points)."""
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    slope = (sum((x - mx) * (y - my) for x, y in zip(xs, ys))
             / sum((x - mx) ** 2 for x in xs))
    intercept = my - slope * mx
    worst = max(abs(y - (intercept + slope * x)) / y for x, y in zip(xs, ys))
    return {"slope": slope, "intercept": intercept, "max_relative_residual": worst}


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


def growth_section(scenario, fmu_dir: Path, stops: list[float], vehicles: list[int],
                   vehicle_stop: float, reps: int, stop_reps: int, scratch: Path) -> dict:
    """Cost against the stop time and against the number of vehicles, with the IDA-PBC loop."""
    base = closed_loop(scenario, fmu_dir, "idapbc")
    return {"stop_time": stop_time_growth(base, stops, stop_reps),
            "vehicles": vehicle_growth(base, vehicles, vehicle_stop, reps, scratch)}


def over_floor(run: "loops.Interleaved", lo: int = 0, hi: int | None = None
               ) -> tuple[float, float]:
    """(a)'s cost over its floors' in turns lo .. hi - 1 of an interleaved run, as (whole,
    steady): all of (a)'s stepping time over all of the floors' mean time (rare costs
    included: a collection, a results.csv send; setup left out), and the median over the
    turns of the same ratio. The turns alternate every 1-10 ms of wall time, so both see the
    machine at the same pace."""
    n = len(run.turns)
    a = run.a_gaps[lo:hi]
    b = [sum(t) / n for t in zip(*(turns[lo:hi] for turns in run.turns))]
    return sum(a) / sum(b), statistics.median(x / y for x, y in zip(a, b))


def beside_row(runs: list[tuple["loops.Interleaved", tuple[float, float]]]) -> dict:
    """Summaries over the repetitions of one growth point, each run with its over_floor."""
    return {"wall_s": summary([r.a.total for r, _ in runs]),
            "steady_us_per_step": summary([r.a.steady * 1e6 for r, _ in runs]),
            "floor_us_per_step": summary([statistics.mean(f.steady for f in r.floors) * 1e6
                                          for r, _ in runs]),
            "a_over_b_whole": summary([cost[0] for _, cost in runs]),
            "a_over_b_steady": summary([cost[1] for _, cost in runs]),
            "setup_s": summary([r.a.total - r.a.loop for r, _ in runs])}


def floor_state_check(run: "loops.Interleaved") -> float:
    """Max abs difference of the plant state at the stop time, (a)'s against its first
    floor's: both ran the same loop (a renewed floor goes on with its old state)."""
    return max_diff(run.a.state, run.floors[0].state)


def stop_time_growth(base: System, stops: list[float], reps: int) -> dict:
    """Each repetition runs every stop time, ascending, then descending in the next. Each run is
    quadcosim's run_system with the floor taking turns beside it (loops.run_interleaved), the
    floor renewed every shortest stop time (`life`), its new instances given the old ones'
    state: a reference that is never older than that, does the same work on the same
    trajectory, sees the machine at the same pace and cannot grow with the run. A run's cost
    is (a)'s stepping time over the floor's, whole (all of it) and steady (median over the
    10 ms turns); a cost that rose along a run, in the master, its recording or the FMU
    instances, would raise it in the later segments (each `life` long) and in the longer runs.
    One that rose with the FMUs' state would not (the floor carries it): the serialized state's
    size at each renewal is reported instead. Verdict: the larger of the spread across stop
    times of the median whole cost and the spread across the longest run's segments."""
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

    def row(runs: list) -> dict:
        return {**beside_row([(r, cost) for r, cost, _ in runs]),
                **{f"a_over_b_{kind}_per_segment":
                   [summary([x[i] for x in costs])
                    for costs in zip(*(segments for _, _, segments in runs))]
                   for i, kind in enumerate(("whole", "steady"))}}

    rows = {s: row(runs) for s, runs in per_stop.items()}

    def spreads(kind: str) -> tuple[float, float]:
        return (spread([v[f"a_over_b_{kind}"]["median"] for v in rows.values()]),
                spread([x["median"] for x in rows[max(stops)][f"a_over_b_{kind}_per_segment"]]))

    fits = [affine_fit(stops, [per_stop[s][rep][0].a.total for s in stops])
            for rep in range(reps)]
    return {"rows": rows, "segment_s": life, "a_vs_floor_state": max(checks),
            "fmu_state_growth": max(state_growth, default=0.0),
            "fit_wall_s_vs_stop_s": fit_summary(fits),
            "spreads": {kind: dict(zip(("stop_times", "segments"), spreads(kind)))
                        for kind in ("whole", "steady")},
            "growth": max(spreads("whole")),
            "us_spread": spread([v["steady_us_per_step"]["median"] for v in rows.values()])}


def fit_summary(found: list[dict]) -> dict:
    """affine_fit results of every repetition, and each of their figures over repetitions."""
    return {"per_repetition": found,
            **{k: summary([f[k] for f in found])
               for k in ("max_relative_residual", "slope", "intercept")}}


def spread(values: list[float]) -> float:
    """max/min - 1."""
    return max(values) / min(values) - 1.0


def vehicle_growth(base: System, vehicles: list[int], stop: float, reps: int,
                   scratch: Path) -> dict:
    """Each repetition runs every vehicle count, ascending, then descending in the next. Each
    run is quadcosim's run_system of n vehicles with n floors of one vehicle (the paper loop,
    each its own instances) taking turns beside it (loops.run_interleaved): a reference that
    does the same work as the n vehicles by n independent loops, at the same pace and with as
    much else in the caches. A run's cost is (a)'s time over one floor's (the floors' mean),
    in one-vehicle floors per step, whole and steady (see over_floor). Verdict: the largest
    residual of the fit cost = a + b FMUs to the median whole costs (the fits per repetition
    are kept too, and the same in us per step, which the machine's pace moves). The systems of
    n vehicles are written as SSP files and read back, as the issue has them."""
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

    rows = {n: {"fmus": f, **beside_row(per_n[n])} for n, f in zip(vehicles, fmus)}
    medians = [v["a_over_b_whole"]["median"] for v in rows.values()]

    def fits(cost) -> dict:
        return fit_summary([affine_fit(fmus, [cost(per_n[n][rep]) for n in vehicles])
                            for rep in range(reps)])

    return {"stop_s": stop, "rows": rows, "a_vs_floor_state": max(checks),
            "fit_medians": affine_fit(fmus, medians),
            "fit_steady_medians": affine_fit(
                fmus, [v["a_over_b_steady"]["median"] for v in rows.values()]),
            "fit_a_over_b_vs_fmus": fits(lambda run: run[1][0]),
            "fit_us_vs_fmus": fits(lambda run: run[0].a.steady * 1e6),
            "per_fmu_spread": spread([c / f for c, f in zip(medians, fmus)])}


# --- 4. memory ----------------------------------------------------------------------------------


def memory_section(fmu_dir: Path, long: bool, jacobi_stop: float) -> dict:
    """All child processes at once (the 1000 s runs take one core each); peak RSS comes from the
    child itself and from os.wait4's rusage of that child. The two Jacobi runs of the paper loop
    (the reference for d and e) ride along: their outputs are used, not their timing."""
    child = [sys.executable, str(HERE / "memory_child.py"), "--fmus", str(fmu_dir)]
    jobs = {"stream_100": ["--stop", "100"], "memory_100": ["--stop", "100", "--in-memory"]}
    if long:
        jobs = {"stream_1000": ["--stop", "1000"], "memory_1000": ["--stop", "1000",
                                                                    "--in-memory"], **jobs}
    for c in CONTROLLERS:
        jobs[f"jacobi_{c}"] = ["--stop", str(jacobi_stop), "--controller", c,
                               "--algorithm", "jacobi"]
    procs = {}
    try:
        for label, extra in jobs.items():
            # In the benchmark's process group, so that a signal to the group ends them too;
            # they ignore Ctrl-C, which the benchmark answers by stopping them here.
            p = subprocess.Popen(child + extra, stdout=subprocess.PIPE, text=True)
            procs[p.pid] = (label, p)
        return memory_results(procs)
    finally:
        running = [p for _, p in procs.values()]  # when a run failed or Ctrl-C was pressed
        for p in running:
            p.kill()
        for p in running:
            p.wait()
            p.stdout.close()


def memory_results(procs: dict[int, tuple[str, subprocess.Popen]]) -> dict:
    """Each child's report as it exits (popped from `procs`), with wait4's rusage of it."""
    results = {}
    while procs:
        pid, status, usage = os.wait4(-1, 0)
        if pid not in procs:
            continue
        label, p = procs.pop(pid)
        p.returncode = os.waitstatus_to_exitcode(status)
        text = p.stdout.read()
        p.stdout.close()
        lines = [line for line in text.splitlines() if line.startswith("{")]
        if not lines:
            raise RuntimeError(f"memory child {label} exited with code {p.returncode} "
                               "before reporting")
        data = json.loads(lines[-1])
        if data["status"] != "completed":  # a shorter run's peak RSS is no measurement
            raise RuntimeError(f"memory child {label}: its run ended {data['status']} after "
                               f"{data['steps']} steps")
        data["exit_code"] = p.returncode
        data["wait4_ru_maxrss_kb"] = usage.ru_maxrss
        results[label] = data
        note = "" if p.returncode == 0 else f"  (exit code {p.returncode} after reporting)"
        log(f"  {label}: peak RSS {data['peak_rss_run_kb'] / 1024:6.1f} MB "
            f"(wait4 {usage.ru_maxrss / 1024:6.1f} MB), {data['wall_s']:6.1f} s wall{note}")
    return results


# --- profile ------------------------------------------------------------------------------------


def profile_section(fmu_dir: Path, stop: float, top: int = 15) -> dict:
    """cProfile of (a) in a fresh process (benchmarks/profile_child.py), as a user's first run."""
    done = subprocess.run([sys.executable, str(HERE / "profile_child.py"), "--fmus",
                           str(fmu_dir), "--stop", str(stop), "--top", str(top)],
                          capture_output=True, text=True)
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if not lines:
        raise RuntimeError(f"profile run failed ({done.returncode}): {done.stderr[-2000:]}")
    result = json.loads(lines[-1])
    if result["status"] != "completed":
        raise RuntimeError(f"profile run ended {result['status']}: {done.stderr[-2000:]}")
    result["exit_code"] = done.returncode
    return result


# --- targets and output -------------------------------------------------------------------------


def targets(r: dict) -> list[dict]:
    """Every target of issue 7 (and the informational contrasts), judged on the results."""
    out = []

    def add(name, value, limit, ok, unit="", informational=False):
        out.append({"target": name, "value": value, "limit": limit, "unit": unit,
                    "pass": bool(ok), "informational": informational})

    for judge in (_loop_targets, _block_targets, _growth_targets, _memory_targets):
        judge(r, add)
    return out


def _loop_targets(r: dict, add: Callable) -> None:
    """Section 1: the same run in every column, a/b, d/a, e/a, real-time factors."""
    for c in CONTROLLERS:
        ch = r["closed_loop"][c]["checks"]
        worst = max(ch["a_vs_b"], ch["a_vs_c"])
        add(f"{c}: same run in a, b, c (plant state at the stop time, max abs difference)",
            worst, f"<= {EQUAL:g}", worst <= EQUAL)
        e = ch["e_vs_jacobi"]
        add(f"{c}: libcosim (e) ran the same system as quadcosim's Jacobi (plant state at the "
            "stop time)", e, f"<= {EQUAL:g}", e <= EQUAL)
    for c in CONTROLLERS:
        ratio = {k: v["median"] for k, v in r["closed_loop"][c]["ratios"].items()}
        add(f"{c}: a <= 1.15 b (whole run per step, (a) and (b) interleaved; median over "
            "repetitions)", ratio["a/b"],
            "<= 1.15", ratio["a/b"] <= 1.15)
        add(f"{c}: d/a >= 3 (fmpy.ssp 3x slower)", ratio["d/a"], ">= 3", ratio["d/a"] >= 3)
        add(f"{c}: e/a >= 3 (libcosim 3x slower)", ratio["e/a"], ">= 3", ratio["e/a"] >= 3)
    for c, limit in (("idapbc", 15), ("backstepping", 25)):
        rtf = r["closed_loop"][c]["real_time_factor_100s_projected"]
        add(f"{c}: real-time factor, 100 s at 1 kHz (projected from section 1)", rtf,
            f">= {limit}", rtf >= limit, "x", informational=True)


def _block_targets(r: dict, add: Callable) -> None:
    """Section 2: the absolute in-process targets."""
    ip = r["blocks"]["in_process"]
    ida = ip["idapbc.command"]["median"]
    plant = ip[PLANT_STEP]["median"]
    add("IDA-PBC evaluation in-process", ida, f"<= {IDA_PBC_US:g}", ida <= IDA_PBC_US, "us")
    add("plant doStep (RK4, 1 substep) in-process, noise on (the paper scenario)", plant,
        f"<= {PLANT_STEP_US:g}", plant <= PLANT_STEP_US, "us")
    quiet = ip[blocks.QUIET_PLANT_STEP]["median"]
    add("contrast: the same, noise off", quiet, f"<= {PLANT_STEP_US:g}", quiet <= PLANT_STEP_US,
        "us", informational=True)


def _growth_targets(r: dict, add: Callable) -> None:
    """Section 3: linear in the stop time and in the number of FMUs."""
    g = r["growth"]
    st, vh = g["stop_time"], g["vehicles"]
    same = max(st["a_vs_floor_state"], vh["a_vs_floor_state"])
    add("growth runs: quadcosim and the floors beside it ran the same loop (plant state at the "
        "stop time, max abs difference)", same,
        f"<= {EQUAL:g}", same <= EQUAL)
    stops = "/".join(f"{float(stop):g}" for stop in st["rows"])
    add(f"growth with stop time {stops} s: quadcosim's whole stepping time over a floor "
        f"renewed every {st['segment_s']:g} s beside it (a/b), the larger spread (max/min - 1) "
        "across stop times and across the longest run's segments", st["growth"] * 100, "<= 10",
        st["growth"] <= 0.10, "%")
    add("contrast: steady us per step, spread across stop times (the VM's pace flips "
        "included)", st["us_spread"] * 100, "<= 10", st["us_spread"] <= 0.10, "%",
        informational=True)
    vehicles = "/".join(str(n) for n in vh["rows"])
    worst = vh["fit_medians"]["max_relative_residual"]
    add(f"growth with vehicles {vehicles}: quadcosim's whole stepping time over one of the n "
        "one-vehicle floors beside it, median = a + b FMUs (largest residual)", worst * 100,
        "<= 10", worst <= 0.10, "%")
    worst = g["vehicles"]["fit_us_vs_fmus"]["max_relative_residual"]["median"]
    add("contrast: the fit in us per step, per repetition (the VM's pace flips included)",
        worst * 100, "<= 10", worst <= 0.10, "%", informational=True)


def _memory_targets(r: dict, add: Callable) -> None:
    """Section 4: the 1000 s runs' peak RSS (when run), and its growth over 100 s."""
    m = r["memory"]
    if "stream_1000" not in m:
        add("peak RSS of the 1000 s run (streaming): not run (--long)", None, "< 200", False,
            "MB", informational=True)
    else:
        peak = (m["stream_1000"]["peak_rss_run_kb"] + m["stream_1000"]["writer_peak_rss_kb"]) / 1024
        add("peak RSS of the 1000 s run (streaming): the run's process + its CSV writer's", peak,
            "< 200", peak < 200, "MB")
        both = {k: m[k]["peak_rss_run_kb"] + m[k]["writer_peak_rss_kb"]
                for k in ("stream_100", "stream_1000")}
        growth = both["stream_1000"] / both["stream_100"] - 1
        add("peak RSS growth 100 s -> 1000 s (streaming, the run's process + its CSV writer's)",
            growth * 100, "<= 10", growth <= 0.10, "%")
    if "memory_1000" in m:
        peak = m["memory_1000"]["peak_rss_run_kb"] / 1024
        add("contrast: peak RSS of the 1000 s run, in-memory recorder", peak, "< 200",
            peak < 200, "MB", informational=True)


def print_table(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    lines = ["| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |",
             "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    lines += ["| " + " | ".join(str(x).ljust(w) for x, w in zip(row, widths)) + " |"
              for row in rows]
    return "\n".join(lines)


def absolute_targets_pace(b: dict) -> str:
    """Where the absolute in-process targets would be met: a block's cost in units of the
    speed probe timed beside it moves far less than microseconds with the VM's pace (seen:
    probe 45-180 us, the plant step 0.19-0.23 probes)."""
    probe = b["in_process"][blocks.SPEED_PROBE]["median"]
    parts = [f"{name} <= {limit:g} us needs a probe <= "
             f"{limit / b['in_probes'][key]['median']:.0f} us"
             for name, key, limit in (("IDA-PBC", "idapbc.command", IDA_PBC_US),
                                      ("plant doStep", PLANT_STEP, PLANT_STEP_US))]
    return ("Costs in speed probes hold across the machine's pace where microseconds do not: "
            f"at this run's ratios, {'; '.join(parts)} (this run's probe: {probe:.0f} us).")


def markdown(r: dict) -> str:
    """results.md from the results dict (also from results.json read back)."""
    sections = (_header_md, _closed_loop_md, _blocks_md, _growth_md, _memory_md, _profile_md)
    return "\n".join(line for section in sections for line in section(r)) + "\n"


def _header_md(r: dict) -> list[str]:
    """Run, machine, versions, repetitions and the targets table."""
    m, s = r["machine"], r["settings"]
    lines = ["# quadcosim benchmark (issue 7)", "",
             f"Run {r['date']}, {r['elapsed_s']:.0f} s in all ("
             + ("a --quick smoke run: NOT benchmark figures" if s["quick"] else
                f"`benchmarks/bench.py --long {s['long']}`; `make bench` runs --long auto")
             + ").  ",
             f"Machine: {m['cpu']}, {m['cores']} cores, {m['platform']}; load average at start "
             f"{', '.join(f'{x:.2f}' for x in m['load_average_at_start'])}, at end "
             f"{', '.join(f'{x:.2f}' for x in r['load_average_at_end'])} (a shared machine: "
             "absolute numbers are noisy, ratios less so).  ",
             "Versions: " + ", ".join(f"{k} {v}" for k, v in m["versions"].items())
             + f"; quadcosim commit {m['commit']}; FMUs built from the current sources: "
             + ("yes" if all(r["fmus_current"].values()) else
                "NO: " + ", ".join(n for n, ok in r["fmus_current"].items() if not ok)) + ".",
             "",
             *([f"Note: the repository moved to {r['commit_at_end']} during the run. The FMU "
                "and SSP files in use were "
                + ("unchanged from start to end (the same bytes)" if
                   r["fmu_sha256_at_end"] == r["fmu_sha256"] else "REPLACED during the run")
                + "; the in-process blocks were imported at the start; child processes (profile,"
                " memory) import the orchestrator when they start.", ""]
               if r["commit_at_end"] != m["commit"]
               or r["fmu_sha256_at_end"] != r["fmu_sha256"] else []),
             "Figures: median [min, max] over the repetitions (n = count). "
             f"Repetitions: a, b, c {s['reps']}; d, e {s['peer_reps']}; blocks {s['block_reps']};"
             f" growth: stop times {s.get('stop_growth_reps', s['growth_reps'])}, vehicles "
             f"{s['growth_reps']}.", "", "## Targets", ""]
    rows = [[t["target"], "-" if t["value"] is None else f"{t['value']:.3g} {t['unit']}".strip(),
             t["limit"], "not run" if t["value"] is None else
             ("PASS" if t["pass"] else "FAIL") + (" (info)" if t["informational"] else "")]
            for t in r["targets"]]
    lines += [print_table(rows, ["target", "value", "limit", "result"]), ""]
    return lines


def _closed_loop_md(r: dict) -> list[str]:
    """One table per controller, the ratios and checks, where (a) - (b) goes."""
    s = r["settings"]
    lines: list[str] = []
    lines += [f"## 1. The paper closed loop: 4 FMUs, {s['stop']:g} s at 1 ms "
              f"({int(s['stop'] * 1000)} macro steps)", ""]
    lines += [f"- ({k}) {v}" for k, v in COLUMNS.items()]
    lines += ["", "us per macro step: 'whole run' = wall time of the whole call (load, "
              "instantiate, initialize, simulate, free) / steps; 'loop' = the stepping loop "
              "alone (for (a) from the first to the last recorded row, recording included).", ""]
    for c in CONTROLLERS:
        cl = r["closed_loop"][c]
        rows = []
        for k in COLUMNS:
            col = cl["columns"][k]
            rows.append([f"({k})", fmt(col["us_per_step"]), fmt(col["loop_us_per_step"]),
                         fmt(col["setup_s"], 3), col["steps"], col["rows_recorded"] or "-"])
        lines += [f"### {c}", "", print_table(rows, ["column", "us/step, whole run",
                                                     "us/step, loop", "setup + teardown [s]",
                                                     "steps", "rows recorded"]), ""]
        ra, rm, ch = cl["ratios"], cl["ratios_of_medians"], cl["checks"]
        lines += ["Ratios, each repetition's runs paired ((a) and (b) take turns in one run, "
                  "(c), (d), (e) run seconds apart), median [min, max]: a/b = "
                  f"{fmt(ra['a/b'], 3)}, a/c = {fmt(ra['a/c'], 2)}, d/a = "
                  f"{fmt(ra['d/a'], 2)}, e/a = {fmt(ra['e/a'], 2)}; loop only: a/b = "
                  f"{fmt(ra['a/b loop'], 3)}, a/c = {fmt(ra['a/c loop'], 2)}; a/b of the "
                  "10 ms turns (each repetition's median): "
                  f"{fmt(ra.get('a/b per turn'), 3)}. Ratios of the "
                  f"medians: a/b = {rm['a/b']:.3f}, a/c = {rm['a/c']:.2f}, d/a = "
                  f"{rm['d/a']:.2f}, e/a = {rm['e/a']:.2f}. Real-time factor of (a): "
                  f"{cl['real_time_factor']:.1f}x at {s['stop']:g} s, "
                  f"{cl['real_time_factor_100s_projected']:.1f}x projected for 100 s.  ",
                  f"Checks (plant state at {s['stop']:g} s, max abs difference): a vs b "
                  f"{ch['a_vs_b']:.3g}, a vs c {ch['a_vs_c']:.3g} (must be <= {EQUAL:g}); "
                  f"d vs quadcosim Jacobi {ch['d_vs_jacobi']:.3g}, e vs quadcosim Jacobi "
                  f"{ch['e_vs_jacobi']:.3g}; repeatability a {ch['a_repeatable']:.3g}, d "
                  f"{ch['d_repeatable']:.3g}, e {ch['e_repeatable']:.3g}.", ""]
    d_steps = r["closed_loop"]["idapbc"]["columns"]["d"]["steps"]
    lines += ["(d) starts every connector at 0.0, so its first step sees zero inputs where "
              "quadcosim's Jacobi and libcosim see the initialized outputs: that step is the "
              "difference d vs Jacobi. (d) accumulates time by addition, so it may take one "
              f"step more than stop/step (here {d_steps} steps); its per-step figure divides "
              "by its own step count. (a) records every output (47 values) every 10 ms, 31 of "
              "them taken from the exchange's buffers, and hands the rows to a writer process "
              "that formats results.csv on the other core (about 0.8 us per value); the "
              "issue defines (b) without recording; (d) records every connector at every step "
              "(it cannot be turned off); (e) keeps a last-value observer (libcosim copies "
              "every variable after every step into it).", ""]
    bd = r["breakdown"]
    lines += [f"### Where (a) - (b) goes (IDA-PBC, {bd['stop_s']:g} s, loop only)", "",
              "Each variant runs with the floor (b) taking turns beside it, as in the table "
              "above, and is compared with the floor of its own run; (b') takes its turns "
              "beside a0, with (b) (the two swap places every turn). The (b) row is the floor "
              "of the a0 runs; each row's runs met their own pace, so compare rows by the two "
              "columns against (b), not by their loop us/step.", ""]
    rows = [[k, fmt(v["loop_us_per_step"]), fmt(v["minus_floor_us_per_step"]),
             fmt(v.get("over_floor"), 3), fmt(v["setup_s"], 3)]
            for k, v in bd["rows"].items()]
    lines += [print_table(rows, ["variant", "loop us/step", "minus (b), same run",
                                 "over (b), same run", "setup + teardown [s]"]), ""]
    return lines


def _blocks_md(r: dict) -> list[str]:
    """In-process and through FMI."""
    lines: list[str] = []
    b = r["blocks"]
    lines += [f"## 2. Per block (inputs replayed from {b['steps_replayed']} steps of the "
              "closed loop)", "", "In-process, us per call:", ""]
    lines += [print_table([[k, fmt(v, 2), fmt(b["in_probes"][k], 3)]
                           for k, v in b["in_process"].items()],
                          ["block method", "us per call", "in speed probes (same repetition)"]), ""]
    lines += [absolute_targets_pace(b), ""]
    lines += ["Through FMI (raw ctypes calls on one instance), us per call and per step:", ""]
    rows = [[blk, k, fmt(v, 2)] for blk, calls in b["fmi"].items() for k, v in calls.items()]
    lines += [print_table(rows, ["FMU", "call", "us"]), ""]
    return lines


def _growth_md(r: dict) -> list[str]:
    """With the stop time and with the number of vehicles."""
    lines: list[str] = []
    g = r["growth"]
    st, vh = g["stop_time"], g["vehicles"]
    lines += ["## 3. Growth (quadcosim, IDA-PBC)", "",
              f"With the stop time: each run takes turns every 10 ms with the floor (b), which "
              f"is renewed every {st['segment_s']:g} s of simulated time (new instances given "
              "the old ones' FMU state), so it is never older than that, does the same work on "
              "the same trajectory, sees the machine at the same pace and cannot grow with the "
              "run. "
              "A run's cost is (a)'s stepping time (setup left out) over the floor's: whole "
              "(all of it, rare costs such as a collection or a results.csv send included) and "
              "steady (the median over the turns). A cost that rose along a run (in the "
              "master, its recording or the FMU instances) would raise it in the later "
              "segments and the longer runs. The verdict uses the whole cost. Not seen in a/b: "
              "a cost that rose with the FMUs' state, which the renewed floor carries (its "
              "serialized size at each renewal is given below instead), and a slowdown shared "
              "by (a) and the floor (the whole process, the machine), which would show in us "
              "per step only, where the machine's pace moves as much.", ""]
    rows = [[f"{float(stop):g} s", fmt(row["wall_s"], 2), fmt(row["steady_us_per_step"]),
             fmt(row["floor_us_per_step"]), fmt(row["a_over_b_whole"], 3),
             fmt(row["a_over_b_steady"], 3),
             " / ".join(f"{x['median']:.3f}" for x in row["a_over_b_whole_per_segment"]),
             fmt(row["setup_s"], 3)]
            for stop, row in st["rows"].items()]
    fit, sp = st["fit_wall_s_vs_stop_s"], st["spreads"]
    longest = f"{max(map(float, st['rows'])):g} s"
    lines += [print_table(rows, ["stop time", "wall time [s]", "steady us/step (a)",
                                 "floor us/step (b)", "a/b whole", "a/b steady",
                                 f"a/b whole per {st['segment_s']:g} s segment (medians)",
                                 "setup [s]"]), "",
              f"Spread (max/min - 1) of the median a/b across stop times: "
              f"{sp['whole']['stop_times'] * 100:.1f} % whole, "
              f"{sp['steady']['stop_times'] * 100:.1f} % steady; across the {longest} run's "
              f"segments: {sp['whole']['segments'] * 100:.1f} % whole, "
              f"{sp['steady']['segments'] * 100:.1f} % steady. In us per step, across stop "
              f"times: {st['us_spread'] * 100:.1f} % (the machine's pace included). Fit per "
              f"repetition, wall = a + b T: a = {fmt(fit['intercept'], 3)} s, b = "
              f"{fmt(scaled(fit['slope'], 1e3))} ms per simulated s, largest residual "
              f"{fmt(scaled(fit['max_relative_residual']), 1)} % (the floor's turns left out; "
              "its free intercept can absorb a per-step cost that grows, so it is no "
              "verdict). The FMUs' serialized state grew by at most "
              f"{st['fmu_state_growth'] * 100:.2f} % from a run's first renewal to its later "
              "ones (it is JSON text, whose numbers take more or fewer digits).", "",
              f"With the number of vehicles in one system ({vh['stop_s']:g} s each, read back "
              "from the SSP file it was written to; every vehicle its own reference, "
              "controller, plant, disturbance): beside each run of n vehicles, n floors of one "
              "vehicle (the paper loop, each its own instances) take turns every 10 ms, the "
              "same work by n independent loops, at the same pace and with as much else in the "
              "caches. A run's cost is (a)'s time over one floor's (their mean), in one-vehicle "
              "floors per step, whole and steady as above. The verdict uses the whole cost.",
              ""]
    rows = [[n, row["fmus"], fmt(row["steady_us_per_step"]), fmt(row["floor_us_per_step"]),
             fmt(row["a_over_b_whole"], 3), fmt(row["a_over_b_steady"], 3),
             f"{row['a_over_b_whole']['median'] / row['fmus']:.3f}",
             fmt(row["setup_s"], 3)] for n, row in vh["rows"].items()]
    fa, fu, fm = vh["fit_a_over_b_vs_fmus"], vh["fit_us_vs_fmus"], vh["fit_medians"]
    lines += [print_table(rows, ["vehicles", "FMUs", "steady us/step (a)",
                                 "one floor us/step (b)", "a/b whole", "a/b steady",
                                 "a/b whole per FMU", "setup [s]"]), "",
              f"Fit to the median whole costs, a/b = a + b FMUs: a = {fm['intercept']:.3f}, "
              f"b = {fm['slope']:.4f} per FMU ({fm['slope'] * 4:.3f} floors per vehicle); "
              f"largest residual {fm['max_relative_residual'] * 100:.1f} %; to the steady "
              f"costs: {vh['fit_steady_medians']['max_relative_residual'] * 100:.1f} %. The "
              f"fit per repetition: a = {fmt(fa['intercept'], 3)}, b = {fmt(fa['slope'], 4)} "
              f"per FMU; largest residual {fmt(scaled(fa['max_relative_residual']), 1)} %. In "
              f"us, per repetition: largest residual "
              f"{fmt(scaled(fu['max_relative_residual']), 1)} % (the machine's pace included). "
              f"Spread of the median per-FMU cost: {vh['per_fmu_spread'] * 100:.1f} % (max/min "
              "- 1).", ""]
    return lines


def _memory_md(r: dict) -> list[str]:
    """The streaming and in-memory runs."""
    lines: list[str] = []
    lines += ["## 4. Peak memory (IDA-PBC, recording every 10 ms, each run its own process)", "",
              f"1000 s runs: {'included' if r['long_runs']['included'] else 'not run'} "
              f"({r['long_runs']['why']}).", ""]
    rows = []
    for label in ("stream_100", "stream_1000", "memory_100", "memory_1000"):
        d = r["memory"].get(label)
        if not d:
            continue
        picks = d["rss_samples_kb"]
        picks = [picks[0], picks[len(picks) // 2], picks[-1]] if len(picks) > 2 else picks
        samples = ", ".join(f"{t:g} s: {kb / 1024:.1f}" for t, kb in picks)
        rows.append([label.replace("_", " ") + " s", f"{d['rss_before_run_kb'] / 1024:.1f}",
                     f"{d['peak_rss_run_kb'] / 1024:.1f}",
                     f"{d['writer_peak_rss_kb'] / 1024:.1f}",
                     (f"{d['peak_rss_with_array_kb'] / 1024:.1f}"
                      if d["peak_rss_with_array_kb"] else "-"),
                     d["rows"], f"{d['csv_bytes'] / 1e6:.1f}", samples,
                     d["exit_code"]])
    lines += [print_table(rows, ["run", "RSS before the run [MB]", "peak RSS (VmHWM) [MB]",
                                 "CSV writer's peak RSS [MB]",
                                 "peak after reading .data [MB]", "rows", "CSV [MB]",
                                 "RSS along the run [MB]", "exit code"]), "",
              "Peak RSS is the child's own VmHWM (/proc/self/status) after the run; its CSV "
              "writer's is the writer's VmHWM, read while it runs (every 10 s simulated and at "
              "the last row). The target adds the two. "
              "getrusage/wait4 ru_maxrss is in results.json but not used: it also counts the "
              "benchmark's own pages the child held between fork and exec. The runs execute "
              "concurrently (the 1000 s ones take about one core each), so their wall times "
              "are not benchmark figures. Each child ends without the interpreter's teardown "
              "(orchestrator.engine.fmu.end_process), so a nonzero exit code means it failed after "
              "reporting.", ""]
    return lines


def _profile_md(r: dict) -> list[str]:
    """CProfile's top functions."""
    lines: list[str] = []
    p = r["profile"]
    lines += [f"## Profile of (a): cProfile, {p['controller']}, {p['stop_s']:g} s simulated "
              f"({p['steps']} steps), top {len(p['top'])} by tottime", "",
              f"Total under the profiler {p['total_s_under_profiler']:.2f} s.", ""]
    rows = [[x["function"], x["ncalls"], f"{x['tottime_s']:.3f}", f"{x['tottime_share']:.1%}",
             f"{x['tottime_us_per_step']:.2f}", f"{x['cumtime_s']:.3f}"] for x in p["top"]]
    lines += [print_table(rows, ["function", "calls", "tottime [s]", "share", "us/step",
                                 "cumtime [s]"]), ""]
    return lines


# Two CPU-bound processes at once run about 1.3x slower each than one alone on this 2-vCPU VM
# (measured: 2.56 s alone, 3.3 s each side by side for the same 20 s run).
PARALLEL_SLOWDOWN = 1.3


def decide_long(args, r: dict, elapsed: float) -> tuple[bool, str]:
    """Whether to run the 1000 s memory runs, and why."""
    if args.long != "auto":
        return args.long == "yes", f"--long {args.long}"
    # 1000 s = 10^6 steps of (a), at the speed of the latest runs (the growth section's 40 s
    # runs): the VM's speed drifts over minutes.
    latest = r["growth"]["stop_time"]["rows"][max(r["growth"]["stop_time"]["rows"])]
    estimate = 1e6 * latest["steady_us_per_step"]["median"] * 1e-6 * PARALLEL_SLOWDOWN
    estimate += 20.0  # the 100 s and Jacobi runs that go along anyway
    if elapsed + estimate <= args.budget:
        return True, (f"fit the {args.budget:g} s budget: {elapsed:.0f} s so far + about "
                      f"{estimate:.0f} s for them")
    return False, (f"skipped: {elapsed:.0f} s so far + about {estimate:.0f} s for them would "
                   f"exceed the {args.budget:g} s budget; run with --long yes")


def main() -> int:
    parser = build_parser()
    args = parser.parse_args()
    scenario, problems = load_scenario_checked(args.fmus)
    problems += argument_problems(args, scenario.experiment.step if scenario else None)
    if problems:
        parser.error("\n  ".join(["cannot run:", *problems]))
    if args.quick:
        make_quick(args)
    if args.out is None:
        args.out = Path(tempfile.mkdtemp(prefix="qcs_bench_quick_")) if args.quick else HERE
    with CtrlC() as ctrl_c, tempfile.TemporaryDirectory(prefix="qcs_bench_") as scratch:
        return benchmark(args, scenario, Path(scratch), ctrl_c)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--fmus", type=Path, default=REPO / "fmus")
    parser.add_argument("--stop", type=float, default=20.0, help="section 1 horizon [s]")
    # Three repetitions, not five: taking turns, (a) and (b) see the same pace, and each run's
    # a/b already pairs its 2000 turns (five agreed within 0.03 in every run since); five took
    # `make bench` from a fresh clone 30-45 s further past its 5 minutes.
    parser.add_argument("--reps", type=int, default=3,
                        help="repetitions of a, b, c and of the breakdown")
    parser.add_argument("--peer-reps", type=int, default=2, help="repetitions of d, e")
    parser.add_argument("--breakdown-stop", type=float, default=5.0)
    parser.add_argument("--block-reps", type=int, default=7)
    parser.add_argument("--block-steps", type=int, default=1500)
    parser.add_argument("--growth-reps", type=int, default=3, help="repetitions of the vehicles")
    parser.add_argument("--stop-growth-reps", type=int, default=3,
                        help="repetitions of the stop times (each 70 s simulated by (a) and "
                             "by the floor beside it; a/b is steady)")
    parser.add_argument("--vehicle-stop", type=float, default=1.0)
    parser.add_argument("--profile-stop", type=float, default=5.0)
    parser.add_argument("--long", choices=("auto", "yes", "no"), default="auto",
                        help="the 1000 s memory runs (streaming and in-memory, about 2-3 min "
                             "on 2 cores): auto = only if the whole benchmark then stays within "
                             "--budget, judged from the speed of the growth section's 40 s runs")
    parser.add_argument("--budget", type=float, default=275.0,
                        help="seconds the script may take when --long auto (default 275: with "
                             "the venv and the FMU builds, `make bench` from a fresh clone then "
                             "stays within about 5 minutes)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: 2 s horizon, one repetition, no 1000 s runs; its "
                             "figures are not the benchmark's")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder of results.json and results.md (default: benchmarks/; "
                             "with --quick a temporary folder, so a smoke run never replaces "
                             "the committed figures)")
    return parser


def make_quick(args: argparse.Namespace) -> None:
    """--quick: every section once, on short horizons."""
    args.stop, args.reps, args.peer_reps, args.block_reps, args.growth_reps = 2.0, 1, 1, 1, 1
    args.stop_growth_reps = 1
    args.block_steps, args.vehicle_stop, args.breakdown_stop, args.long = 300, 0.5, 1, "no"


def load_scenario_checked(fmu_dir: Path) -> tuple[Scenario | None, list[str]]:
    """The paper scenario, and why it cannot run with the FMUs in `fmu_dir` (both closed
    loops are built: each reads the FMUs it needs)."""
    try:
        scenario = load_scenario()
    except ScenarioError as error:
        return None, [str(error)]
    problems = []
    for c in CONTROLLERS:
        try:
            closed_loop(scenario, fmu_dir.resolve(), c)
        except ScenarioError as error:
            problems.append(str(error))
    return scenario, list(dict.fromkeys(problems))


def argument_problems(args: argparse.Namespace, step: float | None) -> list[str]:
    """Every option out of its range, as given (before --quick), each named with what it may
    be; `step` is the scenario's communication step (None: no scenario to check against)."""
    def option(name: str) -> str:
        return "--" + name.replace("_", "-")

    problems = [f"{option(n)} {getattr(args, n)}: must be a whole number >= 1"
                for n in COUNTS if getattr(args, n) < 1]
    for n in HORIZONS if step else ():
        why = Experiment(stop=getattr(args, n), step=step).problem()
        if why:
            problems.append(f"{option(n)} {getattr(args, n):g}: must be a simulated time > 0 s "
                            f"in whole {step:g} s steps ({why})")
    if not args.budget >= 0.0:  # NaN too
        problems.append(f"--budget {args.budget:g}: must be a number of seconds >= 0")
    if args.out is not None and not writable_folder(args.out):
        problems.append(f"--out {args.out}: must be a folder this user can write to, or one "
                        "that can be created")
    return problems


def writable_folder(path: Path) -> bool:
    """A folder that exists and can be written, or the nearest existing one above it can."""
    while not path.exists() and path != path.parent:
        path = path.parent
    return path.is_dir() and os.access(path, os.W_OK | os.X_OK)


class CtrlC:
    """Ctrl-C noted as well as raised. A KeyboardInterrupt raised inside an FMU's Python code
    becomes fmi2Fatal (an exception of another type from the host) or is lost, and the
    benchmark must stop as interrupted all the same. A run started with Ctrl-C ignored keeps
    ignoring it."""

    def __init__(self) -> None:
        self.pressed = False
        self.previous = None

    def __enter__(self) -> "CtrlC":
        self.previous = signal.getsignal(signal.SIGINT)
        if self.previous not in (signal.SIG_IGN, None):
            signal.signal(signal.SIGINT, self._press)
        return self

    def _press(self, _signum, _frame) -> None:
        self.pressed = True
        raise KeyboardInterrupt

    def __exit__(self, *_exc) -> None:
        if self.previous not in (signal.SIG_IGN, None):
            signal.signal(signal.SIGINT, self.previous)


def benchmark(args: argparse.Namespace, scenario: Scenario, scratch: Path,
              ctrl_c: CtrlC) -> int:
    """The whole run, its exit code; `scratch` takes the SSP files it writes. A section that
    fails or is interrupted ends the run, the sections before it kept in PARTIAL_RESULTS."""
    wall0 = time.perf_counter()
    fmu_dir = args.fmus.resolve()
    r = {"date": datetime.datetime.now().isoformat(timespec="seconds"), "machine": machine(),
         "settings": {"stop": args.stop, "reps": args.reps, "peer_reps": args.peer_reps,
                      "block_reps": args.block_reps, "block_steps": args.block_steps,
                      "growth_reps": args.growth_reps,
                      "stop_growth_reps": args.stop_growth_reps, "vehicle_stop": args.vehicle_stop,
                      "long": args.long, "quick": args.quick, "budget_s": args.budget,
                      "fmus": shown(fmu_dir)},
         "columns": COLUMNS, "fmus_current": fmus_current(fmu_dir),
         "fmu_sha256": fmu_hashes(fmu_dir)}
    stale = [n for n, ok in r["fmus_current"].items() if not ok]
    if stale:
        log(f"WARNING: {', '.join(stale)} not built from the current sources (make fmus)")
    log(f"quadcosim benchmark on {r['machine']['cpu']} ({r['machine']['cores']} cores)")

    def memory() -> dict:
        long, why = decide_long(args, r, time.perf_counter() - wall0)
        r["long_runs"] = {"included": long, "why": why}
        log(f"  1000 s runs: {'yes' if long else 'no'} ({why})")
        return memory_section(fmu_dir, long, args.stop)

    stops = [1.0, 2.0, 4.0] if args.quick else [10.0, 20.0, 40.0]
    sections = [
        ("closed_loop", f"1. closed loop, {args.stop:g} s at 1 ms",
         lambda: closed_loop_section(scenario, fmu_dir, fmu_dir, args.stop, args.reps,
                                     args.peer_reps, scratch)),
        ("breakdown", "1b. breakdown of (a) - (b)",
         lambda: breakdown_section(scenario, fmu_dir, args.breakdown_stop, args.reps)),
        ("blocks", "2. per block",
         lambda: blocks_section(scenario, fmu_dir, args.block_steps, args.block_reps)),
        ("growth", "3. growth",
         lambda: growth_section(scenario, fmu_dir, stops, [1, 2, 4, 8], args.vehicle_stop,
                                args.growth_reps, args.stop_growth_reps, scratch)),
        ("profile", "profile of (a)", lambda: profile_section(fmu_dir, args.profile_stop)),
        ("memory", "4. memory (and the Jacobi reference runs for d and e), concurrently",
         memory),
        (None, "checks against the Jacobi runs, targets, results files",
         lambda: conclude(args.out, r, fmu_dir, wall0)),
    ]
    for key, title, run in sections:
        log(title)
        try:
            result = run()
            if ctrl_c.pressed:  # a press an FMU swallowed: the section's figures are not whole
                raise KeyboardInterrupt
        except (Exception, KeyboardInterrupt) as error:
            return keep_partial_results(args.out, r, title, error, ctrl_c.pressed)
        if key is not None:
            r[key] = result
    failed = [t["target"] for t in r["targets"]
              if not t["pass"] and not t["informational"] and t["value"] is not None]
    print(f"{len(failed)} target(s) not met" + (": " + "; ".join(failed) if failed else ""))
    print(f"results: {args.out / 'results.md'}, results.json")
    return 0


def conclude(out: Path, r: dict, fmu_dir: Path, wall0: float) -> None:
    """(d) and (e) checked against the Jacobi runs, the targets, the machine's state at the
    end; results.json and results.md written, the table printed."""
    for c in CONTROLLERS:
        jacobi = r["memory"][f"jacobi_{c}"]["final_state"]
        cl = r["closed_loop"][c]
        cl["checks"]["d_vs_jacobi"] = max_diff(cl["columns"]["d"]["state"], jacobi)
        cl["checks"]["e_vs_jacobi"] = max_diff(cl["columns"]["e"]["state"], jacobi)
        cl["jacobi_state"] = jacobi
    r["targets"] = targets(r)
    r["load_average_at_end"] = os.getloadavg()
    r["commit_at_end"] = code_version()
    r["fmus_current_at_end"] = fmus_current(fmu_dir)
    r["fmu_sha256_at_end"] = fmu_hashes(fmu_dir)
    r["elapsed_s"] = time.perf_counter() - wall0
    text = markdown(r)
    write_atomically(out / "results.json", json.dumps(r, indent=2) + "\n")
    write_atomically(out / "results.md", text)
    (out / PARTIAL_RESULTS).unlink(missing_ok=True)  # a failed run's, now superseded
    print()
    print(text)


def write_atomically(path: Path, text: str) -> None:
    """`text` in `path`, whole or not at all (a failure or Ctrl-C leaves the old file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    scratch = path.with_name(path.name + ".writing")
    scratch.write_text(text, encoding="utf-8")
    os.replace(scratch, path)


def keep_partial_results(out: Path, r: dict, section: str, error: BaseException,
                         pressed: bool) -> int:
    """A section failed or Ctrl-C was pressed: keep what the sections before it measured
    (never over results.json, which holds the last complete run), say where; the exit code."""
    interrupted = pressed or isinstance(error, KeyboardInterrupt)
    r["stopped"] = {"section": section, "error": "interrupted" if interrupted else repr(error),
                    "traceback": traceback.format_exception(error)}
    write_atomically(out / PARTIAL_RESULTS, json.dumps(r, indent=2) + "\n")
    what = "interrupted" if interrupted else f"failed: {type(error).__name__}: {error}"
    print(f"bench.py: section '{section}' {what}\nthe sections before it, and this error's "
          f"traceback, are in {out / PARTIAL_RESULTS}; results.json is unchanged",
          file=sys.stderr)
    return 130 if interrupted else 1


if __name__ == "__main__":
    sys.exit(main())
