"""Ctrl-C, SIGTERM and SIGHUP (a `timeout`, a CI cancel, a closed terminal) stop a run within a
bounded wall time, each leaving summary.json, every row whole and no unpacked FMU behind."""

import getpass
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadcosim.fmu_wrappers.build import build
from quadcosim.fmu_wrappers.catalog import FmuSpec
from quadcosim.orchestrator.engine.interrupts import SIGNAL_NAMES, STOP_SECONDS
from quadcosim.orchestrator.engine.recorder import read_results
from quadcosim.orchestrator.engine.ssp import write_ssp
from quadcosim.orchestrator.engine.system import Component, Experiment, System

REPO = Path(__file__).resolve().parents[2]


def stop_signals_by_default() -> None:
    """In the child before exec: the three signals as a command started at a terminal has them,
    whatever this test process inherited (nohup, a background job)."""
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, signal.SIG_DFL)


def start(args: list, temp: Path) -> subprocess.Popen:
    temp.mkdir(exist_ok=True)
    return subprocess.Popen([sys.executable, "-m", "quadcosim", *map(str, args), "--quiet"],
                            cwd=REPO, env={**os.environ, "TMPDIR": str(temp)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=stop_signals_by_default)


def wait_for_rows(csv: Path, size: int = 20_000) -> None:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not csv.exists() or csv.stat().st_size < size):
        time.sleep(0.05)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP],
                         ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_stop_signal_leaves_the_summary_and_no_temp_folder(fmu_dir, tmp_path, signum):
    out, temp = tmp_path / "run", tmp_path / "temp"
    process = start(["run", "--controller", "backstepping", "--fmu-dir", fmu_dir,
                     "--output", out], temp)
    wait_for_rows(out / "results.csv")
    os.kill(process.pid, signum)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 128 + signum, stderr
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert summary["message"] == f"interrupted by {SIGNAL_NAMES[signum]}"
    data = read_results(out / "results.csv")
    assert 0 < data["time"][-1] == summary["end_time"] < 100
    assert list(temp.iterdir()) == []  # the unpacked FMUs removed
    assert not (out / ".quadcosim.lock").exists()


@pytest.fixture(scope="module")
def hang_fmu(tmp_path_factory) -> Path:
    return build(FmuSpec("HangBlock", "tests.orchestrator.hang_block"),
                 tmp_path_factory.mktemp("hang"))


@pytest.mark.slow
def test_a_step_that_never_returns_still_stops_within_the_bound(fmu_dir, hang_fmu, tmp_path):
    plant = Component("plant", fmu_dir / "QuadrotorPlant.fmu")
    system = System([Component("hang", hang_fmu), plant], [], Experiment(stop=10.0), name="hang")
    ssp = write_ssp(system, tmp_path / "hang.ssp")
    out, temp = tmp_path / "run", tmp_path / "temp"
    process = start(["run", ssp, "--output", out], temp)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list(out.glob("results.csv")):
        time.sleep(0.05)
    time.sleep(1.0)  # well into the hanging step (t = 0.05 s of simulated time)
    sent = time.monotonic()
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert time.monotonic() - sent < STOP_SECONDS + 5
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert "the run had not stopped" in stderr and "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert "without waiting for an FMU call that had not returned" in summary["message"]
    data = read_results(out / "results.csv")
    assert data["time"].tolist() == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04, 0.05])
    assert [p.name for p in temp.iterdir()] == [f"quadcosim-ssp-{getpass.getuser()}"]  # cache


@pytest.mark.slow
def test_sigterm_stops_a_study_as_ctrl_c_does(fmu_dir, tmp_path):
    # The study's batch forwards Ctrl-C to its workers; SIGTERM killed the study process, and
    # left its workers to notice their parent gone (issue 27, defect 8).
    out, temp = tmp_path / "study", tmp_path / "temp"
    process = start(["study", "--stop-time", "30", "--fmu-dir", fmu_dir, "--output", out], temp)
    wait_for_rows(out / "idapbc" / "results.csv", 5_000)
    wait_for_rows(out / "backstepping" / "results.csv", 5_000)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert f"interrupted; the runs so far are in {out}/" in stderr
    for run in ("idapbc", "backstepping"):
        summary = json.loads((out / run / "summary.json").read_text())
        assert summary["status"] == "interrupted"
        assert read_results(out / run / "results.csv")["time"][-1] == summary["end_time"] < 30
    assert not list(out.rglob(".quadcosim.lock"))
    assert list(temp.iterdir()) == []


def test_a_signal_noted_as_the_with_ends_arms_no_watchdog():
    """The listener thread may read a signal's byte just before the `with` ends and note it
    just after: it must then arm nothing. Armed, faulthandler would end this process
    HARD_STOP_SECONDS later (it once ended a test worker so)."""
    from quadcosim.orchestrator.engine.interrupts import NotedInterrupt

    interrupt = NotedInterrupt()
    with interrupt:
        pass
    interrupt._note(signal.SIGTERM, None)  # the listener, late
    assert not interrupt.pressed and interrupt._watchdog is None
    with interrupt:  # the next run's `with` notes it as before
        interrupt._note(signal.SIGTERM, None)
        assert interrupt.pressed and interrupt._watchdog is not None
    assert interrupt._watchdog is None
