"""`quadcosim`: run, export, validate and inspect the study's co-simulations.

Exit codes: 0 success, 1 a run that failed (results so far are kept; a value an FMU itself
refuses at initialization, e.g. an inertia that is not positive definite, fails the run) or
`validate` found problems, 2 bad usage or a system that does not pass the static checks (e.g.
plant.m=-1, below the declared minimum, or plant.m=0, an end the FMU excludes; for export-ssp
also a value an FMU refuses at initialization), 128 + the signal when
interrupted (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP; docs/cli.md).
`export-ssp` and `validate` take each FMU through initialization with its parameters, so that
no SSP is written or called valid whose FMUs refuse those.
"""

import argparse
import logging
import os
import re
import signal
import sys
import tempfile
import traceback
from dataclasses import replace
from pathlib import Path

from fmpy.validation import validate_fmu

from quadcosim.advice import SSP_ADVICE, fmu_build_advice, make_advice
from quadcosim.errors import QuadcosimError, RunError, SetupError
from quadcosim.fmu_wrappers.freshness import refuse_stale
from quadcosim.orchestrator.engine.checks import (
    SystemCheckError,
    archive_problems,
    check_system,
    system_notes,
    unpack_problems,
)
from quadcosim.orchestrator.engine.fmu import (
    end_process,
    fmu_libraries_loaded,
    initialization_problems,
)
from quadcosim.orchestrator.engine.inputs import (
    assignment_argument,
    describe_os_error,
    file_problem,
)
from quadcosim.orchestrator.engine.inputs import parse_value as strict_value
from quadcosim.orchestrator.engine.interface import InterfaceError, read_interface
from quadcosim.orchestrator.engine.interrupts import last_stop_signal
from quadcosim.orchestrator.engine.master import Master, OutputIntervalError
from quadcosim.orchestrator.engine.schedule import ALGORITHMS
from quadcosim.orchestrator.engine.ssp import SspError, read_ssp_contents, write_ssp
from quadcosim.orchestrator.engine.system import Component, ParameterValue, System
from quadcosim.orchestrator.studies.metrics import SETTLED_AFTER, SETTLED_FOR
from quadcosim.orchestrator.studies.report import DEG_PER_RAD
from quadcosim.orchestrator.studies.run import Outcome, interactive, run_system
from quadcosim.orchestrator.studies.run_folder import (
    earlier_results,
    foreign_entries,
    shown,
    study_runs,
)
from quadcosim.orchestrator.studies.scenarios import (
    CONTROLLERS,
    DEFAULT_BLOCKS,
    FMI3_FOLDER,
    PAPER,
    Scenario,
    ScenarioError,
    closed_loop,
    controller_label,
    default_fmu_dir,
    load_scenario,
    mapping_problems,
)
from quadcosim.orchestrator.studies.scenarios.blocks import parse_map_options
from quadcosim.orchestrator.studies.sweep.cli import add_commands as add_sweep_commands
from quadcosim.orchestrator.studies.sweep.cli import cmd_sweep, cmd_sweep_report

EXAMPLES = {
    "run": """examples:
  quadcosim run                                   # the paper loop with IDA-PBC, 100 s
  quadcosim run --controller backstepping --stop-time 20
  quadcosim run --set plant.noise_std_lin=0 --set controller.kp_3=60
  quadcosim run fmus/paper_idapbc.ssp --algorithm jacobi
  quadcosim run --scenario my_scenario.json --output results/mine
  quadcosim run --controller theirs/Law.fmu --map controller=theirs/law_map.json
  quadcosim run --plant theirs/Quadrotor.fmu --map plant=theirs/plant_map.json
  quadcosim run --set plant.tau_rotor=0.02        # rotors lagging their commands by 20 ms""",
    "export-ssp": """examples:
  quadcosim export-ssp --controller idapbc -o fmus/paper_idapbc.ssp
  quadcosim export-ssp --controller backstepping --set plant.noise_std_lin=0 -o bs.ssp""",
    "validate": """examples:
  quadcosim validate                       # every FMU in fmus/ and both paper loops
  quadcosim validate fmus/QuadrotorPlant.fmu fmus/paper_idapbc.ssp""",
    "info": """examples:
  quadcosim info fmus/IdaPbcController.fmu
  quadcosim info fmus/paper_idapbc.ssp     # components, parameters, connection table""",
    "study": """examples:
  quadcosim study                          # both controllers, 100 s, results/paper/
  quadcosim study --stop-time 20 --set plant.noise_seed=2 --output results/seed2
  quadcosim study --fmi 3                  # the same study on the FMI 3.0 FMUs, fmus/fmi3/
  quadcosim study --set controller.kp_3=60 --set controller.c_1=3  # each to the controller
                                           # that has it (kp_3: IDA-PBC, c_1: backstepping)""",
    "new-controller": """examples:
  quadcosim new-controller my_law --dir mine   # mine/my_law.py and mine/test_my_law.py""",
    "build": """examples:
  quadcosim build mine/my_law.py -o mine      # mine/MyLaw.fmu""",
    "plot": """examples:
  quadcosim plot results/paper/idapbc      # redraw the figures of one earlier run
  quadcosim plot results/paper/idapbc results/paper/backstepping --output figs""",
    "animate": """examples:
  quadcosim animate results/paper -o flight.gif     # a study's runs, side by side
  quadcosim animate results/paper/idapbc --end 10 --fps 20 --duration 8 -o start.gif
  quadcosim animate results/paper/idapbc results/paper/backstepping --overlay -o both.mp4""",
}


