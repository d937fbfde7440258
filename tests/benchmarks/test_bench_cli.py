"""`python -m quadcosim.benchmarks` as a command: options out of range, an unusable output
folder and missing FMUs are refused before anything runs, all of them named at once with what
would be valid; a section that fails or is interrupted (Ctrl-C raised, or turned by an FMU into
another error, or swallowed) ends the run with a message, keeps what the sections before it
measured in results.partial.json and leaves the last complete run's results.json alone; a run
that did not complete is never a measurement; the memory children are stopped with the
benchmark."""

import dataclasses
import json
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

import quadcosim.benchmarks.__main__ as command
from quadcosim.benchmarks import loops, runner
from quadcosim.benchmarks.common import PARTIAL_RESULTS
from quadcosim.benchmarks.results import SECTIONS, read_results
from quadcosim.benchmarks.sections import memory
from quadcosim.benchmarks.sections.closed_loop import ClosedLoop, SspFile
from quadcosim.orchestrator.engine.master import RunResult
from quadcosim.orchestrator.engine.system import Experiment
from quadcosim.orchestrator.studies.scenarios import load_scenario


def run_bench(*options: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadcosim.benchmarks", *options],
                          capture_output=True, text=True, timeout=120)


def test_every_problem_is_named_at_once(fmu_dir: Path, tmp_path: Path) -> None:
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    done = run_bench("--fmus", str(fmu_dir), "--out", str(a_file / "out"), "--reps", "0",
                     "--growth-reps", "-2", "--stop", "-1", "--vehicle-stop", "0.0105",
                     "--profile-stop", "inf", "--budget", "nan")
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    named = done.stderr.split("cannot run:")[1]
    for problem in ("--reps 0: must be a whole number >= 1", "--growth-reps -2:",
                    "--stop -1: must be a simulated time > 0 s in whole 0.001 s steps",
                    "--vehicle-stop 0.0105:", "not a whole number of 0.001 s steps",
                    "--profile-stop inf:", "--budget nan:",
                    f"--out {a_file / 'out'}: must be a folder this user can write to"):
        assert problem in named
    for fine in ("--peer-reps", "--breakdown-stop", "--block-steps", "FMU"):
        assert fine not in named
    assert sorted(tmp_path.iterdir()) == [a_file]  # refused before anything ran


def test_quick_does_not_hide_an_option_out_of_range(fmu_dir: Path, tmp_path: Path) -> None:
    # --quick replaces these values; what the user typed is still a mistake to say
    done = run_bench("--quick", "--fmus", str(fmu_dir), "--out", str(tmp_path), "--reps", "0",
                     "--stop", "-5")
    assert done.returncode == 2
    assert "--reps 0:" in done.stderr and "--stop -5:" in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_missing_fmus_are_named_with_the_options(tmp_path: Path) -> None:
    done = run_bench("--fmus", str(tmp_path / "none"), "--out", str(tmp_path), "--reps", "0")
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    for fmu in ("QuadrotorPlant", "IdaPbcController", "BacksteppingController"):
        assert f"{fmu}.fmu" in done.stderr
    assert "make fmus" in done.stderr and "--reps 0:" in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_defaults_are_in_range() -> None:
    args = command.build_parser().parse_args([])
    assert command.argument_problems(args, 1e-3) == []


def pressed_then(outcome: str):
    """A breakdown section during which Ctrl-C is pressed, inside FMU code that turns the
    KeyboardInterrupt into `outcome`: raised as is, a Fatal of the host, or lost."""
    def breakdown(*a):
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            if outcome == "raised":
                raise
            if outcome == "fatal":
                raise RuntimeError("fmi2SetReal failed with status 4 (fatal)") from None
        return {"measured while interrupted": True}
    return breakdown


def failing(error: BaseException):
    def breakdown(*a):
        raise error
    return breakdown


