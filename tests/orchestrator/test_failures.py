"""A failing run stops cleanly: a clear message, a non-zero exit, every row so far on disk."""

import contextlib
import json
import logging
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections import deque
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from quadcosim.fmu_wrappers.build import build
from quadcosim.fmu_wrappers.catalog import FmuSpec
from quadcosim.orchestrator.engine.fmu import FmuInstance, initialization_problems
from quadcosim.orchestrator.engine.master import Master, Observer, RunError
from quadcosim.orchestrator.engine.recorder import (
    SEND_BYTES,
    CsvRecorder,
    MemoryRecorder,
    read_results,
)
from quadcosim.orchestrator.engine.system import Component, Experiment, System
from quadcosim.orchestrator.studies.run import run_system
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario
from tests.cli_runner import quadcosim

REPO = Path(__file__).resolve().parents[2]


def test_plant_discard_stops_the_run_with_the_state_and_keeps_results(fmu_dir, tmp_path):
    # The literal damping reading 1 makes the vehicle flip within seconds (docs/damping.md).
    out = tmp_path / "run"
    result = quadcosim("run", "--controller", "idapbc", "--set", "controller.damping=1",
                       "--stop-time", "30", "--fmu-dir", str(fmu_dir), "--output", str(out),
                       "--quiet")
    assert result.returncode == 1
    line = result.stderr.strip().splitlines()[0]
    assert line.startswith("error: run failed: plant: fmi2DoStep returned Discard at t = ")
    assert "quadrotor left the model's domain" in line and "theta = " in line
    data = read_results(out / "results.csv")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["end_time"] < 30
    assert data["time"][-2] <= summary["end_time"] <= data["time"][-1]
    assert abs(data["plant.theta"][-1]) >= 1.55  # the last row shows the state that left
    assert len(data) >= round(summary["end_time"] / 0.01)


def test_a_study_with_a_failed_run_says_so_everywhere_and_exits_1(fmu_dir, tmp_path):
    # 20 kN along x at 1 s tips the IDA-PBC vehicle over: the step from 1.138 s leaves the
    # domain (theta past 89 deg at 1.139 s). The backstepping vehicle is thrown far off too but
    # keeps |theta| < 89 deg, so its run completes the 2 s.
    out = tmp_path / "study"
    result = quadcosim("study", "--stop-time", "2", "--set", "disturbance.t_x=1", "--set",
                       "disturbance.amplitude=20000", "--fmu-dir", str(fmu_dir), "--output",
                       str(out), "--quiet")
    assert result.returncode == 1
    error = result.stderr.strip().splitlines()
    assert len(error) == 1 and error[0].startswith(
        "error: the idapbc run failed: plant: fmi2DoStep returned Discard at t = 1.138 s")
    table = json.loads((out / "table.json").read_text())
    assert (table["idapbc"]["status"], table["backstepping"]["status"]) == ("failed",
                                                                             "completed")
    assert table["idapbc"]["end_time_s"] == pytest.approx(1.138, abs=1e-9)
    assert table["backstepping"]["end_time_s"] == pytest.approx(2.0, abs=1e-9)
    assert "left the model's domain" in table["idapbc"]["message"]
    markdown = (out / "table.md").read_text()
    assert markdown.startswith("| metric | IDA-PBC (failed at t = 1.138 s) | backstepping |")
    assert "Not completed: IDA-PBC failed at t = 1.138 s." in markdown
    assert markdown in result.stdout
    report = (out / "report.md").read_text()
    assert "**The IDA-PBC run failed at t = 1.138 s**: plant: fmi2DoStep returned Discard" in report
    # 2 s could not have settled whether or not a run failed: the reason given is the length.
    assert "The runs are shorter than 11 s" in report and "No comparison" not in report
    assert read_results(out / "idapbc" / "results.csv")["time"][-1] >= 1.13
    assert all((out / name).stat().st_size > 0 for name in ("fig3_path.png", "energy.png"))


def test_an_fmus_discard_message_is_logged_as_an_error_under_its_instance(fmu_dir, caplog):
    # FMU messages go to logging.getLogger("quadcosim.fmu.<instance>") at the level their
    # status maps to: what --verbose shows, and what an embedding program filters on.
    system = closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=30.0)
    system = system.with_parameters({"controller.damping": 1})  # flips within seconds
    with caplog.at_level(logging.DEBUG, logger="quadcosim.fmu"):
        result = Master(system).run([])
    assert result.status == "failed" and "Discard" in result.message
    told = [r for r in caplog.records if "left the model's domain" in r.getMessage()]
    assert [(r.name, r.levelno) for r in told] == [("quadcosim.fmu.plant", logging.ERROR)]


