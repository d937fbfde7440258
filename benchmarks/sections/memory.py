"""Section 4: peak memory of 100 s and (when they fit) 1000 s runs, streaming and in-memory,
each in its own process (memory_child.py), all at once; quadcosim's Jacobi runs of the paper
loop, the reference for (d) and (e), ride along."""

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from quadcosim.benchmarks.common import CONTROLLERS, log
from quadcosim.benchmarks.section import Context, Section
from quadcosim.benchmarks.sections.growth import Growth
from quadcosim.benchmarks.serial import from_dict

# How much slower each of two CPU-bound processes runs beside the other than alone on a
# 2-core machine (docs/performance.md, "How long it takes").
PARALLEL_SLOWDOWN = 1.3
LONG_STEPS = 1_000_000  # a 1000 s run at 1 ms
ALONGSIDE_S = 20.0  # s: the 100 s and Jacobi runs that go along with the 1000 s ones


@dataclass
class MemoryRun:
    """One child's report (memory_child.py) and its exit: peak RSS as VmHWM of the run's
    process (after the run, and after reading the in-memory data) and of its CSV writer, RSS
    before and along the run ([simulated s, kB] pairs), the run's size and end state."""

    status: str
    stop: float
    in_memory: bool
    controller: str
    steps: int
    rows: int
    wall_s: float
    rss_before_run_kb: int
    peak_rss_run_kb: int
    peak_rss_with_array_kb: int | None
    ru_maxrss_kb: int
    writer_peak_rss_kb: int
    rss_samples_kb: list[tuple[float, int]]
    csv_bytes: int
    algorithm: str
    final_state: list[float]
    exit_code: int
    wait4_ru_maxrss_kb: int


@dataclass
class LongRuns:
    """Whether the 1000 s runs were included, and why."""

    included: bool
    why: str


@dataclass
class Memory:
    """Section 4: the decision on the 1000 s runs, and every child's report by label
    (stream_100, memory_100, stream_1000, memory_1000, jacobi_<controller>)."""

    long_runs: LongRuns
    runs: dict[str, MemoryRun]


def run(context: Context) -> Memory:
    """The memory runs, the 1000 s ones if `settings.long` (or the budget) lets them in.

    Parameters
    ----------
    context : Context
        The run's settings, FMUs, the growth section's results and the start time.

    Returns
    -------
    Memory
    """
    s = context.settings
    long, why = decide_long(s.long, s.budget, context.results.growth,
                            time.perf_counter() - context.started)
    log(f"  1000 s runs: {'yes' if long else 'no'} ({why})")
    return Memory(LongRuns(long, why), memory_runs(context.fmu_dir, long, s.stop))


def decide_long(long: str, budget: float, growth: Growth | None, elapsed: float
                ) -> tuple[bool, str]:
    """Whether to run the 1000 s memory runs, and why.

    Parameters
    ----------
    long : str
        --long: 'yes', 'no' or 'auto' (only if the run then stays within `budget`).
    budget : float
        s the whole benchmark may take.
    growth : Growth or None
        Section 3, whose longest runs give the latest speed (the VM's drifts over minutes).
    elapsed : float
        s since the benchmark started.

    Returns
    -------
    tuple of (bool, str)
    """
    if long != "auto":
        return long == "yes", f"--long {long}"
    rows = growth.stop_time.rows
    estimate = LONG_STEPS * rows[max(rows)].steady_us_per_step.median * 1e-6 * PARALLEL_SLOWDOWN
    estimate += ALONGSIDE_S
    if elapsed + estimate <= budget:
        return True, (f"fit the {budget:g} s budget: {elapsed:.0f} s so far + about "
                      f"{estimate:.0f} s for them")
    return False, (f"skipped: {elapsed:.0f} s so far + about {estimate:.0f} s for them would "
                   f"exceed the {budget:g} s budget; run with --long yes")


def memory_runs(fmu_dir: Path, long: bool, jacobi_stop: float) -> dict[str, MemoryRun]:
    """All child processes at once (the 1000 s runs take one core each); peak RSS comes from the
    child itself and from os.wait4's rusage of that child. The two Jacobi runs of the paper loop
    (the reference for d and e) ride along: their outputs are used, not their timing.

    Parameters
    ----------
    fmu_dir : Path
        The FMUs.
    long : bool
        Include the 1000 s runs.
    jacobi_stop : float
        The Jacobi runs' horizon (section 1's) [s].

    Returns
    -------
    dict
        Label -> its child's report.

    Raises
    ------
    RuntimeError
        A child failed before reporting or its run did not complete (the others are killed).
    """
    child = [sys.executable, "-m", "quadcosim.benchmarks.memory_child", "--fmus", str(fmu_dir)]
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


def memory_results(procs: dict[int, tuple[str, subprocess.Popen]]) -> dict[str, MemoryRun]:
    """Each child's report as it exits (popped from `procs`), with wait4's rusage of it.

    Parameters
    ----------
    procs : dict
        pid -> (label, the child).

    Returns
    -------
    dict
        Label -> report, in the order the children exited.

    Raises
    ------
    RuntimeError
        A child exited before reporting, or its run did not complete.
    """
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
        report = from_dict(MemoryRun, {**data, "exit_code": p.returncode,
                                       "wait4_ru_maxrss_kb": usage.ru_maxrss})
        results[label] = report
        note = "" if p.returncode == 0 else f"  (exit code {p.returncode} after reporting)"
        log(f"  {label}: peak RSS {report.peak_rss_run_kb / 1024:6.1f} MB "
            f"(wait4 {usage.ru_maxrss / 1024:6.1f} MB), {report.wall_s:6.1f} s wall{note}")
    return results


SECTION = Section("memory", lambda s: "4. memory (and the Jacobi reference runs for d and e), "
                  "concurrently", run)