class UsageError(SetupError):
    """A mistake on the command line (exit code 2)."""


def interrupted_status() -> int:
    """128 + the stop signal noted (130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP), as a
    shell reports a process that signal ended."""
    return 128 + (last_stop_signal() or signal.SIGINT)


def parse_value(text: str) -> ParameterValue:
    """inputs.parse_value, a misspelt number a UsageError (exit 2)."""
    try:
        return strict_value(text)
    except ValueError as error:
        raise UsageError(str(error)) from None


def parse_assignments(items: list[str]) -> dict[str, ParameterValue]:
    values, given = {}, {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or "." not in key:
            raise UsageError(f"--set {item!r}: write instance.parameter=value, "
                             "e.g. --set plant.m=2.5")
        if key.strip() in given:
            raise UsageError(f"--set {key.strip()} is given twice ({given[key.strip()]} and "
                             f"{value}); give it once")
        given[key.strip()] = value
        try:
            values[key.strip()] = parse_value(value)
        except UsageError as error:
            raise UsageError(f"--set {item!r}: {error}") from None
    return values


def path_argument(text: str) -> Path:
    """An argparse type: a path, but not the empty one ('' would mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path; give a file or folder name")
    return Path(text)


def controller_argument(text: str) -> str:
    """An argparse type: a built-in controller's name or the path of a controller .fmu."""
    if text in CONTROLLERS or text.lower().endswith(".fmu"):
        return text
    raise argparse.ArgumentTypeError(f"{text!r} is neither a built-in controller "
                                     f"({', '.join(sorted(CONTROLLERS))}) nor an .fmu path")


def controllers_argument(text: str) -> list[str]:
    """An argparse type: controllers separated by commas, each as `controller_argument`."""
    return [controller_argument(part.strip()) for part in text.split(",") if part.strip()]


def _add_system_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", type=path_argument, default=PAPER,
                   help="scenario JSON (default: the paper's, "
                        "orchestrator/studies/scenarios/paper.json)")
    p.add_argument("--controller", type=controller_argument, default=None,
                   metavar="NAME|FILE.fmu",
                   help=f"controller of the paper loop: {', '.join(sorted(CONTROLLERS))}, or "
                   "the path of a controller FMU (default: the scenario's, idapbc)")
    p.add_argument("--set", action="append", default=[], metavar="INSTANCE.PARAM=VALUE",
                   type=assignment_argument,
                   help="override a parameter (repeatable)")
    p.add_argument("--fmu-dir", type=path_argument, default=None,
                   help="where the built FMUs of the paper loop are (default: fmus)")
    _add_fmi_option(p)
    add_block_options(p)


def _add_fmi_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fmi", choices=("2", "3"), default=None,
                   help="FMI version of the paper loop's FMUs: 3 takes the FMI 3.0 set, "
                   f"the {FMI3_FOLDER}/ folder of the FMU folder (default 2)")


def fmu_dir_of(args: argparse.Namespace) -> Path | None:
    """--fmu-dir as given, or with --fmi 3 its FMI 3.0 set (default fmus/fmi3)."""
    if getattr(args, "fmi", None) != "3":
        return args.fmu_dir
    return (args.fmu_dir or default_fmu_dir()) / FMI3_FOLDER


def add_block_options(p: argparse.ArgumentParser) -> None:
    """--plant, --reference, --disturbance (a built-in name or an FMU path) and --map."""
    for role, default in DEFAULT_BLOCKS.items():
        p.add_argument(f"--{role}", metavar="NAME|FILE.fmu", default=None,
                       help=f"{role} of the paper loop: {default} (default) or the path of "
                       f"a {role} FMU with the loop's signal names (or a --map)")
    p.add_argument("--map", action="append", default=[], metavar="BLOCK=FILE.json",
                   help="a mapping file fitting a block FMU's names to the loop's "
                   "(docs/your-controller.md; repeatable, one per block)")


