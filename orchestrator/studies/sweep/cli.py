"""`quadcosim sweep` and `quadcosim sweep-report`: their options and what they do.

Kept here, not in cli/commands.py, which only adds these parsers and their handlers: a
handler turns the project's errors (SetupError: exit 2) into one line on stderr itself.
"""

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

from quadcosim.errors import SetupError
from quadcosim.fmu_wrappers.freshness import refuse_stale
from quadcosim.orchestrator.engine.inputs import assignment_argument, parse_value
from quadcosim.orchestrator.studies.scenarios import (
    DEFAULT_BLOCKS,
    FMI3_FOLDER,
    default_fmu_dir,
)
from quadcosim.orchestrator.studies.scenarios.blocks import parse_map_options
from quadcosim.orchestrator.studies.sweep.results import SWEEP
from quadcosim.orchestrator.studies.sweep.spec import (
    RUN_LIMIT,
    SweepSpecError,
    build_spec,
    load_spec_file,
    parse_vary,
)

EXAMPLES = {
    "sweep": """examples:
  quadcosim sweep --controller idapbc --stop-time 12 --vary plant.noise_seed=1,2,3,4 \\
      --output results/seeds
  quadcosim sweep --vary plant.x0=-3:3:11 --vary plant.y0=-3:3:11 --stop-time 20 \\
      --output results/basin                 # both laws, a 121-point grid each
  quadcosim sweep --controller idapbc,backstepping,mine/Mine.fmu --stop-time 12 \\
      --vary plant.tau_rotor=0,0.02 --output results/lag   # three laws, with a rotor lag
  quadcosim sweep my_sweep.json --workers 2 --output results/mine
  quadcosim sweep my_sweep.json --scheduler tcp://10.0.0.5:8786 --output results/mine
  quadcosim sweep --resume --output results/mine   # runs what an interrupted sweep misses
  quadcosim sweep --fmi 3 --vary plant.noise_seed=1,2 --output results/fmi3  # FMI 3.0 FMUs
(spec file, seeds, limits and files: docs/sweeps.md)""",
    "sweep-report": """examples:
  quadcosim sweep-report results/seeds    # figures, table.md/json, report.md in that folder""",
}


