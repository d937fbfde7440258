"""Section 5: sweeps on Dask (issue 26): scaling from 1 to 2 workers, the sweep against a
bare process pool running the same task function on the same FMUs and against a loop of
`quadcosim run` subprocesses, one worker against the same runs in one plain process (the
per-run overhead), and a worker's memory over many runs."""

import concurrent.futures
import io
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from quadcosim.benchmarks.common import REPO, log
from quadcosim.benchmarks.section import Context, Section
from quadcosim.orchestrator.studies.scenarios import PAPER
from quadcosim.orchestrator.studies.sweep.cluster import Cluster
from quadcosim.orchestrator.studies.sweep.progress import Progress
from quadcosim.orchestrator.studies.sweep.runner import run_sweep
from quadcosim.orchestrator.studies.sweep.spec import SweepSpec, build_spec
from quadcosim.orchestrator.studies.sweep.task import Task, run_task

MEMORY_STOP = 0.5  # s simulated per run of the memory loop: many runs, little stepping
# The sweep and the pool take turns, in alternating order, this many times: this host's pace
# drifts by 10 % from one 10 s stretch to the next, more than the difference measured.
POOL_ROUNDS = 3


@dataclass
class Throughput:
    """One way of doing the sweep's runs: its workers, runs, wall time (start-up of the
    cluster or pool included) and runs per second; for the sweep also the wall time with the
    cluster up (its start-up and close left out)."""

    how: str
    workers: int
    runs: int
    wall_s: float
    runs_per_s: float
    running_s: float | None = None


@dataclass
class WorkerMemory:
    """A worker's resident memory along `runs` short runs of the task function in one fresh
    process, and its module search path at the end."""

    runs: int
    stop_s: float
    rss_mb_after_first: float
    rss_mb_after_10: float
    rss_mb_at_half: float
    rss_mb_at_end: float
    sys_path_entries: int


@dataclass
class PoolRound:
    """The sweep on 2 workers and the bare pool of 2, one right after the other."""

    sweep: Throughput
    pool: Throughput

    @property
    def sweep_over_pool(self) -> float:
        """The sweep's throughput with the cluster up over the pool's (its start-up, a tenth
        of the cluster's, included)."""
        return self.sweep.runs / self.sweep.running_s / self.pool.runs_per_s

    @property
    def sweep_over_pool_with_start_up(self) -> float:
        """The same with the cluster's start-up and close: paid once per sweep."""
        return self.sweep.runs_per_s / self.pool.runs_per_s


@dataclass
class Sweep:
    """Section 5: the throughputs, the same runs one after the other in one plain process
    (the yardstick of the per-run overhead), and a worker's memory."""

    runs: int
    stop_s: float
    sweep_1_worker: Throughput
    sweep_2_workers: Throughput
    pool_rounds: list[PoolRound]
    quadcosim_run_loop: Throughput
    plain_process: Throughput
    memory: WorkerMemory

    @property
    def efficiency_2_workers(self) -> float:
        """Speed-up of 2 workers over 1, over 2."""
        return self.sweep_2_workers.runs_per_s / self.sweep_1_worker.runs_per_s / 2

    @property
    def sweep_over_pool(self) -> float:
        """The median over the rounds of the sweep's throughput with the cluster up over the
        bare pool's: what the sweep costs per run beyond a pool."""
        return statistics.median(r.sweep_over_pool for r in self.pool_rounds)

    @property
    def sweep_over_pool_with_start_up(self) -> float:
        """The same with the cluster's start-up and close: paid once per sweep."""
        return statistics.median(r.sweep_over_pool_with_start_up for r in self.pool_rounds)

    @property
    def overhead_per_run(self) -> float:
        """One worker's wall time for the runs with the cluster up over the same runs' in one
        plain process (the task function in a loop), minus 1: what scheduling, the worker's
        threads and the rows' way back add to each run."""
        return self.sweep_1_worker.running_s / self.plain_process.wall_s - 1

    @property
    def sweep_over_run_loop(self) -> float:
        """The sweep's throughput over a loop of `quadcosim run` subprocesses."""
        return self.sweep_2_workers.runs_per_s / self.quadcosim_run_loop.runs_per_s

    @property
    def rss_growth_mb(self) -> float:
        """A worker's RSS growth over the second half of the memory loop: the allocator's
        warm-up (its arenas filling over the first few hundred runs) left out."""
        return self.memory.rss_mb_at_end - self.memory.rss_mb_at_half