def block_choices(args: argparse.Namespace) -> tuple[dict[str, str], dict[str, Path]]:
    """The --plant/--reference/--disturbance choices given, and the --map files by block."""
    blocks = {role: getattr(args, role) for role in DEFAULT_BLOCKS if getattr(args, role)}
    return blocks, parse_map_options(args.map)


def _version() -> str:
    from quadcosim import __version__

    return __version__


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quadcosim", description="FMI co-simulation of the IDA-PBC vs. backstepping "
        "quadrotor study.", formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="commands: run, export-ssp, validate, info, study, plot, animate, "
        "new-controller, build, sweep, sweep-report "
        "(quadcosim CMD --help)")
    parser.add_argument("--verbose", action="store_true", help="debug logging, tracebacks")
    parser.add_argument("--version", action="version", version=f"quadcosim {_version()}")
    # Also after the command (`quadcosim run ... --verbose`), where the error hint leads users;
    # SUPPRESS: absent there, it leaves the value given before the command.
    verbose_too = argparse.ArgumentParser(add_help=False)
    verbose_too.add_argument("--verbose", action="store_true", default=argparse.SUPPRESS,
                             help="debug logging, tracebacks")
    sub = parser.add_subparsers(dest="command", required=True)

    def command(name: str, help_text: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help_text, description=help_text,
                              epilog=EXAMPLES.get(name), parents=[verbose_too],
                              formatter_class=argparse.RawDescriptionHelpFormatter)

    run = command("run", "co-simulate a system and write results.csv and summary.json")
    run.add_argument("system", nargs="?", type=path_argument, help="a .ssp or .ssd file "
                     "(default: the paper loop of --scenario)")
    _add_system_options(run)
    run.add_argument("--stop-time", type=float, help="stop time in s (default: scenario's, 100)")
    run.add_argument("--step", type=float, help="communication step in s (default 1e-3)")
    run.add_argument("--algorithm", choices=ALGORITHMS, default=None,
                     help="master algorithm (default: the one an .ssp written by quadcosim "
                     "records, else the scenario's, gauss-seidel)")
    run.add_argument("--output-interval", type=float, default=None,
                     help="recording interval in s, a multiple of the step (default 0.01)")
    run.add_argument("--output", type=path_argument, help="output folder (default: "
                     "results/<controller> for the paper scenario, else results/<system "
                     "name>, e.g. results/mine_idapbc)")
    run.add_argument("--quiet", action="store_true", help="no progress, no table")

    export = command("export-ssp", "write a paper loop as an SSP archive")
    _add_system_options(export)
    export.add_argument("-o", "--output", type=path_argument, required=True,
                        help="the .ssp to write")
    export.add_argument("--algorithm", choices=ALGORITHMS, default=None,
                        help="master algorithm recorded for `quadcosim run` (default: the "
                        "scenario's, gauss-seidel)")

    validate = command("validate", "validate FMUs and systems (fmpy, static checks, each FMU "
                       "initialized)")
    validate.add_argument("files", nargs="*", type=path_argument,
                          help=".fmu / .ssp / .ssd files")
    validate.add_argument("--fmu-dir", type=path_argument, default=None,
                          help="the FMUs to validate when no file is given (default: the "
                          "project's fmus/, or $QUADCOSIM_FMU_DIR)")
    _add_fmi_option(validate)

    info = command("info", "print the interface table of an FMU, or the components and "
                   "wiring of a system")
    info.add_argument("file", type=path_argument, help="an .fmu, or an .ssp / .ssd file")

    study = command("study", "run the paper study with both controllers (or those given): "
                    "figures, table, report")
    study.add_argument("--scenario", type=path_argument, default=PAPER, help="scenario JSON")
    study.add_argument("--controller", "--controllers", type=controllers_argument,
                       action="extend", metavar="NAME|FILE.fmu,...", help="controllers to "
                       "compare, separated by commas or the option repeated (default: idapbc "
                       "and backstepping)")
    study.add_argument("--set", action="append", default=[], metavar="INSTANCE.PARAM=VALUE",
                       type=assignment_argument)
    study.add_argument("--stop-time", type=float, help="stop time in s (default: scenario's)")
    study.add_argument("--fmu-dir", type=path_argument, default=None,
                       help="where the FMUs are, built there when missing or stale (default: "
                       "the project's fmus/, or $QUADCOSIM_FMU_DIR)")
    _add_fmi_option(study)
    study.add_argument("--output", type=path_argument, default=Path("results/paper"))
    study.add_argument("--quiet", action="store_true", help="no progress display")
    add_block_options(study)

    plot = command("plot", "redraw the study's figures from results.csv and summary.json of "
                   "earlier runs")
    plot.add_argument("runs", nargs="+", type=path_argument,
                      help="run folders holding results.csv, or a study's folder (its runs)")
    plot.add_argument("--output", type=path_argument, help="figure folder (default: the single "
                      "run folder, or the parent of several)")
    _add_animate(command("animate", "draw earlier runs flying their path in 3-D, side by side, "
                         "as a GIF or MP4"))
    scaffold = command("new-controller", "write a controller FMU source with the loop's "
                       "interface declared, and its tests")
    scaffold.add_argument("name", help="snake_case module name, e.g. my_law (FMU MyLaw)")
    scaffold.add_argument("--dir", type=path_argument, default=Path("."),
                          help="where to write NAME.py and test_NAME.py (default: here)")
    scaffold.add_argument("--force", action="store_true", help="overwrite existing files")
    build = command("build", "build a slave script into an FMU as the project's own are built "
                    "(bundled, completed modelDescription, validated)")
    build.add_argument("script", type=path_argument, help="the .py slave script")
    build.add_argument("-o", "--output", type=path_argument, default=Path("."),
                       help="folder for <ClassName>.fmu (default: here)")
    build.add_argument("--fmi", choices=("2", "3"), default="2",
                       help="FMI version of the FMU (default 2)")

    add_sweep_commands(command)
    return parser


