"""One run of the benchmark: the sections in order, then the Jacobi checks, the targets and
the results files; a section that fails or is interrupted ends the run, the sections before it
kept in results.partial.json."""

import datetime
import os
import signal
import sys
import time
import traceback
from pathlib import Path

from quadcosim.benchmarks.common import CONTROLLERS, PARTIAL_RESULTS, log
from quadcosim.benchmarks.machine import code_version, fmu_hashes, fmus_current, machine
from quadcosim.benchmarks.report import markdown
from quadcosim.benchmarks.results import SECTIONS, Results, RunEnd, Settings, Stopped
from quadcosim.benchmarks.section import Context
from quadcosim.benchmarks.sections.closed_loop import COLUMNS
from quadcosim.benchmarks.serial import to_json
from quadcosim.benchmarks.stats import max_diff
from quadcosim.benchmarks.targets import judge
from quadcosim.orchestrator.engine.interrupts import NotedInterrupt
from quadcosim.orchestrator.studies.scenarios import Scenario

CONCLUSION = "checks against the Jacobi runs, targets, results files"


class RaisingInterrupt(NotedInterrupt):
    """NotedInterrupt whose press also raises KeyboardInterrupt where it lands, so that the
    benchmark's own loops (in-process, fmpy.ssp, libcosim, waiting for its children) stop at
    once. The note still tells a press that an FMU turned into another error, or swallowed,
    from a failure; the master's own NotedInterrupt takes over while it runs."""

    def _note(self, signum: int, frame: object) -> None:
        super()._note(signum, frame)
        raise KeyboardInterrupt


def benchmark(settings: Settings, out: Path, scenario: Scenario, fmu_dir: Path, scratch: Path,
              interrupt: NotedInterrupt) -> int:
    """The whole run.

    Parameters
    ----------
    settings : Settings
        The options.
    out : Path
        Where results.json and results.md go (or results.partial.json).
    scenario : Scenario
        The paper scenario.
    fmu_dir : Path
        The FMUs, resolved.
    scratch : Path
        Takes the SSP files the sections write.
    interrupt : NotedInterrupt
        Entered: notes Ctrl-C.

    Returns
    -------
    int
        The exit code: 0 done (whatever the targets), 1 a section failed, 130 interrupted.
    """
    started = time.perf_counter()
    results = Results(datetime.datetime.now().isoformat(timespec="seconds"), machine(),
                      settings, dict(COLUMNS), fmus_current(fmu_dir), fmu_hashes(fmu_dir))
    stale = [n for n, ok in results.fmus_current.items() if not ok]
    if stale:
        log(f"WARNING: {', '.join(stale)} not built from the current sources (make fmus)")
    log(f"quadcosim benchmark on {results.machine.cpu} ({results.machine.cores} cores)")
    context = Context(settings, scenario, fmu_dir, scratch, results, started)
    steps = [(s.title(settings), s.name, s.run) for s in SECTIONS]
    steps.append((CONCLUSION, None, lambda _: conclude(out, results, fmu_dir, started)))
    for title, name, run in steps:
        log(title)
        try:
            result = run(context)
            if interrupt.pressed:  # a press an FMU swallowed: the section's figures are not whole
                raise KeyboardInterrupt
        except (Exception, KeyboardInterrupt) as error:
            return keep_partial_results(out, results, title, error, interrupt.pressed)
        if name is not None:
            setattr(results, name, result)
    failed = [t.target for t in results.targets
              if not t.passed and not t.informational and t.value is not None]
    print(f"{len(failed)} target(s) not met" + (": " + "; ".join(failed) if failed else ""))
    print(f"results: {out / 'results.md'}, results.json")
    return 0


def conclude(out: Path, results: Results, fmu_dir: Path, started: float) -> None:
    """(d) and (e) checked against the Jacobi runs, the targets, the machine's state at the
    end; results.json and results.md written, the report printed.

    Parameters
    ----------
    out : Path
        The results folder.
    results : Results
        Every section run.
    fmu_dir : Path
        The FMUs (checked again: were they replaced during the run?).
    started : float
        time.perf_counter() at the start.
    """
    for c in CONTROLLERS:
        jacobi = results.memory.runs[f"jacobi_{c}"].final_state
        loop = results.closed_loop.controllers[c]
        loop.checks.d_vs_jacobi = max_diff(loop.columns["d"].state, jacobi)
        loop.checks.e_vs_jacobi = max_diff(loop.columns["e"].state, jacobi)
        loop.jacobi_state = jacobi
    results.targets = judge(results)
    results.end = RunEnd(list(os.getloadavg()), code_version(), fmus_current(fmu_dir),
                         fmu_hashes(fmu_dir), time.perf_counter() - started)
    text = markdown(results)
    write_atomically(out / "results.json", to_json(results))
    write_atomically(out / "results.md", text)
    (out / PARTIAL_RESULTS).unlink(missing_ok=True)  # a failed run's, now superseded
    print()
    print(text)


def write_atomically(path: Path, text: str) -> None:
    """`text` in `path`, whole or not at all (a failure or Ctrl-C leaves the old file).

    Parameters
    ----------
    path : Path
        The file; its folder is created if need be.
    text : str
        Its new content.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    scratch = path.with_name(path.name + ".writing")
    scratch.write_text(text, encoding="utf-8")
    os.replace(scratch, path)


def keep_partial_results(out: Path, results: Results, section: str, error: BaseException,
                         pressed: bool) -> int:
    """A section failed or Ctrl-C was pressed: keep what the sections before it measured
    (never over results.json, which holds the last complete run) and say where.

    Parameters
    ----------
    out : Path
        The results folder.
    results : Results
        The sections before the one that stopped.
    section : str
        Its title.
    error : BaseException
        What stopped it.
    pressed : bool
        Ctrl-C was noted (whatever the error became).

    Returns
    -------
    int
        The exit code: 130 interrupted, 1 failed.
    """
    interrupted = pressed or isinstance(error, KeyboardInterrupt)
    results.stopped = Stopped(section, "interrupted" if interrupted else repr(error),
                              traceback.format_exception(error))
    write_atomically(out / PARTIAL_RESULTS, to_json(results))
    what = "interrupted" if interrupted else f"failed: {type(error).__name__}: {error}"
    print(f"quadcosim.benchmarks: section '{section}' {what}\nthe sections before it, and this "
          f"error's traceback, are in {out / PARTIAL_RESULTS}; results.json is unchanged",
          file=sys.stderr)
    return 128 + signal.SIGINT if interrupted else 1