@pytest.fixture(scope="module")
def faulty_fmu(tmp_path_factory) -> Path:
    return build(FmuSpec("FaultyController", "tests.orchestrator.faulty_controller"),
                 tmp_path_factory.mktemp("faulty"))


def test_an_exception_inside_a_controller_fmu_is_reported_and_results_kept(fmu_dir, faulty_fmu,
                                                                           tmp_path):
    system = closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=2.0)
    components = [replace(c, fmu=faulty_fmu, parameters={}) if c.name == "controller" else c
                  for c in system.components]
    outcome = run_system(replace(system, components=components), tmp_path)
    assert outcome.result.status == "failed"
    message = outcome.result.message
    assert message.startswith("controller: fmi2GetReal returned Error at t = 0.2 s: ")
    assert "ZeroDivisionError" in message and "\n" not in message
    data = read_results(tmp_path / "results.csv")
    assert data["time"][-1] == pytest.approx(0.2, abs=1e-9)
    assert len(data) == 21  # 0, 0.01, ..., 0.19 recorded, then the failure instant


@pytest.mark.parametrize(("messages", "told"), [
    # The FMU's own Error or Discard text wins over pythonfmu's Fatal wrapper logged after it,
    ([(3, "division by zero in the torque"), (4, "Fatal py exception encountered: [doStep]"
                                             "\nZeroDivisionError('x')")],
     "division by zero in the torque"),
    ([(2, "left the domain"), (0, "a later remark")], "left the domain"),
    ([(3, "older error"), (2, "newer discard")], "newer discard"),
    # else the last message, pythonfmu's wrapper reduced to the repr it carries.
    ([(0, "a remark"), (4, "Fatal py exception encountered: [doStep]\nValueError('v')")],
     "ValueError('v')"),
    ([], ""),
])
def test_a_failure_names_the_fmus_own_error_text_first(messages, told):
    instance = FmuInstance.__new__(FmuInstance)  # last_message reads only the messages
    instance.messages = deque(messages)
    assert instance.last_message() == told


def at_a_terminal() -> None:
    """In the child before exec: SIGINT as a command typed at a terminal gets it, whatever this
    test process inherited (a background job's is ignored, and the child would keep that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def ignoring_ctrl_c() -> None:
    """In the child before exec: SIGINT ignored, as a background job (`cmd &`, nohup) has it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize("command", [["run", "--stop-time", "3"], ["study", "--stop-time", "3"]])
def test_a_command_started_with_ctrl_c_ignored_keeps_ignoring_it(fmu_dir, tmp_path, command):
    process = subprocess.Popen([sys.executable, "-m", "quadcosim", *command, "--fmu-dir",
                                str(fmu_dir), "--output", str(tmp_path / "out"), "--quiet"],
                               cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, preexec_fn=ignoring_ctrl_c)
    presses = 0
    while process.poll() is None:  # from the imports to the study's figures
        os.kill(process.pid, signal.SIGINT)
        presses += 1
        time.sleep(0.05)  # a 3 s run ends within about 1 s on a fast host
    assert process.returncode == 0 and presses > 5, process.stderr.read()