def _add_animate(p: argparse.ArgumentParser) -> None:
    # The defaults are the animation module's (a test holds the two to the same numbers); it
    # is not imported here, so that no other command loads matplotlib.
    p.add_argument("runs", nargs="+", type=path_argument, help="run folders holding results.csv, "
                   "or a study's folder (its runs)")
    p.add_argument("-o", "--output", type=path_argument, required=True,
                   help="the .gif (Pillow) or .mp4 (needs ffmpeg on the PATH) to write")
    p.add_argument("--fps", type=float, help="frames per second, 1 to 60 (default 15)")
    p.add_argument("--duration", type=float, help="seconds of playback (default 10; at most "
                   "1800 frames in all)")
    p.add_argument("--size", help="WIDTHxHEIGHT in pixels (default 480x500 per run side by "
                   "side, at most 1920x1080)")
    p.add_argument("--start", type=float, help="first simulated instant to show in s (default: "
                   "the runs' start)")
    p.add_argument("--end", type=float, help="last simulated instant in s (default: the end)")
    p.add_argument("--overlay", action="store_true", help="all runs in one 3-D view")


def system_from_args(args: argparse.Namespace) -> tuple[System, Scenario]:
    """The System to run and its scenario (for the default algorithm and interval)."""
    scenario = load_scenario(args.scenario)
    if getattr(args, "system", None):
        scenario_given = args.scenario.resolve() != PAPER.resolve() or None
        blocks, mappings = block_choices(args)
        for option, value in (("--controller", args.controller), ("--fmu-dir", args.fmu_dir),
                              ("--fmi", args.fmi), ("--scenario", scenario_given),
                              *((f"--{role}", choice) for role, choice in blocks.items()),
                              ("--map", mappings or None)):
            if value is not None:
                raise UsageError(f"{option} chooses for the paper loop; {args.system} runs the "
                                 "components it holds, with their FMUs (leave out one or the "
                                 "other)")
        contents = read_ssp_contents(args.system)  # the SSD parsed once per command
        system, args.recorded_algorithm = contents.system, contents.algorithm
        refuse_stale([args.system])
    else:
        blocks, mappings = block_choices(args)
        problems = mapping_problems({**scenario.mappings, **mappings},
                                    [args.controller or scenario.controller])
        if problems:
            raise UsageError("; ".join(problems))
        system = closed_loop(scenario, fmu_dir_of(args), args.controller,  # None: the project's
                             blocks, mappings)
        refuse_stale(c.fmu for c in system.components)
    system = system.with_parameters(parse_assignments(args.set))
    changes = {}
    if getattr(args, "stop_time", None) is not None:
        changes["stop"] = args.stop_time
    if getattr(args, "step", None) is not None:
        changes["step"] = args.step
    return (system.with_experiment(**changes) if changes else system), scenario


def output_folder(path: Path) -> Path:
    """`path`, created if need be, with a file made and removed in it; a UsageError saying
    why when that fails (a file there, no permission, a read-only file system, a name too
    long)."""
    try:
        if path.exists() and not path.is_dir():
            raise UsageError(f"--output {path} is a file; give a folder")
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"cannot create the output folder {path}: "
                         f"{describe_os_error(error)}") from None
    try:
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as error:
        raise UsageError(f"cannot write in the output folder {path}: "
                         f"{error.strerror or error}") from None
    return path


