"""The paper study end to end: both controllers on the same scenario, then figures, table and
report under results/paper/ (`quadcosim study`, `make demo`).

The two runs go to separate processes when the machine has the cores (studies.batch); each
writes its own results.csv and summary.json, and everything after the runs is drawn from those
files.
"""

import json
import time as clock
from collections.abc import Callable, Iterable
from dataclasses import replace
from pathlib import Path

import numpy as np

from quadcosim.orchestrator.engine.checks import SystemCheckError, check_system
from quadcosim.orchestrator.engine.interrupts import terminate_as_ctrl_c
from quadcosim.orchestrator.engine.master import Master
from quadcosim.orchestrator.engine.recorder import read_results
from quadcosim.orchestrator.engine.system import System
from quadcosim.orchestrator.studies.batch import run_controllers, study_system
from quadcosim.orchestrator.studies.folder_lock import folder_lock
from quadcosim.orchestrator.studies.metrics import TrackingMetrics, hover_of, plant_parameters
from quadcosim.orchestrator.studies.plots import (
    FIGURES,
    PULSE_PARAMETERS,
    draw_figures,
    pulse_instants,
    until,
)
from quadcosim.orchestrator.studies.report import HOVER_EFFORT, write_report, write_table
from quadcosim.orchestrator.studies.room import check_run_room
from quadcosim.orchestrator.studies.run import size_of
from quadcosim.orchestrator.studies.scenarios import (
    BLOCKS,
    CONTROLLERS,
    LABELS,
    PAPER,
    Scenario,
    as_scenario,
    controller_label,
    pulse_onsets,
)

STUDY_CONTROLLERS = tuple(CONTROLLERS)
BAND_FLOOR_M = 0.01  # a pulse's band is twice the error at its onset, and at least 1 cm


def ensure_fmus(fmu_dir: Path, echo: Callable[[str], object] = print, fmi: str = "2",
                given: Iterable[Path] = ()) -> None:
    """Build the blocks missing from `fmu_dir` or older than their sources, and rebuild the
    FMUs among `given` that the project builds into its own folders and are stale (the laws of
    examples/ in fmus/ or fmus/fmi3/: fmu_wrappers.freshness).

    Parameters
    ----------
    fmu_dir : Path
        The folder of the blocks (created if missing).
    echo : callable
        Told "building PATH ..." before each build.
    fmi : str
        "2" for FMI 2.0 blocks, "3" for FMI 3.0 ones (the FMI 3.0 set's folder, fmus/fmi3/).
    given : iterable of Path
        The FMUs a study uses by path (controllers, blocks); others are left as they are.
    """
    from quadcosim.fmu_wrappers.catalog import CATALOG
    from quadcosim.fmu_wrappers.freshness import rebuild_stale

    if fmi == "3":  # pythonfmu3 is loaded only for the FMI 3.0 set
        from quadcosim.fmu_wrappers import build_fmi3 as builder
    else:
        from quadcosim.fmu_wrappers import build as builder
    for spec in CATALOG:
        path = Path(fmu_dir) / f"{spec.name}.fmu"
        if not builder.is_current(spec, path):
            echo(f"building {path} ...")
            builder.build(spec, fmu_dir)
    rebuild_stale(given, echo)


def fmus_given(scenario: Scenario, controllers: tuple[str, ...]) -> list[Path]:
    """The FMUs a study of `scenario` with `controllers` uses by path (not the built-ins)."""
    return [Path(choice) for choice in (*controllers, *scenario.blocks.values())
            if str(choice).lower().endswith(".fmu")]


def metrics_from_csv(run_dir: Path, pulses: list[float] | None = None,
                     hover_omega2: float | None = None) -> dict:
    """The tracking metrics recomputed from a run's results.csv, exactly as `quadcosim run`
    computes them during the run, plus from its summary.json the status, end time, wall time
    and, for a run that did not complete, its message; the response to each pulse at `pulses`
    (default: where the recorded disturbance outputs show one); the effort beyond hover when
    `hover_omega2` (a rotor's Omega^2 in hover) is given."""
    data = read_results(Path(run_dir) / "results.csv")
    observer = TrackingMetrics(hover_omega2=hover_omega2)
    observer.start(None, list(data.dtype.names))
    for row in data.tolist():
        observer.record(list(row))
    metrics = observer.summary() or {}
    summary_path = Path(run_dir) / "summary.json"
    if summary_path.exists():
        summary = json.loads(summary_path.read_text())
        metrics.update(status=summary["status"], end_time_s=summary["end_time"],
                       wall_time_s=summary["wall_time_s"],
                       real_time_factor=summary["real_time_factor"])
        if summary["status"] != "completed":
            metrics["message"] = summary["message"]
    onsets = pulse_instants(data) if pulses is None else pulses
    responses = (pulse_response(data, t) for t in onsets)
    metrics["pulses"] = [r for r in responses if r is not None]
    return metrics