def run(context: Context) -> Sweep:
    """The section's runs.

    Parameters
    ----------
    context : Context
        The run's settings (sweep_runs, sweep_stop, sweep_memory_runs) and FMUs.

    Returns
    -------
    Sweep
    """
    s = context.settings
    spec = build_spec({"controller": "idapbc", "stop_time": s.sweep_stop,
                       "seeds": s.sweep_runs}, context.fmu_dir)
    one, two = _sweep(spec, 1, context.scratch), _sweep(spec, 2, context.scratch)
    log(f"  sweep: {one.runs_per_s:.3f} runs/s on 1 worker, {two.runs_per_s:.3f} on 2")
    rounds = [_pool_round(spec, context.scratch, pool_first=i % 2 == 1)
              for i in range(POOL_ROUNDS)]
    log("  sweep over the bare pool: " + ", ".join(f"{r.sweep_over_pool:.3f}" for r in rounds))
    loop = _run_loop(spec, min(4, s.sweep_runs), context.scratch)
    memory = _worker_memory(context.fmu_dir, s.sweep_memory_runs)
    return Sweep(s.sweep_runs, s.sweep_stop, one, two, rounds, loop, _plain_process(spec),
                 memory)


def _pool_round(spec: SweepSpec, scratch: Path, pool_first: bool) -> PoolRound:
    if pool_first:
        pool = _pool(spec, 2)
        return PoolRound(_sweep(spec, 2, scratch), pool)
    sweep = _sweep(spec, 2, scratch)
    return PoolRound(sweep, _pool(spec, 2))


def _sweep(spec: SweepSpec, workers: int, scratch: Path) -> Throughput:
    """The sweep on an embedded cluster of `workers` single-threaded processes."""
    with tempfile.TemporaryDirectory(dir=scratch) as out:
        start = time.perf_counter()
        outcome = run_sweep(spec, Path(out), Cluster(workers=workers), echo=lambda _t: None,
                            progress=Progress(spec.run_count(), stream=io.StringIO()))
        wall = time.perf_counter() - start
    runs = outcome.runs_this_session
    return Throughput("sweep", workers, runs, wall, runs / wall, outcome.running_s)


def _tasks(spec: SweepSpec) -> list[Task]:
    return [Task(r, str(PAPER), str(spec.fmu_dir.resolve()), spec.overrides(r),
                 spec.stop_time, None) for r in spec.runs()]


def _pool(spec: SweepSpec, workers: int) -> Throughput:
    """The same tasks through a bare ProcessPoolExecutor, its start-up timed as the
    cluster's is."""
    tasks = _tasks(spec)
    start = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(workers) as pool:
        rows = list(pool.map(run_task, tasks))
    wall = time.perf_counter() - start
    return Throughput("ProcessPoolExecutor", workers, len(rows), wall, len(rows) / wall)


def _run_loop(spec: SweepSpec, runs: int, scratch: Path) -> Throughput:
    """`quadcosim run --quiet --set ...` once per run, one after the other."""
    chosen = list(spec.runs())[:runs]
    with tempfile.TemporaryDirectory(dir=scratch) as out:
        start = time.perf_counter()
        for run in chosen:
            sets = [a for k, v in spec.overrides(run).items() for a in ("--set", f"{k}={v}")]
            subprocess.run([sys.executable, "-m", "quadcosim", "run", "--quiet", "--stop-time",
                            str(spec.stop_time), "--controller", run.controller, *sets,
                            "--fmu-dir", str(spec.fmu_dir), "--output", f"{out}/{run.run_id}"],
                           check=True, cwd=REPO, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - start
    return Throughput("quadcosim run loop", 1, len(chosen), wall, len(chosen) / wall)


def _plain_process(spec: SweepSpec) -> Throughput:
    """The sweep's runs one after the other through the task function in one fresh process,
    timed there (the process's start-up left out, as the cluster's is)."""
    with concurrent.futures.ProcessPoolExecutor(1) as pool:
        wall = pool.submit(_timed_loop, _tasks(spec)).result()
    runs = spec.run_count()
    return Throughput("one plain process", 1, runs, wall, runs / wall)


def _timed_loop(tasks: list[Task]) -> float:
    start = time.perf_counter()
    for task in tasks:
        run_task(task)
    return time.perf_counter() - start


def _worker_memory(fmu_dir: Path, runs: int) -> WorkerMemory:
    spec = build_spec({"controller": "idapbc", "stop_time": MEMORY_STOP, "seeds": runs},
                      fmu_dir)
    with concurrent.futures.ProcessPoolExecutor(1) as pool:
        rss, path_entries = pool.submit(_rss_along, _tasks(spec)).result()
    return WorkerMemory(runs, MEMORY_STOP, rss[0], rss[min(9, runs - 1)], rss[runs // 2 - 1],
                        rss[-1], path_entries)


def _rss_along(tasks: list[Task]) -> tuple[list[float], int]:
    """RSS in MB after each task, run one after the other in this process."""
    rss = []
    for task in tasks:
        run_task(task)
        rss.append(_rss_mb())
    return rss, len(sys.path)


def _rss_mb() -> float:
    try:
        with open("/proc/self/statm") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:  # no /proc: the peak, which a flat RSS keeps flat too
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


SECTION = Section("sweep", lambda s: f"5. sweeps on Dask: {s.sweep_runs} runs of "
                  f"{s.sweep_stop:g} s on 1 and 2 workers, {POOL_ROUNDS} rounds against a bare "
                  "pool, a run loop; a "
                  f"worker's memory over {s.sweep_memory_runs} runs", run)
