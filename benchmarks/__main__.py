"""The performance benchmark of issue 7: quadcosim against its floor and its peers, in one run.

    make bench                                   # after make fmus ssp
    python -m quadcosim.benchmarks --long yes    # always the two 1000 s memory runs
    python -m quadcosim.benchmarks --long no     # never (default auto: only if they fit)
    python -m quadcosim.benchmarks --reps 7 --peer-reps 3
    python -m quadcosim.benchmarks --quick       # a smoke run, into a temporary folder

Options out of range, an unusable output folder and missing FMUs are refused before anything
runs, all of them named at once (exit 2). Writes benchmarks/results.json and
benchmarks/results.md; a run that fails (exit 1) or is interrupted (exit 130) keeps the
sections before it in benchmarks/results.partial.json. The sections are listed in
quadcosim.benchmarks.results.SECTIONS.
"""

import argparse
import os
import sys
import tempfile
from pathlib import Path

from quadcosim.benchmarks.common import CONTROLLERS, PACKAGE_DIR, REPO, shown
from quadcosim.benchmarks.results import Settings
from quadcosim.benchmarks.runner import RaisingInterrupt, benchmark
from quadcosim.orchestrator.engine.system import Experiment
from quadcosim.orchestrator.studies.scenarios import (
    Scenario,
    ScenarioError,
    closed_loop,
    load_scenario,
)

COUNTS = ("reps", "peer_reps", "block_reps", "block_steps", "growth_reps", "stop_growth_reps",
          "sweep_runs", "sweep_memory_runs")
# simulated seconds
HORIZONS = ("stop", "breakdown_stop", "vehicle_stop", "profile_stop", "sweep_stop")


def main(argv: list[str] | None = None) -> int:
    """The command.

    Parameters
    ----------
    argv : list of str, optional
        The options (default: the command line).

    Returns
    -------
    int
        The exit code (argparse exits with 2 on bad options).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    scenario, problems = load_scenario_checked(args.fmus)
    problems += argument_problems(args, scenario.experiment.step if scenario else None)
    if problems:
        parser.error("\n  ".join(["cannot run:", *problems]))
    if args.quick:
        make_quick(args)
    if args.out is None:
        args.out = Path(tempfile.mkdtemp(prefix="qcs_bench_quick_")) if args.quick else PACKAGE_DIR
    fmu_dir = args.fmus.resolve()
    with RaisingInterrupt() as interrupt, \
            tempfile.TemporaryDirectory(prefix="qcs_bench_") as scratch:
        return benchmark(settings(args, fmu_dir), args.out, scenario, fmu_dir, Path(scratch),
                         interrupt)


def build_parser() -> argparse.ArgumentParser:
    """The options, with their defaults (those of `make bench`).

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = argparse.ArgumentParser(prog="python -m quadcosim.benchmarks",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--fmus", type=Path, default=REPO / "fmus")
    parser.add_argument("--stop", type=float, default=20.0, help="section 1 horizon [s]")
    # Three repetitions: (a) and (b) take turns within each run, so few repetitions suffice
    # (docs/performance.md, "How long it takes").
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
                        help="the 1000 s memory runs (streaming and in-memory, the longest "
                             "section): auto = only if the whole benchmark then stays within "
                             "--budget, judged from the speed of the growth section's 40 s runs")
    parser.add_argument("--budget", type=float, default=275.0,
                        help="seconds the benchmark may take when --long auto (default 275: "
                             "with the venv and the FMU builds, `make bench` from a fresh "
                             "clone then stays within about 5 minutes)")
    parser.add_argument("--sweep-runs", type=int, default=16,
                        help="runs of the sweep section's sweep (IDA-PBC over noise seeds)")
    parser.add_argument("--sweep-stop", type=float, default=20.0,
                        help="their horizon [s] (a paper run's length by default)")
    parser.add_argument("--sweep-memory-runs", type=int, default=500,
                        help="short runs along which a worker's memory is followed")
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
    args.sweep_runs, args.sweep_stop, args.sweep_memory_runs = 4, 2.0, 20


def settings(args: argparse.Namespace, fmu_dir: Path) -> Settings:
    """The options as the results record them."""
    return Settings(
        fmus=shown(fmu_dir), stop=args.stop, reps=args.reps, peer_reps=args.peer_reps,
        breakdown_stop=float(args.breakdown_stop), block_reps=args.block_reps,
        block_steps=args.block_steps, growth_reps=args.growth_reps,
        stop_growth_reps=args.stop_growth_reps, vehicle_stop=args.vehicle_stop,
        profile_stop=args.profile_stop, long=args.long, quick=args.quick, budget=args.budget,
        sweep_runs=args.sweep_runs, sweep_stop=args.sweep_stop,
        sweep_memory_runs=args.sweep_memory_runs)


def load_scenario_checked(fmu_dir: Path) -> tuple[Scenario | None, list[str]]:
    """The paper scenario, and why it cannot run with the FMUs in `fmu_dir` (both closed
    loops are built: each reads the FMUs it needs).

    Parameters
    ----------
    fmu_dir : Path
        The FMUs.

    Returns
    -------
    tuple of (Scenario or None, list of str)
        The scenario (None if it cannot be loaded) and every problem, each once.
    """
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
    be.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.
    step : float or None
        The scenario's communication step [s] (None: no scenario to check the horizons
        against).

    Returns
    -------
    list of str
    """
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


if __name__ == "__main__":
    sys.exit(main())