def pulse_response(data: np.ndarray, t_pulse: float, window: float = 5.0) -> dict | None:
    """How one force pulse shows in a run: the position error at its onset (the last sample at
    or before it), the peak in the `window` after it (cut at the run's end: `window_s`), and,
    when the peak leaves the band of twice the onset error (at least 1 cm), the time until the
    error is back in it; the IDA-PBC energy H_d at the pulse, at its peak and after. None when
    the run has no row before and after the onset (a failed run's unread last row left out)."""
    error = np.sqrt(sum((data[f"plant.{a}"] - data[f"reference.{a}_ref"]) ** 2 for a in "xyz"))
    data, error = data[np.isfinite(error)], error[np.isfinite(error)]
    t = data["time"]
    onset = int(np.searchsorted(t, t_pulse, side="right")) - 1
    after = (t >= t_pulse) & (t <= t_pulse + window)
    if onset < 0 or not after.any():
        return None
    level = float(error[onset])
    peak_index = np.flatnonzero(after)[np.argmax(error[after])]
    band = max(2 * level, BAND_FLOOR_M)
    left = bool(error[peak_index] > band)
    back = np.flatnonzero((t > t[peak_index]) & (t <= t_pulse + window) & (error <= band))
    response = {"time_s": t_pulse, "error_at_onset_m": level,
                "peak_error_m": float(error[peak_index]), "band_m": band, "left_band": left,
                "recovery_s": float(t[back[0]] - t_pulse) if left and back.size else None,
                "window_s": float(min(t_pulse + window, t[-1]) - t_pulse)}
    if "controller.H_d" in data.dtype.names:
        h = data["controller.H_d"]
        later = min(int(np.searchsorted(t, t_pulse + window)), len(t) - 1)
        response.update(H_d_at_pulse=float(h[onset]),
                        H_d_peak=float(h[after].max()), H_d_later=float(h[later]),
                        later_s=float(t[later] - t_pulse))
    return response


def parameters_as_run(system: System) -> dict[str, dict[str, object]]:
    """Every parameter of the reference, plant and disturbance as the runs have it (the
    controllers differ), from the blocks that ran in `system` (built in or given by path):
    --set, else the scenario file, else the FMU's start value."""
    return {role: plant_parameters(system, role) for role in BLOCKS}


def _pulses(disturbance: dict[str, object], scenario: Scenario,
            ended: float) -> list[float] | None:
    """The pulse onsets the disturbance's parameters give up to `ended` (the later run's end,
    when both stopped early): from the parameters, not the recorded force, as a pulse may fall
    between two recorded rows. None for a disturbance without ForcePulses' parameters (then
    the metrics and figures find the pulses in the recorded forces)."""
    if not disturbance.keys() >= PULSE_PARAMETERS:
        return None
    return until(ended, sorted({t for _, t in pulse_onsets(disturbance, scenario.experiment)}))


def check_study(scenario: Scenario, fmu_dir: Path, overrides: dict, stop: float | None,
                controllers: tuple[str, ...] = STUDY_CONTROLLERS,
                out_dir: Path | None = None) -> None:
    """Every static problem of every controller's loop, then the master's settings (the
    scenario's algorithm and output interval), and with `out_dir` the room on its disk for
    the runs' results, which they write at the same time, before any run starts: raises
    SystemCheckError, RunError or DiskRoomError."""
    systems = {c: study_system(scenario, fmu_dir, c, overrides, stop) for c in controllers}
    problems = [f"{c} loop: {p}" for c, system in systems.items()
                for p in check_system(system, scenario.algorithm)]
    if problems:
        raise SystemCheckError(problems)
    masters = [Master(system, scenario.algorithm, scenario.output_interval)
               for system in systems.values()]
    if out_dir is not None:
        experiment = next(iter(systems.values())).experiment
        check_run_room(Path(out_dir), experiment.stop - experiment.start, experiment.step,
                       scenario.output_interval, [1 + len(m.columns) for m in masters],
                       sum(size_of(Path(out_dir) / controller_label(c) / "results.csv")
                           for c in controllers), "the scenario's \"output_interval\":")


