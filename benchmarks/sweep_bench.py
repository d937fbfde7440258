"""The sweep benchmark of issue 26: scaling, overhead against a bare process pool and against
`quadcosim run` subprocesses, and a worker's memory over many runs.

    make bench-sweep                  # = .venv/bin/python benchmarks/sweep_bench.py
    python benchmarks/sweep_bench.py --runs 16 --stop-time 20 --memory-runs 500

Sections:
 1. throughput (runs per second) of the same sweep on an embedded cluster of 1 and of 2
    workers: the speed-up and the efficiency (speed-up / workers);
 2. the same runs through a bare concurrent.futures.ProcessPoolExecutor of 2 processes calling
    the same task function: the sweep's overhead beyond a pool; and a loop of `quadcosim run`
    subprocesses (one process, FMUs loaded and unpacked per run): the ratio;
 3. a worker's resident memory (RSS) after each of `--memory-runs` short runs in one process.
Writes benchmarks/sweep_results.json and benchmarks/sweep_results.md.
"""

import argparse
import concurrent.futures
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quadcosim.orchestrator.studies.scenarios import PAPER
from quadcosim.orchestrator.studies.sweep.runner import Cluster, Task, run_sweep, run_task
from quadcosim.orchestrator.studies.sweep.spec import build_spec

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def spec_of(runs: int, stop: float, fmu_dir: Path):
    return build_spec({"controller": "idapbc", "stop_time": stop, "seeds": runs}, fmu_dir)


def sweep_throughput(spec, workers: int) -> dict:
    """Runs per second of the whole sweep, the cluster's start-up included."""
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        outcome = run_sweep(spec, Path(out), Cluster(workers=workers), echo=lambda _t: None)
        wall = time.perf_counter() - start
        rows = (Path(out) / "runs.csv").read_text().count("\n") - 1
    return {"workers": workers, "runs": rows, "wall_s": wall, "runs_per_s": rows / wall,
            "running_s": outcome.running_s, "runs_per_s_cluster_up": rows / outcome.running_s}


def tasks_of(spec) -> list[Task]:
    return [Task(r, str(PAPER), str(spec.fmu_dir.resolve()), spec.overrides(r),
                 spec.stop_time, None) for r in spec.runs()]


def pool_throughput(spec, workers: int) -> dict:
    """The same tasks through a bare process pool, its start-up timed as the sweep's
    cluster's is."""
    tasks = tasks_of(spec)
    start = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(workers) as pool:
        rows = list(pool.map(run_task, tasks))
    wall = time.perf_counter() - start
    return {"workers": workers, "runs": len(rows), "wall_s": wall, "runs_per_s": len(rows) / wall}


def subprocess_throughput(spec, runs: int) -> dict:
    """`quadcosim run --quiet --set ...` once per run, one after the other."""
    chosen = list(spec.runs())[:runs]
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        for run in chosen:
            sets = [a for k, v in spec.overrides(run).items() for a in ("--set", f"{k}={v}")]
            subprocess.run([sys.executable, "-m", "quadcosim", "run", "--quiet", "--stop-time",
                            str(spec.stop_time), "--controller", run.controller, *sets,
                            "--fmu-dir", str(spec.fmu_dir), "--output", f"{out}/{run.run_id}"],
                           check=True, cwd=ROOT)
        wall = time.perf_counter() - start
    return {"workers": 1, "runs": len(chosen), "wall_s": wall, "runs_per_s": len(chosen) / wall}


def memory_growth(fmu_dir: Path, runs: int) -> dict:
    """RSS after each short run of run_task in this process (the worker's loop)."""
    spec = build_spec({"controller": "idapbc", "stop_time": 0.5, "seeds": runs}, fmu_dir)
    rss = []
    for task in tasks_of(spec):
        run_task(task)
        rss.append(_rss_mb())
    return {"runs": runs, "rss_mb_after_first": rss[0], "rss_mb_after_10": rss[min(9, runs - 1)],
            "rss_mb_at_end": rss[-1], "sys_path_entries": len(sys.path)}


def _rss_mb() -> float:
    try:
        with open("/proc/self/statm") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--stop-time", type=float, default=20.0)
    parser.add_argument("--subprocess-runs", type=int, default=4)
    parser.add_argument("--memory-runs", type=int, default=500)
    parser.add_argument("--fmu-dir", type=Path, default=ROOT / "fmus")
    args = parser.parse_args()
    spec = spec_of(args.runs, args.stop_time, args.fmu_dir)
    results = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                           "load_average_at_start": os.getloadavg()},
               "runs": args.runs, "stop_time_s": args.stop_time}
    one, two = sweep_throughput(spec, 1), sweep_throughput(spec, 2)
    pool = pool_throughput(spec, 2)
    loop = subprocess_throughput(spec, args.subprocess_runs)
    results.update(sweep_1_worker=one, sweep_2_workers=two, process_pool_2=pool,
                   quadcosim_run_loop=loop,
                   speedup_2_workers=two["runs_per_s"] / one["runs_per_s"],
                   efficiency_2_workers=two["runs_per_s"] / one["runs_per_s"] / 2,
                   sweep_over_pool=two["runs_per_s"] / pool["runs_per_s"],
                   sweep_over_pool_cluster_up=two["runs_per_s_cluster_up"] / pool["runs_per_s"],
                   sweep_over_subprocess_loop=two["runs_per_s"] / loop["runs_per_s"],
                   memory=memory_growth(args.fmu_dir, args.memory_runs))
    (HERE / "sweep_results.json").write_text(json.dumps(results, indent=2) + "\n")
    (HERE / "sweep_results.md").write_text(_markdown(results))
    print((HERE / "sweep_results.md").read_text(), end="")
    return 0


def _markdown(r: dict) -> str:
    m = r["memory"]
    return "\n".join([
        "# Sweep benchmark", "",
        f"{r['runs']} runs of the paper loop (IDA-PBC, {r['stop_time_s']:g} s) on "
        f"{r['machine']['cpus']} CPUs, load average at the start "
        f"{r['machine']['load_average_at_start'][0]:.2f}. Wall times include the start-up of "
        "the cluster or pool.", "",
        "| how | workers | runs/s | wall [s] |", "|---|---:|---:|---:|",
        *(f"| {name} | {x['workers']} | {x['runs_per_s']:.3f} | {x['wall_s']:.1f} |"
          for name, x in (("sweep", r["sweep_1_worker"]), ("sweep", r["sweep_2_workers"]),
                          ("ProcessPoolExecutor", r["process_pool_2"]),
                          ("quadcosim run loop", r["quadcosim_run_loop"]))), "",
        f"- speed-up of 2 workers over 1: {r['speedup_2_workers']:.2f} (efficiency "
        f"{r['efficiency_2_workers']:.2f})",
        f"- sweep / bare pool throughput: {r['sweep_over_pool']:.3f} (with the cluster's "
        f"start-up and close left out: {r['sweep_over_pool_cluster_up']:.3f})",
        f"- sweep / `quadcosim run` loop throughput: {r['sweep_over_subprocess_loop']:.1f}",
        f"- worker RSS over {m['runs']} runs: {m['rss_mb_after_first']:.1f} MB after the "
        f"first, {m['rss_mb_after_10']:.1f} after 10, {m['rss_mb_at_end']:.1f} at the end; "
        f"sys.path {m['sys_path_entries']} entries", ""])


if __name__ == "__main__":
    sys.exit(main())
