"""Section 1b: where (a) - (b) goes, loop only, IDA-PBC: the master with nothing recorded,
the master reading every output every 10 ms (rows handed to no one), run_system (CSV +
metrics), each run with the floor (b) taking turns beside it; beside the first, also the floor
through fmpy's own handle (b')."""

import gc
from dataclasses import dataclass

from quadcosim.benchmarks import loops
from quadcosim.benchmarks.common import log
from quadcosim.benchmarks.section import Context, Section
from quadcosim.benchmarks.stats import Summary, fmt, summary
from quadcosim.orchestrator.studies.scenarios import closed_loop

BREAKDOWN = {  # variant: (the master's record argument, the floors beside it: keep_gil each)
    "a0 Master.run, record=[] (no recording)": ([], (True, False)),
    "a1 Master.run, every output read every 10 ms, no observer": (None, (True,)),
    "a  run_system (+ results.csv, metrics, summary)": ("run_system", (True,)),
}
FLOORS = ("b  floor (PyDLL handle: calls keep the GIL)",
          "b' floor through fmpy's CDLL handle (argtypes, GIL released per call)")


@dataclass
class BreakdownRow:
    """One variant over the repetitions, each run against the floor (b) of its own run."""

    loop_us_per_step: Summary
    minus_floor_us_per_step: Summary
    over_floor: Summary
    setup_s: Summary


@dataclass
class Breakdown:
    """Section 1b: the horizon [s] and a row per variant (the floors first)."""

    stop_s: float
    rows: dict[str, BreakdownRow]


def run(context: Context) -> Breakdown:
    """Every variant beside the floor, each repetition starting one variant later.

    Parameters
    ----------
    context : Context
        The run's settings (breakdown_stop, reps), scenario and FMUs.

    Returns
    -------
    Breakdown
    """
    stop, reps = context.settings.breakdown_stop, context.settings.reps
    system = closed_loop(context.scenario, context.fmu_dir, "idapbc").with_experiment(stop=stop)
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
    out = {k: BreakdownRow(summary([r.loop_us for r, _ in pairs]),
                           summary([(r.loop - f.loop) / r.steps * 1e6 for r, f in pairs]),
                           summary([r.loop / f.loop for r, f in pairs]),
                           summary([r.total - r.loop for r, _ in pairs]))
           for k, pairs in found.items()}
    for k, v in out.items():
        log(f"  {k:60s} loop {fmt(v.loop_us_per_step)} us/step, over (b) "
            f"{fmt(v.over_floor, 3)}")
    return Breakdown(stop, out)


SECTION = Section("breakdown", lambda s: "1b. breakdown of (a) - (b)", run)