def run_study(scenario_path: "Path | Scenario" = PAPER, fmu_dir: Path = Path("fmus"),
              out_dir: Path = Path("results/paper"), overrides: dict | None = None,
              stop: float | None = None, progress: bool = True,
              echo: Callable[[str], object] = print,
              controllers: tuple[str, ...] = STUDY_CONTROLLERS,
              phase: Callable[[str], object] = lambda _text: None, fmi: str = "2") -> dict:
    """Run the controllers (default: both of the paper), then write figures, table.md/json
    and report.md; a controller is a built-in name or the path of a controller FMU, and its
    run folder is named after it (scenarios.controller_label). `progress` shows a bar per run,
    `phase` is told each phase as it starts ("running idapbc", "drawing figures", ...). The
    blocks in `fmu_dir` are FMI `fmi` FMUs ("3": the FMI 3.0 set), built if missing or stale."""
    wall0 = clock.perf_counter()
    ensure_fmus(fmu_dir, echo, fmi, fmus_given(as_scenario(scenario_path), controllers))
    out_dir = Path(out_dir)
    check_study(as_scenario(scenario_path), fmu_dir, overrides or {}, stop, controllers,
                out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    # SIGTERM, SIGHUP: stopped as by Ctrl-C, which the batch forwards to the runs' processes.
    with folder_lock(out_dir, "quadcosim study"), terminate_as_ctrl_c():
        return _study_in(scenario_path, fmu_dir, out_dir, overrides, stop, progress, echo,
                         wall0, controllers, phase)


def _study_in(scenario_path: "Path | Scenario", fmu_dir: Path, out_dir: Path,
              overrides: dict | None, stop: float | None, progress: bool,
              echo: Callable[[str], object], wall0: float, controllers: tuple[str, ...],
              phase: Callable[[str], object]) -> dict:
    """The runs, figures, table and report into the output folder, which run_study holds
    (FolderInUseError for another live study there); stopped by Ctrl-C, SIGTERM or SIGHUP it
    raises KeyboardInterrupt, the runs' files kept."""
    from quadcosim.orchestrator.studies.run_folder import clear_earlier_study

    clear_earlier_study(out_dir, [controller_label(c) for c in controllers], FIGURES)
    summaries = run_controllers(scenario_path, controllers, fmu_dir, out_dir,
                                overrides or {}, stop, LABELS if progress else None, phase)
    if any(s["status"] == "interrupted" for s in summaries.values()) or len(summaries) < len(
            controllers):
        begun = [controller_label(c) for c in controllers
                 if (out_dir / controller_label(c) / "results.csv").is_file()]
        raise KeyboardInterrupt(f"interrupted; the runs so far are in {out_dir}/ "
                                f"({', '.join(begun)})" if begun
                                else "interrupted before any run had begun")
    run_dirs = {controller_label(c): out_dir / controller_label(c) for c in controllers}
    failed = {c: s["message"] for c, s in summaries.items() if s["status"] != "completed"}
    scenario = as_scenario(scenario_path)
    if stop is not None:
        scenario = replace(scenario, experiment=replace(scenario.experiment, stop=stop))
    system = study_system(scenario, fmu_dir, controllers[0], overrides or {}, None)
    as_run = parameters_as_run(system)
    ended = max(s.get("end_time", scenario.experiment.stop) for s in summaries.values())
    pulses = _pulses(as_run["disturbance"], scenario, ended)
    phase("drawing figures")
    draw_figures(run_dirs, out_dir, pulses)
    phase("writing the table and report")
    hover, no_hover = hover_of(system, "plant")
    left_out = {} if no_hover is None else {HOVER_EFFORT: no_hover}
    if no_hover:
        echo(f"note: the control effort beyond hover is left out: {no_hover}")
    table = {c: metrics_from_csv(d, pulses, hover) for c, d in run_dirs.items()}
    write_table(table, out_dir, left_out)
    write_report(table, scenario, out_dir, FIGURES, overrides or {}, as_run, left_out)
    wall = clock.perf_counter() - wall0
    echo(f"study written to {out_dir}/ (figures, table.md, table.json, report.md) in "
         f"{wall:.1f} s wall time")
    return {"table": table, "failed": failed, "wall_time_s": wall}