def test_ctrl_c_stops_cleanly_and_keeps_results(fmu_dir, tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "quadcosim", "run", "--fmu-dir", str(fmu_dir),
               "--output", str(out), "--quiet"]
    process = subprocess.Popen(command, cwd=REPO, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, preexec_fn=at_a_terminal)
    csv = out / "results.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not csv.exists() or csv.stat().st_size < 20_000):
        time.sleep(0.1)
    os.kill(process.pid, signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130
    assert "interrupted at t = " in stderr and "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    data = read_results(csv)
    assert 0 < data["time"][-1] < 100 and len(data) == round(data["time"][-1] / 0.01) + 1
    assert data["time"][-1] == summary["end_time"]  # the last row is where it stopped


def test_a_killed_run_keeps_every_row_it_had_sent(fmu_dir, tmp_path):
    # SIGKILL gives the run no chance to clean up; the CSV writer process then writes what it
    # had received (at most flush_seconds = 1 s behind) and every line on disk is whole.
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text('{"status": "completed"}')  # an earlier run's
    command = [sys.executable, "-m", "quadcosim", "run", "--fmu-dir", str(fmu_dir),
               "--output", str(out), "--quiet"]
    process = subprocess.Popen(command, cwd=REPO, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    csv = out / "results.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not csv.exists() or csv.stat().st_size < 20_000):
        time.sleep(0.05)
    process.kill()
    process.wait(timeout=30)
    size, still = -1, 0
    while still < 5 and time.monotonic() < deadline:  # the writer drains its pipe, then exits
        time.sleep(0.1)
        still, size = (still + 1, size) if csv.stat().st_size == size else (0, csv.stat().st_size)
    assert csv.read_bytes().endswith(b"\n")
    data = read_results(csv)
    assert len(data) >= 20
    assert np.array_equal(data["time"], np.arange(len(data)) * 10 * 1e-3)  # t_k = k h
    assert not (out / "summary.json").exists()  # the earlier one would describe this run


def test_a_summary_that_cannot_be_written_fails_the_run_and_says_why(fmu_dir, tmp_path):
    (tmp_path / "summary.json").mkdir()  # in the way of the file
    system = closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=0.1)
    outcome = run_system(system, tmp_path)
    assert outcome.result.status == "failed" and outcome.summary["status"] == "failed"
    assert f"writing {tmp_path / 'summary.json'} failed" in outcome.result.message
    assert len(read_results(tmp_path / "results.csv")) == 11  # the rows are kept
    assert not list(tmp_path.glob(".summary.json.part"))  # no partial file left behind


class KillWriterAt(Observer):
    """Kills the CSV recorder's writer process at a given simulated time (a disk gone bad),
    once it has written at least `rows` rows (the batches it was sent by then hold 200)."""

    def __init__(self, recorder: CsvRecorder, t_kill: float, rows: int) -> None:
        self.recorder, self.t_kill, self.rows = recorder, t_kill, rows

    def record(self, row: list) -> None:
        if row[0] == self.t_kill:
            deadline = time.monotonic() + 30.0
            while (self.recorder.path.read_bytes().count(b"\n") - 1 < self.rows
                   and time.monotonic() < deadline):
                time.sleep(0.01)
            self.recorder.writer.kill()


def test_a_dead_results_writer_fails_the_run_and_keeps_the_rows_so_far(fmu_dir, tmp_path):
    system = closed_loop(load_scenario(), fmu_dir, "backstepping").with_experiment(stop=10.0)
    csv = CsvRecorder(tmp_path / "results.csv", batch_rows=50)
    result = Master(system).run([csv, KillWriterAt(csv, 2.0, rows=150)])
    assert result.status == "failed" and result.end_time < 10.0
    assert result.message.startswith("CsvRecorder failed at t = ")
    assert "OSError: writing " in result.message and "results.csv failed" in result.message
    assert (tmp_path / "results.csv").read_bytes().endswith(b"\n")
    data = read_results(tmp_path / "results.csv")
    # Whole rows, in order from the start: every row it had written when it died, and what
    # else it had taken from its pipe, which may end anywhere in a 50-row batch (it formats
    # what each read brings); never a row recorded after the kill.
    assert 150 <= len(data) <= 201 and data["time"][-1] <= 2.0
    assert np.array_equal(data["time"], np.arange(len(data)) * 10 * 1e-3)  # t_k = k h


def test_results_csv_reads_back_every_value_exactly(tmp_path):
    special = [0.0, -0.0, 5e-324, 1.7976931348623157e308, math.pi, -1e-300, 373, math.inf,
               -math.inf, math.nan]
    rng = random.Random(7)
    rows = [[k * 0.01, *special, *(rng.uniform(-1e6, 1e6) for _ in range(30))]
            for k in range(700)]  # several batches
    csv = CsvRecorder(tmp_path / "results.csv", batch_rows=64)
    columns = [f"c.v{i}" for i in range(len(rows[0]) - 1)]
    csv.start(None, columns)
    for row in rows:
        csv.record(row)
    csv.finish(None)
    data = read_results(tmp_path / "results.csv")
    assert list(data.dtype.names) == ["time", *columns]
    back = data.view("f8").reshape(len(rows), -1)
    assert back.shape == (700, 41)
    assert np.array_equal(back, np.array(rows), equal_nan=True)
    assert np.array_equal(np.signbit(back[:, 2]), np.ones(700, bool))  # -0.0 stays -0.0


class CountingRecorder(CsvRecorder):
    """A CsvRecorder that notes how many rows each send carries."""

    def start(self, system, columns) -> None:
        super().start(system, columns)
        self.sends, self.width = [], len(columns) + 1

    def _send(self) -> None:
        self.sends.append(len(self.batch) // self.width)
        super()._send()


@pytest.mark.parametrize("width", [48, SEND_BYTES // 8 + 100])  # the paper loop's; one row > a send
def test_sends_hold_what_fits_in_send_bytes_and_rows_read_back(tmp_path, width):
    rows = [[k * 0.01, *(float(k * width + i) for i in range(width - 1))] for k in range(200)]
    csv = CountingRecorder(tmp_path / "results.csv")
    csv.start(None, [f"c.v{i}" for i in range(width - 1)])
    for row in rows:
        csv.record(row)
    csv.finish(None)
    per_send = max(1, SEND_BYTES // (8 * width))
    assert csv.sends[:-1] == [per_send] * (len(csv.sends) - 1)  # the last one: what is left
    assert sum(csv.sends) == len(rows)
    back = read_results(tmp_path / "results.csv").view("f8").reshape(len(rows), -1)
    assert np.array_equal(back, np.array(rows))


def test_an_fmu_that_fails_to_instantiate_fails_the_run_and_frees_the_others(fmu_dir, tmp_path,
                                                                             monkeypatch):
    from fmpy.fmi2 import FMU2Slave

    freed, instantiate = [], FMU2Slave.instantiate

    def refuse_the_plant(self, **kwargs):
        if self.instanceName == "plant":
            raise Exception("Failed to instantiate model")  # what fmpy raises for NULL
        instantiate(self, **kwargs)

    def count_frees(self):
        freed.append(self.instanceName)
        self.fmi2FreeInstance(self.component)
        self.freeLibrary()

    monkeypatch.setattr(FMU2Slave, "instantiate", refuse_the_plant)
    monkeypatch.setattr(FMU2Slave, "freeInstance", count_frees)
    system = closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=0.1)
    (tmp_path / "results.csv").write_text("time,plant.x\n0,1\n")  # an earlier run's
    outcome = run_system(system, tmp_path)
    assert outcome.result.status == "failed" and outcome.result.steps == 0
    assert not (tmp_path / "results.csv").exists()  # no rows of another run shown as its own
    assert outcome.result.message.startswith("plant: fmi2Instantiate failed")
    before = [c.name for c in system.components][:[c.name for c in system.components]
                                                   .index("plant")]
    assert freed == before  # made before the plant, freed; nothing else was made
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"


class InterruptAt(Observer):
    """Sends this process `presses` SIGINTs when it sees its first row (Ctrl-C pressed)."""

    def __init__(self, presses: int) -> None:
        self.presses, self.rows = presses, 0

    def record(self, row: list) -> None:
        self.rows += 1
        for _ in range(self.presses if self.rows == 1 else 0):
            signal.raise_signal(signal.SIGINT)


def test_ctrl_c_stops_within_poll_steps_whatever_the_output_interval(fmu_dir, default_sigint):
    from quadcosim.orchestrator.engine.master import POLL_STEPS

    system = closed_loop(load_scenario(), fmu_dir, "backstepping").with_experiment(stop=5.0)
    result = Master(system, output_interval=5.0).run([InterruptAt(1)])  # rows at 0 and 5 s
    assert result.status == "interrupted"
    assert 0 < result.steps <= POLL_STEPS


def test_presses_in_a_row_stop_the_run_once_and_leave_no_handler_behind(fmu_dir, default_sigint):
    system = closed_loop(load_scenario(), fmu_dir, "backstepping").with_experiment(stop=5.0)
    before = signal.getsignal(signal.SIGINT)
    memory = MemoryRecorder()
    result = Master(system).run([memory, InterruptAt(3)])
    assert result.status == "interrupted" and result.steps == 10  # the next poll after t = 0
    assert memory.data["time"].tolist() == [0.0, 0.01]  # and the instant it stopped at
    assert signal.getsignal(signal.SIGINT) is before


def test_ctrl_c_stops_a_study_and_both_of_its_runs(fmu_dir, tmp_path):
    # The terminal's SIGINT reaches the study process only (its workers have their own process
    # group): it must forward the press and end promptly with both runs' rows kept.
    out = tmp_path / "study"
    process = subprocess.Popen([sys.executable, "-m", "quadcosim", "study", "--stop-time",
                                "100", "--fmu-dir", str(fmu_dir), "--output", str(out),
                                "--quiet"], cwd=REPO, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, preexec_fn=at_a_terminal)
    csvs = [out / c / "results.csv" for c in ("idapbc", "backstepping")]
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not all(
            c.exists() and c.stat().st_size > 20_000 for c in csvs):
        time.sleep(0.1)
    os.kill(process.pid, signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert f"interrupted; the runs so far are in {out}/ (idapbc, backstepping)" in stderr
    assert "Traceback" not in stderr
    for csv in csvs:
        summary = json.loads((csv.parent / "summary.json").read_text())
        assert summary["status"] == "interrupted" and 0 < summary["end_time"] < 100
        assert len(read_results(csv)) >= round(summary["end_time"] / 0.01)


def test_a_study_whose_parent_is_killed_stops_its_runs_and_keeps_their_rows(fmu_dir, tmp_path):
    # The workers have their own process group, so a SIGTERM to the study's process (or a
    # hang-up) does not reach them: they must notice their parent is gone and stop.
    out = tmp_path / "study"
    process = subprocess.Popen([sys.executable, "-m", "quadcosim", "study", "--stop-time",
                                "100", "--fmu-dir", str(fmu_dir), "--output", str(out),
                                "--quiet"], cwd=REPO, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    csvs = [out / c / "results.csv" for c in ("idapbc", "backstepping")]
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not all(
            c.exists() and c.stat().st_size > 20_000 for c in csvs):
        time.sleep(0.1)
    process.terminate()
    process.wait(timeout=30)
    summaries = [csv.parent / "summary.json" for csv in csvs]
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not all(s.exists() for s in summaries):
        time.sleep(0.1)
    for summary in summaries:
        assert json.loads(summary.read_text())["status"] == "interrupted"


def test_an_exception_in_a_worker_reaches_the_caller(fmu_dir, tmp_path):
    from quadcosim.orchestrator.studies.batch import run_controllers
    from quadcosim.orchestrator.studies.scenarios import PAPER

    (tmp_path / "a_file").write_text("")
    with pytest.raises(RunError, match="cannot make the output folder .*a_file/(idapbc|"
                                       "backstepping): Not a directory"):  # whichever is first
        run_controllers(PAPER, ("idapbc", "backstepping"), fmu_dir, tmp_path / "a_file", {},
                        0.1)


class PressOnFinish(Observer):
    """Ctrl-C pressed again while the run winds up (a second press, or `timeout -s INT`'s
    signal to the process and then to its group)."""

    def finish(self, result) -> None:
        signal.raise_signal(signal.SIGINT)


def test_a_press_while_an_interrupted_run_winds_up_loses_no_row(fmu_dir, tmp_path,
                                                                  default_sigint):
    system = closed_loop(load_scenario(), fmu_dir, "backstepping").with_experiment(stop=5.0)
    csv = CsvRecorder(tmp_path / "results.csv")
    try:
        result = Master(system).run([InterruptAt(1), PressOnFinish(), csv])  # csv finishes last
    except KeyboardInterrupt:
        pytest.fail("the second press got through the wind-up")
    assert result.status == "interrupted"
    data = read_results(tmp_path / "results.csv")
    assert data["time"][-1] == pytest.approx(result.end_time, abs=1e-12)  # the stop instant


def test_a_press_as_a_run_ends_is_passed_on_once_its_files_are_whole(fmu_dir, tmp_path,
                                                                     default_sigint):
    # Passed on: a study running one controller after the other must not start the next.
    system = closed_loop(load_scenario(), fmu_dir, "backstepping").with_experiment(stop=1.0)
    with pytest.raises(KeyboardInterrupt):
        run_system(system, tmp_path, observers=[PressOnFinish()])
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "completed"
    assert len(read_results(tmp_path / "results.csv")) == 101


@pytest.fixture(scope="module")
def ctrl_c_fmu(tmp_path_factory) -> Path:
    return build(FmuSpec("CtrlCBlock", "tests.orchestrator.ctrl_c_block"),
                 tmp_path_factory.mktemp("ctrl_c"))


def pressing(fmu_dir: Path, ctrl_c_fmu: Path) -> System:
    """A block that presses Ctrl-C from inside its initialization, then the plant."""
    return System([Component("presser", ctrl_c_fmu),
                   Component("plant", fmu_dir / "QuadrotorPlant.fmu")], [],
                  Experiment(stop=0.05))


def test_a_press_inside_an_fmu_while_checking_values_is_an_interrupt_not_its_problem(
        fmu_dir, ctrl_c_fmu, tmp_path, monkeypatch, default_sigint):
    # `quadcosim validate` and `export-ssp` take each FMU through initialization: a press
    # there was reported as "presser: fmi2ExitInitializationMode returned Fatal ...".
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with pytest.raises(KeyboardInterrupt):
        initialization_problems(pressing(fmu_dir, ctrl_c_fmu))
    assert list(tmp_path.iterdir()) == []  # every unpacked copy removed
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_press_inside_an_fmu_interrupts_a_run_at_its_first_poll(fmu_dir, ctrl_c_fmu,
                                                                 default_sigint):
    result = Master(pressing(fmu_dir, ctrl_c_fmu)).run()
    assert result.status == "interrupted" and result.steps == 0


def test_a_run_started_with_ctrl_c_ignored_keeps_ignoring_it(fmu_dir, ctrl_c_fmu):
    # A background job (`cmd &` in a script, nohup) inherits SIGINT ignored.
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        result = Master(pressing(fmu_dir, ctrl_c_fmu)).run()
        assert initialization_problems(pressing(fmu_dir, ctrl_c_fmu)) == []
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
    assert result.ok and result.steps == 50


@pytest.fixture
def small_disk(tmp_path):
    """An 8 MiB tmpfs: room for a 60 s run of the paper loop, by the run's own estimate."""
    mount = tmp_path / "disk"
    mount.mkdir()
    try:
        made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(mount)],
                              capture_output=True).returncode == 0
    except OSError:  # no mount command
        made = False
    if not made:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    yield mount
    subprocess.run(["umount", "--lazy", str(mount)])


def fill(folder: Path) -> None:
    """Write into `folder` until its disk takes no more, as another program would."""
    with contextlib.suppress(OSError), open(folder / "filler", "wb") as filler:
        while True:
            filler.write(b"\0" * 65536)
            filler.flush()


def test_a_full_disk_fails_the_run_and_the_rows_on_it_read_back(fmu_dir, small_disk):
    """The run starts with room enough (it checks), then another writer fills the disk."""
    out = small_disk / "run"
    run = subprocess.Popen([sys.executable, "-m", "quadcosim", "run", "--controller",
                            "backstepping", "--stop-time", "60", "--fmu-dir", str(fmu_dir),
                            "--output", str(out), "--quiet"], cwd=REPO, text=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while (not (out / "results.csv").is_file() or (out / "results.csv").stat().st_size
               < 20_000) and run.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        fill(small_disk)
        _, error = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait(10)
    assert run.returncode == 1, error
    assert "Traceback" not in error
    assert error.startswith("error: run failed: CsvRecorder failed at t = ")
    assert f"writing {out / 'results.csv'} failed" in error
    assert "No space left on device" in error
    assert f"the rows recorded until the failure are in {out / 'results.csv'}" in error
    assert not (out / "summary.json").exists() and not (out / ".summary.json.part").exists()
    data = read_results(out / "results.csv")  # whole rows; the one the disk cut is left out
    assert 10 < len(data) < 6001
    assert np.array_equal(data["time"], np.arange(len(data)) * 10 * 1e-3)


def test_parameter_values_from_numpy_reach_the_summary(fmu_dir, tmp_path):
    system = closed_loop(load_scenario(), fmu_dir, "backstepping").with_experiment(stop=0.1)
    system = system.with_parameters({"plant.noise_seed": np.int64(5), "plant.m": np.float32(2)})
    outcome = run_system(system, tmp_path)
    assert outcome.result.status == "completed", outcome.result.message
    plant = json.loads((tmp_path / "summary.json").read_text())["components"]["plant"]
    assert plant["parameters"]["noise_seed"] == 5 and plant["parameters"]["m"] == 2.0