def folder_name(name: str) -> str:
    """A system's name as one folder name: an SSP's name may hold '/', '..' or spaces."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", name).lstrip(".") or "system"


def print_metrics(outcome: Outcome) -> None:
    result, summary = outcome.result, outcome.summary
    rtf = summary["real_time_factor"]
    simulated = result.end_time - summary["settings"]["start_time"]
    print(f"{summary['system']}: {result.status}, {simulated:g} s simulated in "
          f"{result.wall_time:.2f} s ({rtf:.1f}x real time)")
    if result.message:  # a completed run that an FMU ended before the stop time
        print(f"  {result.message}")
    m = outcome.metrics
    if m:
        def settled(key: str, scale: float, unit: str, digits: int) -> str:
            value = m[key]
            return (f"n/a (needs {SETTLED_AFTER + SETTLED_FOR:g} s or more)" if value is None
                    else f"{scale * value:.{digits}f} {unit}")

        rows = [
            ("position error RMS after 10 s", settled("position_error_rms_after_10s_m", 100,
                                                      "cm", 2)),
            ("position error max after 10 s", settled("position_error_max_after_10s_m", 100,
                                                      "cm", 2)),
            ("position error RMS overall", f"{100 * m['position_error_rms_m']:.2f} cm"),
            ("yaw error RMS after 10 s", settled("yaw_error_rms_after_10s_rad", DEG_PER_RAD,
                                                 "deg", 3)),  # as the study's table
            ("max |phi|, |theta|", f"{m['max_abs_phi_deg']:.1f}, {m['max_abs_theta_deg']:.1f} deg"),
            ("saturated steps", "n/a (not recorded)" if m["saturated_steps"] is None
             else f"{m['saturated_steps']}"),
        ]
        for label, value in rows:
            print(f"  {label:<32}{value:>18}")
    print(f"  results: {outcome.output_dir / 'results.csv'}, summary.json")


def cmd_run(args: argparse.Namespace) -> int:
    system, scenario = system_from_args(args)
    paper_loop = not args.system and args.scenario.resolve() == PAPER.resolve()
    recorded = args.recorded_algorithm if args.system else None
    if args.algorithm is None and recorded is not None and recorded not in ALGORITHMS:
        raise UsageError(f"{args.system} records the algorithm {recorded!r}; valid: "
                         f"{', '.join(ALGORITHMS)} (choose one with --algorithm)")
    algorithm = args.algorithm or recorded or scenario.algorithm
    interval = scenario.output_interval if args.output_interval is None else args.output_interval
    try:  # before the output folder is made: a run refused leaves none behind
        Master(system, algorithm, interval)
    except OutputIntervalError as error:
        if args.output_interval is not None:
            raise
        if not args.system:
            whose = "it is the scenario's output_interval"
        else:  # an SSP takes no scenario
            whose = f"{interval:g} s is the default output interval, {system.name} sets none"
        raise RunError(f"{error}; {whose}: choose one with --output-interval") from None
    if not args.quiet:
        for note in system_notes(system):
            print(f"note: {note}", file=sys.stderr)
    output = output_folder(args.output or Path("results") / (
        controller_label(args.controller or scenario.controller) if paper_loop
        else folder_name(system.name)))
    _check_run_folder(output, say=not args.quiet)
    outcome = run_system(system, output, algorithm, interval,
                         progress=not args.quiet and interactive())
    if outcome.result.ok and not args.quiet:
        print_metrics(outcome)
    if outcome.result.status == "interrupted":
        print(f"interrupted at t = {outcome.result.end_time:g} s; results so far in {output}",
              file=sys.stderr)
        return interrupted_status()
    if not outcome.result.ok:
        csv = output / "results.csv"
        kept = f"\n  the rows recorded until the failure are in {csv}" if csv.is_file() else ""
        print(f"error: run failed: {outcome.result.message}{kept}", file=sys.stderr)
        return 1
    return 0


def _check_run_folder(output: Path, say: bool) -> None:
    """Refuse a folder of files no run wrote; say (when `say`) that an earlier run's results
    there are replaced."""
    if foreign := foreign_entries(output):
        raise UsageError(f"the output folder {output} holds files no run wrote "
                         f"({shown(foreign)}); give --output a new or empty folder, or one an "
                         "earlier run wrote (its results are replaced)")
    if say and (earlier := earlier_results(output)):
        print(f"note: {output} holds an earlier run's {' and '.join(earlier)}: this run "
              "replaces them", file=sys.stderr)


def cmd_export(args: argparse.Namespace) -> int:
    system, scenario = system_from_args(args)
    if args.output.is_dir() or not args.output.parent.is_dir():
        raise UsageError(f"-o {args.output}: give the .ssp file to write, in a folder that "
                         "exists")
    if args.output.suffix.lower() != ".ssp":
        raise UsageError(f"-o {args.output}: name the archive <name>.ssp (SSP tools, and "
                         "`quadcosim info`, take only that for an SSP)")
    problems = system_problems(system, args.algorithm or scenario.algorithm)
    if problems:
        raise SystemCheckError(problems)
    try:
        path = write_ssp(system, args.output, algorithm=args.algorithm or scenario.algorithm)
    except OSError as error:
        name = Path(error.filename or args.output).name  # the file write_ssp moves into place
        written = name == args.output.name or name.startswith(f".{args.output.name}.")
        what = f"write -o {args.output}" if written else f"read {error.filename}"
        raise UsageError(f"cannot {what}: {error.strerror or error}") from None
    print(f"wrote {path} ({len(system.components)} components, "
          f"{len(system.connections)} connections)")
    fmi3 = [c.name for c in system.components if read_interface(c.fmu).fmi_version != "2.0"]
    if fmi3:
        print(f"note: FMI 3.0 FMUs ({', '.join(fmi3)}): libcosim and fmpy.ssp do not load "
              "them; quadcosim runs this file (docs/importing.md)")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    files = list(args.files)
    args.fmu_dir = args.fmu_dir or default_fmu_dir()
    loops: list[tuple[str, System | ScenarioError]] = []  # a loop, or why it cannot be built
    failed = False
    if not files:
        fmu_dir = fmu_dir_of(args)
        files = sorted(fmu_dir.glob("*.fmu"))
        if not files:
            raise UsageError(f"no FMUs in {fmu_dir} ({fmu_build_advice()})")
        scenario = load_scenario()
        for c in CONTROLLERS:
            try:
                loops.append((f"paper loop ({c})", closed_loop(scenario, fmu_dir, c)))
            except ScenarioError as error:
                loops.append((f"paper loop ({c})", error))
    problems = {path: file_problem(path) for path in files}
    missing = [str(path) for path, why in problems.items() if why == "no such file"]
    if missing:
        raise UsageError(f"{', '.join(missing)}: no such file")
    refuse_stale([*files, *(c.fmu for _, loop in loops if isinstance(loop, System)
                           for c in loop.components)])
    for path in files:  # in the order given, each file's problems or "no problems found"
        if problems[path] is not None and not problems[path].startswith("a folder"):
            failed |= _report(str(path), [f"{path}: {problems[path]}"])  # a FIFO would block
            continue
        if path.suffix.lower() == ".fmu":
            failed |= _report(str(path), _fmu_problems(path), _fmu_notes(path))
            continue
        try:
            contents = read_ssp_contents(path)
        except (SspError, OSError) as error:
            failed |= _report(str(path), [str(error)])
            continue
        recorded = contents.algorithm  # what `quadcosim run` would run it with
        unknown = [] if recorded is None or recorded in ALGORITHMS else [
            f"it records the algorithm {recorded!r}, which `quadcosim run` refuses; valid: "
            f"{', '.join(ALGORITHMS)}"]
        failed |= _report(str(path), unknown or system_problems(
            contents.system, recorded or "gauss-seidel"), system_notes(contents.system))
    for label, loop in loops:  # the paper loops, after the FMUs they are made of
        failed |= _report(label, [str(loop)] if isinstance(loop, ScenarioError)
                          else system_problems(loop))
    return 1 if failed else 0


def system_problems(system: System, algorithm: str = "gauss-seidel") -> list[str]:
    """The static checks for `algorithm`, then (when they pass) what each FMU refuses of its
    parameters at initialization (quadcosim.orchestrator.engine.fmu.initialization_problems)."""
    return check_system(system, algorithm) or initialization_problems(system)


def _fmu_problems(path: Path) -> list[str]:
    """fmpy's validation, then what this machine needs to instantiate the FMU, then what the
    FMU says when it is taken through initialization alone, with its start values."""
    try:
        interface = read_interface(path)
    except InterfaceError as error:
        return [str(error)]
    alone = System([Component(interface.model_identifier, path)], [])
    return (validate_fmu(str(path))
            or (archive_problems(interface) + unpack_problems([interface]))
            or initialization_problems(alone))


def _fmu_notes(path: Path) -> list[str]:
    """system_notes of the FMU alone (its String outputs, which results.csv leaves out)."""
    try:
        interface = read_interface(path)
    except InterfaceError:
        return []  # _fmu_problems says why
    return system_notes(System([Component(interface.model_identifier, path)], []))


def _report(label: str, problems: list[str], notes: list[str] = ()) -> bool:
    """Print the problems (or that there are none), then the notes; True if any problem."""
    if problems:
        print(f"{label}: {len(problems)} problem(s)")
        for p in problems:
            print(f"  - {p}")
    else:
        print(f"{label}: no problems found")
    for note in notes:
        print(f"  note: {note}")
    return bool(problems)


def cmd_info(args: argparse.Namespace) -> int:
    why = file_problem(args.file)
    if why == "no such file":
        raise UsageError(f"{args.file} does not exist ({fmu_build_advice()}; for the paper "
                         f"loops' .ssp: {make_advice('ssp', SSP_ADVICE)})")
    if why is not None and not why.startswith("a folder"):  # a FIFO would block the reading
        raise UsageError(f"{args.file}: {why}")
    suffix = args.file.suffix.lower()
    if suffix in (".ssp", ".ssd"):
        contents = read_ssp_contents(args.file, unpack=False)  # info leaves no FMU copies
        print_system(contents.system, contents.algorithm)
        return 0
    if suffix != ".fmu" or args.file.is_dir():
        raise UsageError(f"{args.file}: info reads an .fmu, .ssp or .ssd file")
    interface = read_interface(args.file)
    token = "guid" if interface.fmi_version == "2.0" else f"FMI {interface.fmi_version}, token"
    print(f"{interface.model_identifier}  {token} {interface.guid}")
    print(interface.description)
    for causality in ("input", "output", "parameter"):
        variables = interface.of_causality(causality)
        if not variables:
            continue
        print(f"\n{causality}s:")
        rows = [(v.name, v.type, v.unit, "" if v.start is None else v.start, v.range_text,
                 v.description) for v in variables]
        widths = [max(len(row[i]) for row in rows) for i in range(5)]
        for *cells, description in rows:
            print("  " + "".join(f"{c:<{w}}  " for c, w in zip(cells, widths) if w)
                  + description)
    feedthrough = {o: d for o, d in interface.feedthrough.items() if d}
    print("\ndirect feedthrough: " + ("outputs depend on inputs at the same instant"
                                     if feedthrough else "none"))
    return 0


def print_system(system: System, algorithm: str | None = None) -> None:
    """Components, experiment (and the master algorithm an SSP records, which `run` takes by
    default) and the wiring, as `quadcosim info loop.ssp` shows them."""
    experiment = system.experiment
    master = f", {algorithm} master" if algorithm else ""
    print(f"{system.name}: {len(system.components)} components, {len(system.connections)} "
          f"connections, {experiment.start:g} to {experiment.stop:g} s in steps of "
          f"{experiment.step:g} s{master}")
    for c in system.components:
        values = ", ".join(f"{k}={v}" for k, v in c.parameters.items())
        print(f"  {c.name:<14}{Path(c.fmu).name:<30}{values}".rstrip())
    print()
    print(system.connection_table())
    notes = system_notes(system)
    if notes:
        print("\nnotes:\n" + "\n".join(f"  {note}" for note in notes))


def cmd_study(args: argparse.Namespace) -> int:
    from quadcosim.orchestrator.studies.study import (
        STUDY_CONTROLLERS,
        check_study,
        ensure_fmus,
        fmus_given,
        run_study,
    )

    args.fmu_dir = args.fmu_dir or default_fmu_dir()
    if args.fmu_dir.exists() and not args.fmu_dir.is_dir():
        raise UsageError(f"--fmu-dir {args.fmu_dir} is a file; give the folder the FMUs are "
                         "built in (default: fmus)")
    fmu_dir, fmi = fmu_dir_of(args), args.fmi or "2"
    overrides = parse_assignments(args.set)
    controllers = tuple(dict.fromkeys(args.controller or STUDY_CONTROLLERS))
    blocks, mappings = block_choices(args)
    scenario = load_scenario(args.scenario)
    scenario = replace(scenario, blocks={**scenario.blocks, **blocks},
                       mappings={**scenario.mappings, **mappings})
    if problems := mapping_problems(scenario.mappings, controllers):
        raise UsageError("; ".join(problems))
    try:
        ensure_fmus(fmu_dir, fmi=fmi, given=fmus_given(scenario, controllers))
    except OSError as error:
        where = "there" if fmu_dir == args.fmu_dir else f"in {fmu_dir}"
        raise UsageError(f"--fmu-dir {args.fmu_dir}: cannot build the FMUs {where}: "
                         f"{error.strerror or error}") from None
    labels = [controller_label(c) for c in controllers]
    if len(set(labels)) < len(labels):
        raise UsageError(f"--controller: two controllers would share a run folder "
                         f"({', '.join(labels)}); rename one FMU")
    # Checked before the output folder is made: a study refused leaves none behind.
    check_study(scenario, fmu_dir, overrides, args.stop_time, controllers)
    quiet = {"progress": False, "phase": lambda _text: None}
    shown = {"progress": interactive(), "phase": _phase_line}
    outcome = run_study(scenario, fmu_dir, output_folder(args.output), overrides,
                        args.stop_time, controllers=controllers, fmi=fmi,
                        **(quiet if args.quiet else shown))
    print((args.output / "table.md").read_text(), end="")
    for controller, message in outcome["failed"].items():
        print(f"error: the {controller} run failed: {message}", file=sys.stderr)
    return 1 if outcome["failed"] else 0


def _phase_line(text: str) -> None:
    """A study's phase on stderr, on a terminal or not (a log, `make demo`)."""
    print(f"study: {text}", file=sys.stderr, flush=True)


