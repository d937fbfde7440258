"""Section: the paper closed loop on the FMI 3.0 blocks (fmus/fmi3/) beside the same loop on
the FMI 2.0 ones, through the same master (Gauss-Seidel, every output recorded in memory every
10 ms), the same horizon as section 1; the two must record the same rows bit for bit."""

import gc
import time
from dataclasses import dataclass

from quadcosim.benchmarks.common import CONTROLLERS, log
from quadcosim.benchmarks.loops import LoopClock
from quadcosim.benchmarks.section import Context, Section
from quadcosim.benchmarks.stats import Summary, summary
from quadcosim.orchestrator.engine.master import Master, Observer
from quadcosim.orchestrator.studies.scenarios import FMI3_FOLDER, closed_loop

VERSIONS = ("2.0", "3.0")


class KeptRows(Observer):
    """The recorded rows, for the equality check."""

    def start(self, system, columns) -> None:
        self.rows: list[list] = []

    def record(self, row) -> None:
        self.rows.append(row)


@dataclass
class VersionFigures:
    """One FMI version's runs of one controller.

    Parameters
    ----------
    us_per_step : Summary
        The whole Master.run call (load, instantiate, initialize, simulate, free) per step.
    loop_us_per_step : Summary
        The stepping loop alone (first to last recorded row) per step.
    steps : int
        Communication steps of a run.
    """

    us_per_step: Summary
    loop_us_per_step: Summary
    steps: int


@dataclass
class Fmi3Loop:
    """Both versions of one controller's loop, and whether they recorded the same rows."""

    versions: dict[str, VersionFigures]
    loop_ratio: Summary  # FMI 3.0 / FMI 2.0 loop time, paired by repetition
    identical: bool


@dataclass
class Fmi3Columns:
    """Per controller; None where fmus/fmi3/ is missing (make fmus builds it)."""

    controllers: dict[str, Fmi3Loop] | None
    note: str


def _timed(system) -> tuple[float, float, int, list[list]]:
    """(whole call s, loop s, steps, rows) of one run."""
    clock, rows = LoopClock(), KeptRows()
    gc.collect()
    started = time.perf_counter()
    result = Master(system).run([clock, rows])
    total = time.perf_counter() - started
    if not result.ok:
        raise RuntimeError(f"the FMI {system.name} loop failed: {result.message}")
    return total, clock.marks[-1] - clock.marks[0], result.steps, rows.rows


def run(context: Context) -> Fmi3Columns:
    """Both versions of both controllers, repetitions taking turns.

    Parameters
    ----------
    context : Context
        The run's settings, scenario and FMUs.

    Returns
    -------
    Fmi3Columns

    Raises
    ------
    RuntimeError
        A run failed.
    """
    s, scenario = context.settings, context.scenario
    folders = {"2.0": context.fmu_dir, "3.0": context.fmu_dir / FMI3_FOLDER}
    if not any(folders["3.0"].glob("*.fmu")):
        return Fmi3Columns(None, f"no FMUs in {folders['3.0']} (make fmus builds them)")
    out = {}
    for c in CONTROLLERS:
        systems = {v: closed_loop(scenario, folders[v], c).with_experiment(stop=s.stop)
                   for v in VERSIONS}
        for v in VERSIONS:  # untimed: the first instance of an FMU imports its modules
            _timed(systems[v].with_experiment(stop=0.05))
        runs: dict[str, list] = {v: [] for v in VERSIONS}
        for rep in range(s.reps):
            for v in VERSIONS:
                runs[v].append(_timed(systems[v]))
                total, loop, steps, _ = runs[v][-1]
                log(f"  rep {rep + 1} {c:12s} FMI {v} {total / steps * 1e6:7.1f} us/step, "
                    f"loop {loop / steps * 1e6:7.1f}")
        out[c] = Fmi3Loop(
            versions={v: VersionFigures(summary([r[0] / r[2] * 1e6 for r in runs[v]]),
                                        summary([r[1] / r[2] * 1e6 for r in runs[v]]),
                                        runs[v][0][2]) for v in VERSIONS},
            loop_ratio=summary([b[1] / a[1] for a, b in zip(runs["2.0"], runs["3.0"])]),
            identical=all(a[3] == b[3] for a, b in zip(runs["2.0"], runs["3.0"])))
        if not out[c].identical:
            log(f"  WARNING {c}: the FMI 3.0 loop did not record the FMI 2.0 loop's rows")
    return Fmi3Columns(out, "fmus/ and fmus/fmi3/ of make fmus")


SECTION = Section("fmi3", lambda s: f"FMI 3.0 beside FMI 2.0, {s.stop:g} s at 1 ms", run)