def add_commands(command: Callable[[str, str], argparse.ArgumentParser]) -> None:
    """Add the `sweep` and `sweep-report` subcommands through the CLI's `command(name, help)`
    (which makes a subparser)."""
    sweep = command("sweep", "run a study of many co-simulations (grid, Monte Carlo, gains) "
                    "on Dask: runs.csv, sweep.json, report")
    sweep.epilog = EXAMPLES["sweep"]
    sweep.add_argument("spec", nargs="?", type=Path, help="a sweep spec JSON file "
                       "(docs/sweeps.md); the options below add to it or replace its keys")
    sweep.add_argument("--controller", action="append", metavar="NAME|FILE.fmu,...",
                       help="the laws to run: idapbc, backstepping, both, or the path of a "
                       "controller FMU; several separated by commas, or repeated (default: "
                       "the spec's, else both)")
    sweep.add_argument("--scenario", type=Path, help="scenario JSON (default: the paper's)")
    for role, default in DEFAULT_BLOCKS.items():
        sweep.add_argument(f"--{role}", metavar="NAME|FILE.fmu", help=f"{role} of every run: "
                           f"{default} (default) or the path of a {role} FMU")
    sweep.add_argument("--map", action="append", default=[], metavar="BLOCK=FILE.json",
                       help="a mapping file fitting a block FMU's names to the loop's "
                       "(docs/your-controller.md; repeatable, one per block)")
    sweep.add_argument("--stop-time", type=float, help="stop time of every run in s")
    sweep.add_argument("--vary", action="append", default=[], metavar="INST.PARAM=VALUES",
                       type=assignment_argument,
                       help="v1,v2,... or start:stop:count (repeatable: a full grid)")
    sweep.add_argument("--set", action="append", default=[], metavar="INST.PARAM=VALUE",
                       type=assignment_argument,
                       help="a parameter fixed in every run (repeatable)")
    sweep.add_argument("--seeds", type=int, help="noise-seed replicates: N plant noise seeds "
                       "derived from --seed (docs/sweeps.md)")
    sweep.add_argument("--seed", type=int, help="the sweep's seed (default 0)")
    sweep.add_argument("--workers", type=int, help="worker processes of the embedded "
                       "LocalCluster (default: one per core)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask "
                       "cluster, e.g. tcp://127.0.0.1:8786, instead of an embedded one")
    sweep.add_argument("--resume", action="store_true", help="run only the runs missing "
                       "from --output (the same spec; with none given, the one recorded)")
    sweep.add_argument("--timeout", type=float, metavar="S", help="a run taking more than "
                       "S s of wall time is stopped and recorded as timeout")
    sweep.add_argument("--keep-trajectories", type=float, metavar="S", help="keep each run's "
                       "trajectory, one row every S s (rounded to a multiple of the output "
                       "interval), in OUTPUT/trajectories/run_<id>.csv (default: none)")
    sweep.add_argument("--yes-large", action="store_true", help=f"run a sweep of more than "
                       f"{RUN_LIMIT:,} runs")
    sweep.add_argument("--fmu-dir", type=Path, default=None, help="where the FMUs are "
                       "(default: the project's fmus/, or $QUADCOSIM_FMU_DIR)")
    sweep.add_argument("--fmi", choices=("2", "3"), default=None, help="FMI version of the "
                       f"paper loop's FMUs: 3 takes the FMI 3.0 set, the {FMI3_FOLDER}/ folder "
                       "of the FMU folder (default 2)")
    sweep.add_argument("--no-report", action="store_true", help="skip the analysis at the end "
                       "(quadcosim sweep-report DIR makes it later)")
    sweep.add_argument("--output", type=Path, required=True, help="the sweep's folder")

    report = command("sweep-report", "analyse a sweep's runs.csv: distributions, paired "
                     "differences, success rates, heatmaps, report.md")
    report.epilog = EXAMPLES["sweep-report"]
    report.add_argument("folder", type=Path, help="a folder written by quadcosim sweep")


def _spec_data(args: argparse.Namespace) -> dict:
    """The spec: the file's (or, resuming with none given, the recorded one), with the
    options merged in."""
    blocks = {role: getattr(args, role) for role in DEFAULT_BLOCKS if getattr(args, role)}
    mappings = {k: str(v) for k, v in parse_map_options(args.map).items()}
    given = (args.spec or args.vary or args.set or args.seeds is not None
             or args.seed is not None or args.controller or args.scenario
             or args.stop_time is not None or blocks or mappings)
    recorded = args.output / SWEEP
    if args.resume and not given:
        if not recorded.is_file():  # a mistyped folder would start a default sweep there
            raise SweepSpecError([f"--resume: {args.output} holds no sweep to resume (no "
                                  f"{SWEEP}); check the folder, or give the spec or options "
                                  "that start one"])
        return json.loads(recorded.read_text(encoding="utf-8"))["spec"]
    data = load_spec_file(args.spec) if args.spec else {}
    controllers = ",".join(args.controller) if args.controller else None
    options = {"controller": controllers, "stop_time": args.stop_time, "seeds": args.seeds,
               "seed": args.seed, "scenario": str(args.scenario) if args.scenario else None}
    data.update({k: v for k, v in options.items() if v is not None})
    data.update(blocks)
    if mappings:
        data["mapping"] = {**data.get("mapping", {}), **mappings}
    problems = []
    grid = dict(data.get("grid", {})) if isinstance(data.get("grid", {}), dict) else {}
    for name, values in parse_vary(args.vary).items():
        if name in grid:
            problems.append(f"{name} is in the spec file's grid and given by --vary; give it "
                            "once")
        grid[name] = values
    if grid:
        data["grid"] = grid
    fixed = dict(data.get("set", {})) if isinstance(data.get("set", {}), dict) else {}
    for item in args.set:
        name, eq, text = item.partition("=")
        if not eq or "." not in name:
            problems.append(f"--set {item!r}: write inst.param=value, e.g. --set plant.m=2.5")
            continue
        try:
            fixed[name.strip()] = parse_value(text)
        except ValueError as error:
            problems.append(f"--set {item!r}: {error}")
    if fixed:
        data["set"] = fixed
    if problems:
        raise SweepSpecError(problems)
    return data