def cmd_plot(args: argparse.Namespace) -> int:
    from quadcosim.orchestrator.studies.plots import draw_figures

    runs = [run for given in args.runs for run in study_runs(given)]  # a study: its runs
    folders = [run.resolve() for run in runs]
    twice = sorted({str(r) for r, f in zip(runs, folders) if folders.count(f) > 1})
    if twice:
        raise UsageError(f"{', '.join(twice)} given more than once; give each run once")
    for run in runs:
        if not (run / "results.csv").is_file():
            raise UsageError(f"{run} holds no results.csv, nor do its subfolders (a folder "
                             "written by quadcosim run, or a study's)")
    out = output_folder(args.output or (runs[0] if len(runs) == 1 else runs[0].parent))
    names = [run.name for run in runs]
    labels = [name if names.count(name) == 1 else str(run) for name, run in zip(names, runs)]
    for path in draw_figures(dict(zip(labels, runs)), out):
        print(f"wrote {path}")
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    from quadcosim.orchestrator.studies.animation import (
        animate,
        printed_progress,
        settings_from,
    )

    path = animate(args.runs, args.output, settings_from(vars(args)),
                   printed_progress(interactive()))  # AnimationError: a SetupError, exit 2
    print(f"wrote {path}")
    return 0


def cmd_new_controller(args: argparse.Namespace) -> int:
    from quadcosim.fmu_wrappers.scaffold import class_name, new_controller

    script, test = new_controller(args.name, args.dir, force=args.force)
    print(f"wrote {script} and {test}\n"
          f"next: quadcosim build {script} -o {args.dir}\n"
          f"      quadcosim run --controller {args.dir / class_name(args.name)}.fmu")
    return 0


