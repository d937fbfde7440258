"""One quadcosim run in a fresh process, for the peak-memory measurement of the benchmark
(sections/memory.py).

    python -m quadcosim.benchmarks.memory_child --fmus fmus --controller idapbc --stop 1000
                                                [--in-memory] [--algorithm jacobi]

Runs the paper scenario with run_system (results.csv streamed into a temporary folder, or also
kept in memory with --in-memory) and prints one JSON line: peak RSS (ru_maxrss and VmHWM), RSS
before the run, RSS sampled along the run, wall time, steps, rows and the plant state at the
stop time. Imports only what the run needs, so the baseline is quadcosim's own.
"""

import argparse
import json
import resource
import shutil
import signal
import tempfile
import time
from pathlib import Path

# Ctrl-C is the benchmark's to answer (it stops its children): no traceback from here.
signal.signal(signal.SIGINT, signal.SIG_IGN)

from quadcosim.orchestrator.engine.fmu import end_process  # noqa: E402
from quadcosim.orchestrator.engine.master import Observer  # noqa: E402
from quadcosim.orchestrator.studies.run import run_system  # noqa: E402
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario  # noqa: E402
from quadcosim.plant.signals import STATE  # noqa: E402


def status_kb(field: str, pid: str = "self") -> int:
    """A 'VmRSS'/'VmHWM' line of /proc/<pid>/status, in kB (-1: gone or not there)."""
    try:
        lines = Path(f"/proc/{pid}/status").read_text().splitlines()
    except OSError:
        return -1
    for line in lines:
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return -1


def children_peak_kb() -> int:
    """The largest VmHWM among this process's children (the results.csv writer). Read from
    /proc while they run: their ru_maxrss would count the pages they held between fork and
    exec, this process's own."""
    try:
        pids = [pid for task in Path("/proc/self/task").iterdir()
                for pid in (task / "children").read_text().split()]
    except OSError:  # a kernel without /proc/<pid>/task/<tid>/children
        return -1
    return max((status_kb("VmHWM", pid) for pid in pids), default=-1)


class RssSampler(Observer):
    """VmRSS, and the children's peak, every `every` recorded rows (10 s simulated by default)
    and at the last row (sampled in `record`: by `finish` the writer has exited)."""

    def __init__(self, every: int = 1000) -> None:
        self.every, self.samples, self.n, self.children_peak = every, [], 0, -1

    def start(self, system, columns) -> None:
        x = system.experiment
        self.last_row = x.stop - 0.5 * x.step  # the time of the last row, with room to round

    def record(self, row) -> None:
        if self.n % self.every == 0 or row[0] >= self.last_row:
            self.samples.append((row[0], status_kb("VmRSS")))
            self.children_peak = max(self.children_peak, children_peak_kb())
        self.n += 1


def last_state(csv: Path) -> list[float]:
    """The plant state in the last row of results.csv (reads the header and the tail only)."""
    with csv.open("rb") as f:
        header = f.readline().decode().strip().split(",")
        f.seek(max(0, csv.stat().st_size - 65536))
        last = f.read().decode().strip().splitlines()[-1].split(",")
    return [float(last[header.index(f"plant.{n}")]) for n in STATE]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--fmus", type=Path, required=True)
    parser.add_argument("--controller", default="idapbc")
    parser.add_argument("--stop", type=float, required=True)
    parser.add_argument("--in-memory", action="store_true")
    parser.add_argument("--algorithm", default="gauss-seidel")
    args = parser.parse_args()
    system = closed_loop(load_scenario(), args.fmus, args.controller).with_experiment(
        stop=args.stop)
    out = Path(tempfile.mkdtemp(prefix="qcs_bench_mem_"))
    try:
        before = status_kb("VmRSS")
        sampler = RssSampler()
        t0 = time.perf_counter()
        outcome = run_system(system, out, args.algorithm, 0.01, keep_in_memory=args.in_memory,
                             observers=[sampler])
        wall = time.perf_counter() - t0
        peak_run = status_kb("VmHWM")
        csv_bytes = (out / "results.csv").stat().st_size
        final_state = last_state(out / "results.csv")
        rows = len(outcome.memory.rows) if outcome.memory else sampler.n
        peak_array = None
        if args.in_memory:
            data = outcome.data  # what a user of keep_in_memory reads: the structured array
            peak_array = status_kb("VmHWM")
            del data
    finally:
        shutil.rmtree(out, ignore_errors=True)
    print(json.dumps({
        "status": outcome.result.status, "stop": args.stop, "in_memory": args.in_memory,
        "controller": args.controller, "steps": outcome.result.steps, "rows": rows,
        "wall_s": wall, "rss_before_run_kb": before, "peak_rss_run_kb": peak_run,
        "peak_rss_with_array_kb": peak_array,
        "ru_maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
        "writer_peak_rss_kb": sampler.children_peak,
        "rss_samples_kb": sampler.samples, "csv_bytes": csv_bytes, "algorithm": args.algorithm,
        "final_state": final_state,
    }))


if __name__ == "__main__":
    main()
    end_process(0)  # the report is out; skip the teardown (orchestrator.engine.fmu.end_process)