def _option_problems(args: argparse.Namespace) -> list[str]:
    problems = []
    if args.workers is not None and args.workers < 1:
        problems.append(f"--workers {args.workers}: give at least 1")
    if args.workers is not None and args.scheduler:
        problems.append("--workers sizes the embedded cluster; with --scheduler the cluster's "
                        "own workers run the sweep (leave out one or the other)")
    if args.timeout is not None and not args.timeout > 0:
        problems.append(f"--timeout {args.timeout:g}: give a positive number of seconds")
    if args.keep_trajectories is not None and not args.keep_trajectories > 0:
        problems.append(f"--keep-trajectories {args.keep_trajectories:g}: give a positive "
                        "interval in seconds")
    if args.output.exists() and not args.output.is_dir():
        problems.append(f"--output {args.output} is a file; give a folder")
    return problems


def cmd_sweep(args: argparse.Namespace) -> int:
    """`quadcosim sweep`: validate everything, run, write, report; the exit code (the CLI's
    one handler of the error family reports a SweepSpecError, exit 2)."""
    from quadcosim.orchestrator.studies.sweep.cluster import Cluster
    from quadcosim.orchestrator.studies.sweep.provenance import sweep_fmus
    from quadcosim.orchestrator.studies.sweep.runner import run_sweep

    problems = _option_problems(args)
    spec = None
    fmu_dir = args.fmu_dir or default_fmu_dir()
    try:
        spec = build_spec(_spec_data(args), fmu_dir / FMI3_FOLDER if args.fmi == "3"
                          else fmu_dir, confirmed=args.yes_large)
    except SweepSpecError as error:
        problems += error.problems
    if problems:
        raise SweepSpecError(problems)
    refuse_stale([*spec.fmu_dir.glob("*.fmu"),
                  *sweep_fmus(spec.fmu_dir, spec.controllers, spec.blocks).values()])
    print(f"sweep: {spec.run_count():,} runs ({', '.join(spec.controllers)}; varied: "
          f"{', '.join(spec.varied) or 'nothing'}) into {args.output}/", file=sys.stderr)
    outcome = run_sweep(spec, args.output, Cluster(args.scheduler, args.workers), args.resume,
                        args.timeout, echo=lambda text: print(text, file=sys.stderr),
                        trajectory_every_s=args.keep_trajectories)
    counts = ", ".join(f"{n} {s}" for s, n in outcome.counts.items() if n)
    print(f"sweep: {counts or 'no runs'} in {args.output / 'runs.csv'} "
          f"({outcome.runs_this_session} runs in {outcome.wall_time_s:.1f} s, "
          f"{outcome.throughput:.2f} runs/s)", file=sys.stderr)
    if outcome.interrupted:
        print(f"interrupted; the runs so far are in {args.output}/runs.csv: run the same "
              "command with --resume to finish", file=sys.stderr)
        return 130
    if not args.no_report:
        _report(args.output)
    return 0


def _report(folder: Path) -> None:
    from quadcosim.orchestrator.studies.sweep.analysis import write_report

    for path in write_report(folder):
        print(f"wrote {path}", file=sys.stderr)


def cmd_sweep_report(args: argparse.Namespace) -> int:
    """`quadcosim sweep-report DIR`: the analysis of a sweep's folder; the exit code."""
    if not (args.folder / "runs.csv").is_file():
        raise SetupError(f"{args.folder} holds no runs.csv (a folder written by quadcosim "
                         "sweep)")
    _report(args.folder)
    return 0