def cmd_build(args: argparse.Namespace) -> int:
    from quadcosim.fmu_wrappers import build, build_fmi3

    fmu, problems = (build_fmi3 if args.fmi == "3" else build).build_file(args.script,
                                                                          args.output)
    for problem in problems:
        print(f"{fmu}: {problem}", file=sys.stderr)
    verdict = f"{len(problems)} problem(s)" if problems else "no problems"
    print(f"{fmu}: built, fmpy validate: {verdict}")
    return 1 if problems else 0


COMMANDS = {"run": cmd_run, "export-ssp": cmd_export, "validate": cmd_validate,
            "info": cmd_info, "study": cmd_study, "plot": cmd_plot, "animate": cmd_animate,
            "new-controller": cmd_new_controller, "build": cmd_build, "sweep": cmd_sweep,
            "sweep-report": cmd_sweep_report}


def main(argv: list[str] | None = None) -> int:
    """The `quadcosim` command; its exit code (the process ends here once an FMU was loaded,
    see quadcosim.orchestrator.engine.fmu.end_process)."""
    code = run_command(argv)
    if fmu_libraries_loaded():
        end_process(code)
    return code


def run_command(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(name)s: %(message)s")
    if not args.verbose:
        # An FMU's Error/Discard text is part of the one-line error the CLI prints.
        logging.getLogger("quadcosim.fmu").setLevel(logging.CRITICAL + 1)
    handler = COMMANDS[args.command]
    try:
        return handler(args)
    except QuadcosimError as error:  # bad input (2), or a failure that stopped the command (1)
        print(f"error: {error}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt as interrupt:
        print(str(interrupt) or "interrupted", file=sys.stderr)
        return interrupted_status()
    except BrokenPipeError:  # `quadcosim info X | head`: the reader left, nothing to report
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except Exception as error:  # an unexpected failure: one line unless --verbose
        if args.verbose:
            traceback.print_exc()
        else:
            print(f"error: {type(error).__name__}: {error} (run with --verbose for the trace)",
                  file=sys.stderr)
        return 1
