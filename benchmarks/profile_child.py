"""cProfile of one quadcosim run (run_system, as `quadcosim run` does) in a fresh process, for
the benchmark (sections/profile.py): prints the top functions by tottime as one JSON line.

    python -m quadcosim.benchmarks.profile_child --fmus fmus --controller idapbc --stop 5
                                                 [--top 15]
"""

import argparse
import cProfile
import json
import pstats
import re
import shutil
import tempfile
from pathlib import Path

from quadcosim.benchmarks.common import REPO
from quadcosim.orchestrator.engine.fmu import end_process
from quadcosim.orchestrator.studies.run import run_system
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario

BUNDLED = re.compile(r"qcs_[0-9a-f]{10}_(plant|controllers|fmu_wrappers)_(\w+)\.py$")


def readable(filename: str) -> str:
    """An FMU's bundled module (qcs_<digest>_plant_dynamics.py in an unzip folder) as the
    project file it was made from; repository paths relative; others by base name."""
    m = BUNDLED.search(filename)
    if m:
        return f"{m[1]}/{m[2]}.py (in the FMU)"
    try:
        return str(Path(filename).resolve().relative_to(REPO))
    except ValueError:
        return Path(filename).name if filename.startswith("/") else filename


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--fmus", type=Path, required=True)
    parser.add_argument("--controller", default="idapbc")
    parser.add_argument("--stop", type=float, default=5.0)
    parser.add_argument("--top", type=int, default=15)
    args = parser.parse_args()
    system = closed_loop(load_scenario(), args.fmus, args.controller).with_experiment(
        stop=args.stop)
    out = Path(tempfile.mkdtemp(prefix="qcs_bench_prof_"))
    profiler = cProfile.Profile()
    try:
        profiler.enable()
        outcome = run_system(system, out)
        profiler.disable()
    finally:
        shutil.rmtree(out, ignore_errors=True)
    stats = pstats.Stats(profiler)
    steps = system.experiment.steps
    rows = []
    for (filename, line, function), (_, ncalls, tottime, cumtime, _) in sorted(
            stats.stats.items(), key=lambda item: -item[1][2])[:args.top]:
        rows.append({"function": f"{readable(filename)}:{line}({function})", "ncalls": ncalls,
                     "tottime_s": tottime, "cumtime_s": cumtime,
                     "tottime_share": tottime / stats.total_tt if stats.total_tt else 0.0,
                     "tottime_us_per_step": tottime / steps * 1e6})
    print(json.dumps({"stop_s": args.stop, "controller": args.controller, "steps": steps,
                      "status": outcome.result.status,
                      "total_s_under_profiler": stats.total_tt, "top": rows}))


if __name__ == "__main__":
    main()
    end_process(0)  # the report is out; skip the teardown (orchestrator.engine.fmu.end_process)