@pytest.mark.parametrize("breakdown, code, said", [
    (failing(RuntimeError("plant FMU: fmi2DoStep returned Error")), 1,
     "failed: RuntimeError: plant FMU: fmi2DoStep returned Error"),
    (failing(KeyboardInterrupt()), 130, "interrupted"),
    (pressed_then("raised"), 130, "interrupted"),
    (pressed_then("fatal"), 130, "interrupted"),
    (pressed_then("lost"), 130, "interrupted"),
])
def test_a_failing_section_keeps_the_sections_before_it(monkeypatch, capsys, default_sigint,
                                                        fmu_dir: Path, tmp_path: Path,
                                                        breakdown, code: int, said: str) -> None:
    measured = ClosedLoop({}, {"idapbc": SspFile("fmus/paper_idapbc.ssp", "measured")})
    runs = {"closed_loop": lambda context: measured, "breakdown": breakdown}
    # the registered sections, in their order, with their titles; only what they run is faked
    monkeypatch.setattr(runner, "SECTIONS", tuple(
        dataclasses.replace(s, run=runs.get(s.name, failing(AssertionError(f"{s.name} ran"))))
        for s in SECTIONS))
    monkeypatch.setattr(runner, "conclude", failing(AssertionError("conclude ran")))
    (tmp_path / "results.json").write_text('{"the last complete run": true}\n')
    args = command.build_parser().parse_args(["--fmus", str(fmu_dir), "--out", str(tmp_path)])
    with runner.RaisingInterrupt() as interrupt:
        assert runner.benchmark(command.settings(args, fmu_dir), tmp_path, load_scenario(),
                                fmu_dir, tmp_path, interrupt) == code
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # given back
    assert "section '1b. breakdown of (a) - (b)' " + said in capsys.readouterr().err
    partial = read_results(tmp_path / PARTIAL_RESULTS)  # a Results like any other
    assert partial.closed_loop == measured
    assert partial.breakdown is None and partial.targets is None and partial.end is None
    assert partial.stopped.section == "1b. breakdown of (a) - (b)"
    assert partial.stopped.traceback
    assert json.loads((tmp_path / "results.json").read_text()) == {"the last complete run": True}
    assert not (tmp_path / "results.md").exists()


def test_a_run_with_ctrl_c_ignored_keeps_ignoring_it() -> None:
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a background job's
    try:
        with runner.RaisingInterrupt() as interrupt:
            signal.raise_signal(signal.SIGINT)
        assert not interrupt.pressed
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_file_is_replaced_whole_or_not_at_all(monkeypatch, tmp_path: Path) -> None:
    path = tmp_path / "results.json"
    runner.write_atomically(path, "old\n")

    def interrupted(*a):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        runner.write_atomically(path, "new\n")
    assert path.read_text() == "old\n"


def run_result(status: str, message: str = "") -> RunResult:
    return RunResult(status, message, 0.5, 500, 0.1, ["time"], {})


class FakeSystem:
    experiment = Experiment(0.0, 0.1, 1e-3)


class FakeFloor:
    def __init__(self, system, keep_gil=True) -> None:
        self.steps = system.experiment.steps

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


@pytest.mark.parametrize("status, raised", [("interrupted", KeyboardInterrupt),
                                            ("failed", RuntimeError)])
def test_a_run_that_did_not_complete_is_no_measurement(monkeypatch, status: str,
                                                       raised: type) -> None:
    result = run_result(status, "interrupted by the user (Ctrl-C)" if status == "interrupted"
                        else "plant: left the model's domain")
    monkeypatch.setattr(loops, "FloorLoop", FakeFloor)
    monkeypatch.setattr(loops, "Master", lambda *a: SimpleNamespace(run=lambda obs: result))
    monkeypatch.setattr(loops, "run_system",
                        lambda *a, **k: SimpleNamespace(result=result, data=None))
    for record in ([], "run_system"):  # Master.run alone, and run_system as (a) runs it
        with pytest.raises(raised, match=None if status == "interrupted" else "left the model"):
            loops.run_interleaved(FakeSystem(), record)


def test_a_memory_child_whose_run_did_not_complete_is_no_measurement() -> None:
    report = json.dumps({"status": "interrupted", "steps": 1234})
    child = subprocess.Popen([sys.executable, "-c", f"print({report!r})"],
                             stdout=subprocess.PIPE, text=True)
    with pytest.raises(RuntimeError, match="stream_100: its run ended interrupted after 1234"):
        memory.memory_results({child.pid: ("stream_100", child)})


def test_the_memory_children_are_stopped_when_the_section_fails(monkeypatch,
                                                                fmu_dir: Path) -> None:
    started = []

    class Popen(subprocess.Popen):
        def __init__(self, *a, **k) -> None:
            super().__init__(*a, **k)
            started.append(self)

    def fails(procs):
        raise RuntimeError("a child's report could not be read")

    monkeypatch.setattr(memory.subprocess, "Popen", Popen)
    monkeypatch.setattr(memory, "memory_results", fails)
    with pytest.raises(RuntimeError, match="could not be read"):
        memory.memory_runs(fmu_dir, False, 20.0)
    assert len(started) == 4  # two 100 s runs, two Jacobi runs
    assert all(p.returncode == -signal.SIGKILL and p.stdout.closed for p in started)
