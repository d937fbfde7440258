"""Sweeps on Dask: the embedded LocalCluster, a real `dask scheduler` with two `dask worker`
processes, rows equal to the point run alone, failures as rows, timeout, resume after kill -9.

One small sweep (6 runs of 2 s; the third point of each law starts pitching at 50 rad/s, out
of the model's domain within a few steps) is run once per module on the embedded cluster and
compared against by the other tests; the real cluster is started once too."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadcosim.orchestrator.studies.run import run_system
from quadcosim.orchestrator.studies.scenarios import PAPER, closed_loop, load_scenario
from quadcosim.orchestrator.studies.sweep.cluster import Cluster
from quadcosim.orchestrator.studies.sweep.results import read_rows, rewrite_sorted
from quadcosim.orchestrator.studies.sweep.runner import run_sweep
from quadcosim.orchestrator.studies.sweep.spec import build_spec
from quadcosim.orchestrator.studies.sweep.task import Task, run_task

FMUS = Path("fmus")
ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
SPEC = {"controller": "both", "stop_time": 2.0,
        "zip": [{"plant.noise_seed": [1, 2, 3], "plant.theta_dot0": [0.0, 0.0, 50.0]}]}


def sweep_spec():
    return build_spec(SPEC, FMUS)


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local")
    outcome = run_sweep(sweep_spec(), out, Cluster(workers=2), echo=lambda _text: None)
    assert not outcome.interrupted and outcome.runs_this_session == 6
    return out


def expected_cell(value) -> str:
    if value is None:
        return ""
    return repr(value) if isinstance(value, float) else str(value)


@pytest.mark.slow
def test_rows_streamed_sorted_and_failures_are_rows(local_sweep):
    columns, rows = read_rows(local_sweep / "runs.csv")
    assert [r["run_id"] for r in rows] == [str(i) for i in range(6)]
    assert [r["controller"] for r in rows] == ["idapbc"] * 3 + ["backstepping"] * 3
    assert [r["point"] for r in rows] == ["0", "1", "2"] * 2
    assert columns[:7] == ["run_id", "point", "controller", "plant.noise_seed",
                           "plant.theta_dot0", "seed", "status"]
    assert "position_error_rms_after_10s_m" in columns and "max_abs_phi_deg" in columns
    statuses = [r["status"] for r in rows]
    assert statuses == ["completed", "completed", "diverged"] * 2
    for row in rows:
        if row["status"] == "diverged":
            assert "left the model's domain" in row["message"]
            assert 0.0 < float(row["end_time_s"]) < 1.0
        else:
            assert float(row["end_time_s"]) == 2.0 and row["message"] == ""
    record = json.loads((local_sweep / "sweep.json").read_text())
    assert record["state"] == "finished" and record["runs"] == 6
    assert record["counts"] == {"completed": 4, "failed": 0, "diverged": 2, "timeout": 0}
    assert set(record["fmu_sha256"]) >= {"QuadrotorPlant.fmu", "IdaPbcController.fmu"}
    assert record["versions"]["distributed"] and record["throughput_runs_per_s"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("run_id", [1, 3, 5])
def test_a_row_equals_the_point_run_alone(local_sweep, run_id, tmp_path):
    """As `quadcosim run --controller C --set ... --stop-time 2` builds and runs it."""
    spec = sweep_spec()
    run = next(r for r in spec.runs() if r.run_id == run_id)
    scenario = load_scenario(PAPER)
    system = closed_loop(scenario, FMUS, run.controller).with_parameters(
        spec.overrides(run)).with_experiment(stop=2.0)
    outcome = run_system(system, tmp_path, scenario.algorithm, scenario.output_interval)
    row = read_rows(local_sweep / "runs.csv")[1][run_id]
    assert row["status"] == {"completed": "completed", "failed": "diverged"}[
        outcome.result.status]
    assert row["end_time_s"] == repr(outcome.result.end_time)
    assert row["message"] == outcome.result.message
    for name, value in outcome.summary["metrics"].items():
        assert row[name] == expected_cell(value), name


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(10)


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """`dask scheduler` and two single-threaded `dask worker` processes on 127.0.0.1 (a free
    port), stopped however the tests end."""
    from distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL,
             "cwd": tmp_path_factory.mktemp("dask")}
    processes = [subprocess.Popen([BIN / "dask", "scheduler", "--host", "127.0.0.1", "--port",
                                   str(port), "--no-dashboard"], **quiet)]
    try:
        processes += [subprocess.Popen([BIN / "dask", "worker", address, "--nthreads", "1",
                                        "--no-dashboard", "--no-nanny"], **quiet)
                      for _ in range(2)]
        with Client(address, timeout="90s") as client:
            client.wait_for_workers(2, timeout=90)
        yield address, processes[1:]
    finally:
        for process in processes:
            stop(process)


@pytest.mark.slow
def test_a_real_dask_cluster_gives_the_same_runs_csv(local_sweep, dask_cluster, tmp_path):
    out = tmp_path / "remote"
    run_sweep(sweep_spec(), out, Cluster(scheduler=dask_cluster[0]), echo=lambda _text: None)
    assert (out / "runs.csv").read_bytes() == (local_sweep / "runs.csv").read_bytes()


@pytest.mark.slow
def test_resume_after_kill_9_equals_the_uninterrupted_sweep(local_sweep, dask_cluster,
                                                            tmp_path):
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(SPEC))
    out = tmp_path / "killed"
    command = [sys.executable, "-m", "quadcosim", "sweep", str(spec_file), "--scheduler",
               dask_cluster[0], "--fmu-dir", str(ROOT / "fmus"), "--output", str(out)]
    sweep = subprocess.Popen(command, cwd=ROOT, start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for_rows(out / "runs.csv", 2, sweep)
        assert sweep.poll() is None, "the sweep ended before it could be killed"
        os.killpg(sweep.pid, signal.SIGKILL)  # no clean-up, no sorting, no sweep.json update
    finally:
        if sweep.poll() is None:
            os.killpg(sweep.pid, signal.SIGKILL)
        sweep.wait(10)
    before = read_rows(out / "runs.csv")[1]
    assert 2 <= len(before) < 6
    outcome = run_sweep(sweep_spec(), out, Cluster(scheduler=dask_cluster[0]), resume=True,
                        echo=lambda _text: None)
    assert outcome.runs_this_session == 6 - len(before)  # only the missing ones ran
    assert (out / "runs.csv").read_bytes() == (local_sweep / "runs.csv").read_bytes()
    record = json.loads((out / "sweep.json").read_text())
    assert record["state"] == "finished"
    assert len(record["sessions"]) == 1  # the killed one never got to record its own
    run_sweep(sweep_spec(), out, Cluster(scheduler=dask_cluster[0]), resume=True,
              echo=lambda _text: None)  # nothing left to run: a session all the same
    record = json.loads((out / "sweep.json").read_text())
    assert [s["runs"] for s in record["sessions"]] == [6 - len(before), 0]
    assert record["wall_time_s"] == pytest.approx(sum(s["wall_time_s"]
                                                      for s in record["sessions"]))


@pytest.mark.slow
def test_a_lost_scheduler_stops_the_sweep_and_resume_finishes_it(local_sweep, tmp_path):
    """The scheduler killed mid-sweep: exit 1 once the client gives up reconnecting (10 s),
    the rows so far kept whole; --resume on another cluster ends with the same runs.csv."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": tmp_path}
    scheduler = subprocess.Popen([BIN / "dask", "scheduler", "--host", "127.0.0.1", "--port",
                                  str(port), "--no-dashboard"], **quiet)
    worker = subprocess.Popen([BIN / "dask", "worker", address, "--nthreads", "1",
                               "--no-dashboard", "--no-nanny"], **quiet)
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(SPEC))
    out = tmp_path / "lost"
    sweep = subprocess.Popen([sys.executable, "-m", "quadcosim", "sweep", str(spec_file),
                              "--scheduler", address, "--fmu-dir", str(ROOT / "fmus"),
                              "--output", str(out), "--no-report"], cwd=ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_for_rows(out / "runs.csv", 1, sweep)
        assert sweep.poll() is None, "the sweep ended before its scheduler could be killed"
        scheduler.kill()
        _, error = sweep.communicate(timeout=60)
    finally:
        for process in (sweep, worker, scheduler):
            stop(process)
    assert sweep.returncode == 1, error
    assert f"lost the Dask scheduler {address}" in error and "--resume" in error
    assert "Traceback" not in error
    before = read_rows(out / "runs.csv")[1]
    assert 1 <= len(before) < 6
    assert json.loads((out / "sweep.json").read_text())["state"] == "stopped"
    outcome = run_sweep(sweep_spec(), out, Cluster(workers=1), resume=True,
                        echo=lambda _text: None)
    assert outcome.runs_this_session == 6 - len(before)
    assert (out / "runs.csv").read_bytes() == (local_sweep / "runs.csv").read_bytes()


def wait_for_rows(path: Path, count: int, process: subprocess.Popen) -> None:
    """Until `path` holds `count` rows, or the process ended, or 90 s passed."""
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and process.poll() is None:
        if path.is_file() and len(read_rows(path)[1]) >= count:
            return
        time.sleep(0.02)


@pytest.mark.slow
def test_a_worker_killed_mid_run_has_its_run_retried(local_sweep, dask_cluster, tmp_path):
    """Last of the module: it leaves the cluster one worker."""
    address, workers = dask_cluster
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(SPEC))
    out = tmp_path / "retried"
    sweep = subprocess.Popen([sys.executable, "-m", "quadcosim", "sweep", str(spec_file),
                              "--scheduler", address, "--fmu-dir", str(ROOT / "fmus"),
                              "--output", str(out)], cwd=ROOT, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    try:
        wait_for_rows(out / "runs.csv", 1, sweep)  # both workers busy: 6 runs, 2 workers
        workers[0].kill()
        _, error = sweep.communicate(timeout=120)
    finally:
        stop(sweep)
    assert sweep.returncode == 0, error
    assert (out / "runs.csv").read_bytes() == (local_sweep / "runs.csv").read_bytes()


def test_a_half_written_last_line_is_left_out(tmp_path):
    path = tmp_path / "runs.csv"
    path.write_text("run_id,status\n1,completed\n0,failed\n2,compl")
    columns, rows = read_rows(path)
    assert rows == [{"run_id": "1", "status": "completed"}, {"run_id": "0", "status": "failed"}]
    rewrite_sorted(path, columns, rows)
    assert path.read_text() == "run_id,status\n0,failed\n1,completed\n"


def test_a_run_over_its_timeout_is_a_timeout_row():
    spec = build_spec({"controller": "idapbc", "stop_time": 20.0,
                       "grid": {"plant.noise_seed": [1]}}, FMUS)
    run = next(spec.runs())
    row = run_task(Task(run, str(PAPER), str(FMUS), spec.overrides(run), 20.0, 0.05))
    assert row["status"] == "timeout" and "--timeout of 0.05 s" in row["message"]
    assert 0 < row["end_time_s"] < 20.0
    assert row["position_error_rms_m"] > 0  # the metrics of the rows it had


def test_a_task_whose_worker_died_twice_is_a_failed_row():
    """What the client makes of Dask's KilledWorker (raised once the retry is spent)."""
    from types import SimpleNamespace

    from distributed.scheduler import KilledWorker

    from quadcosim.orchestrator.studies.sweep.runner import _row_of

    class Lost:  # the two things _row_of asks of a distributed Future
        status = "error"

        def exception(self):
            worker = SimpleNamespace(address="tcp://127.0.0.1:1")
            return KilledWorker("quadcosim-sweep-run-4", worker, allowed_failures=1)

    run = next(r for r in sweep_spec().runs() if r.run_id == 4)
    row = _row_of(Lost(), run)
    assert row["status"] == "failed" and row["run_id"] == 4 and row["seed"] == run.seed
    assert "died, and again on the retry" in row["message"]
    assert row["plant.theta_dot0"] == run.values["plant.theta_dot0"]


def test_a_kept_trajectory_is_the_run_alone_downsampled(tmp_path):
    """One row every 0.1 s (every 10th of the 10 ms output rows), values exactly those of
    results.csv of the same point run alone."""
    from quadcosim.orchestrator.engine.recorder import read_results

    spec = sweep_spec()
    run = next(r for r in spec.runs() if r.run_id == 0)
    row = run_task(Task(run, str(PAPER), str(FMUS), spec.overrides(run), 2.0, None,
                        str(tmp_path / "kept"), 0.1))
    assert row["status"] == "completed"
    kept = read_results(tmp_path / "kept" / "run_0.csv")
    scenario = load_scenario(PAPER)
    system = closed_loop(scenario, FMUS, "idapbc").with_parameters(
        spec.overrides(run)).with_experiment(stop=2.0)
    full = run_system(system, tmp_path / "alone", scenario.algorithm,
                      scenario.output_interval).data
    assert len(kept) == 21 and kept.dtype.names == full.dtype.names
    assert [round(t, 9) for t in kept["time"]] == [round(0.1 * i, 9) for i in range(21)]
    for name in kept.dtype.names:
        assert list(kept[name]) == list(full[name][::10]), name


def _worker_settings() -> dict:
    import dask

    from quadcosim.orchestrator.studies.sweep.cluster import QUIET_CLUSTER

    return {key: dask.config.get(key) for key in QUIET_CLUSTER}


def test_embedded_workers_run_quiet_unless_the_user_set_otherwise():
    """Dask's housekeeping wakes the worker's one thread away from the FMU loop; the embedded
    cluster turns it down, except where the user's Dask config chose a value of its own."""
    import dask
    from distributed import Client

    from quadcosim.orchestrator.studies.sweep.cluster import QUIET_CLUSTER, local_cluster

    with dask.config.set({"distributed.admin.tick.interval": "50ms"}), local_cluster(1) as \
            cluster, Client(cluster) as client:
        (seen,) = client.run(_worker_settings).values()
    assert seen == {**QUIET_CLUSTER, "distributed.admin.tick.interval": "50ms"}
