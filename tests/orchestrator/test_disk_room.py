"""A run or a sweep and the disk it writes to: refused before it starts when what it would
write does not fit, and a sweep stopped with every whole row kept when the disk fills all the
same."""

import io
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from quadcosim.orchestrator.studies import room
from quadcosim.orchestrator.studies.sweep.cluster import Cluster
from quadcosim.orchestrator.studies.sweep.progress import Progress
from quadcosim.orchestrator.studies.sweep.results import (
    RunsWriteError,
    RunsWriter,
    header,
    read_rows,
)
from quadcosim.orchestrator.studies.sweep.runner import run_sweep
from quadcosim.orchestrator.studies.sweep.spec import build_spec
from quadcosim.orchestrator.studies.sweep.task import Task, run_task

FMUS = Path("fmus")


def spec(runs: int = 4, stop: float = 0.5):
    return build_spec({"controller": "idapbc", "stop_time": stop, "seeds": runs}, FMUS)


def quiet_sweep(sweep_spec, out: Path, **options):
    return run_sweep(sweep_spec, out, Cluster(workers=1), echo=lambda _t: None,
                     progress=Progress(sweep_spec.run_count(), stream=io.StringIO()), **options)


def test_the_trajectory_shape_counts_the_rows_a_kept_trajectory_has():
    # 0..20 s every 0.01 s: 2001 recorded rows; one in 10 kept, and the last one
    assert room.trajectory_shape(20.0, 0.01, 0.1, 31) == (202, 31)
    assert room.trajectory_shape(20.0, 0.01, 0.001, 31) == (2002, 31)  # never below one row


def test_a_sweep_planning_more_than_the_free_space_is_refused_with_an_interval_that_fits(
        tmp_path, monkeypatch):
    sweep_spec = spec(runs=200, stop=20.0)
    free = 50_000_000  # 50 MB: 200 trajectories of every recorded row take far more
    monkeypatch.setattr(room.shutil, "disk_usage", lambda _p: type("U", (), {"free": free}))
    with pytest.raises(room.DiskRoomError) as refused:
        quiet_sweep(sweep_spec, tmp_path / "s", trajectory_every_s=0.01)
    message = str(refused.value)
    assert "200 runs would write up to" in message and "50.0 MB free" in message
    fitting = float(message.split("give --keep-trajectories ")[1].split()[0])
    columns = int(message.split(" columns per run")[0].split()[-1])
    shape = room.trajectory_shape(20.0, 0.01, fitting, columns)
    runs_columns = len(header(sweep_spec.varied))
    assert room.planned_bytes(200, runs_columns, shape) <= room.HEADROOM * free
    assert room.planned_bytes(200, runs_columns, room.trajectory_shape(
        20.0, 0.01, fitting / 2, columns)) > room.HEADROOM * free  # and not needlessly large
    assert not (tmp_path / "s" / "runs.csv").exists()  # nothing ran, nothing written


def test_the_estimate_is_not_below_what_a_sweep_writes(tmp_path):
    out = tmp_path / "s"
    sweep_spec = spec(runs=2, stop=1.0)
    quiet_sweep(sweep_spec, out, trajectory_every_s=0.05)
    written = sum(f.stat().st_size for f in (out / "trajectories").iterdir())
    written += (out / "runs.csv").stat().st_size
    columns = len(read_rows(out / "runs.csv")[0])
    header = (out / "trajectories" / "run_0.csv").read_text().splitlines()
    shape = room.trajectory_shape(1.0, 0.01, 0.05, len(header[0].split(",")))
    # 101 recorded rows, one in 5 kept: 21, the last among them (else one more is written)
    assert shape[0] - 1 == len(header) - 1 == 21
    assert written <= room.planned_bytes(2, columns, shape) < 3 * written


def test_a_full_disk_stops_the_sweep_with_the_rows_so_far_kept(tmp_path, monkeypatch):
    out = tmp_path / "s"
    sweep_spec = spec(runs=6)
    append = RunsWriter.append

    def append_until_full(self, row):
        if self.rows == 3:
            raise RunsWriteError("cannot write runs.csv: No space left on device")
        append(self, row)

    monkeypatch.setattr(RunsWriter, "append", append_until_full)
    with pytest.raises(RunsWriteError):
        quiet_sweep(sweep_spec, out)
    _, rows = read_rows(out / "runs.csv")
    assert len(rows) == 3 and [int(r["run_id"]) for r in rows] == sorted(int(r["run_id"])
                                                                         for r in rows)
    assert json.loads((out / "sweep.json").read_text())["state"] == "stopped"
    monkeypatch.setattr(RunsWriter, "append", append)
    outcome = quiet_sweep(sweep_spec, out, resume=True)  # room again: the rest runs
    assert outcome.runs_this_session == 3
    assert [int(r["run_id"]) for r in read_rows(out / "runs.csv")[1]] == list(range(6))


WRITER = textwrap.dedent("""
    import resource, signal, sys
    from quadcosim.orchestrator.studies.sweep.results import RunsWriter, RunsWriteError
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG, as ENOSPC on a full disk
    resource.setrlimit(resource.RLIMIT_FSIZE, (5_003, 5_003))
    writer = RunsWriter(sys.argv[1], ["run_id", "message"])
    try:
        for i in range(1000):
            writer.append({"run_id": i, "message": "x" * 97})
    except RunsWriteError as error:
        print(error)
""")


def test_a_row_the_disk_does_not_take_is_cut_off_whole(tmp_path):
    csv = tmp_path / "runs.csv"
    done = subprocess.run([sys.executable, "-c", WRITER, str(csv)], capture_output=True,
                          text=True, check=True)
    text = csv.read_text()
    columns, rows = read_rows(csv)
    assert columns == ["run_id", "message"]
    assert [int(r["run_id"]) for r in rows] == list(range(len(rows)))
    assert text.endswith("\n") and 5_003 - 103 < len(text) <= 5_003  # within a row of it
    assert "File too large" in done.stdout  # EFBIG's words; ENOSPC's would be named
    assert f"the {len(rows)} rows of this session written before kept" in done.stdout


def test_a_trajectory_that_cannot_be_written_fails_its_run_and_leaves_no_partial(tmp_path):
    sweep_spec = spec(runs=1)
    run = next(sweep_spec.runs())
    (tmp_path / f"run_{run.run_id}.csv").mkdir()  # in the way, as a full disk would be
    row = run_task(Task(run, str(sweep_spec.scenario), str(FMUS), sweep_spec.overrides(run),
                        0.5, None, str(tmp_path), 0.1))
    assert row["status"] == "failed" and "run_0.csv" in row["message"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run_0.csv"]


def test_a_run_whose_results_would_not_fit_is_refused_with_an_interval_that_fits(
        tmp_path, monkeypatch, capsys):
    from quadcosim.orchestrator.cli.commands import run_command

    free = 2_000_000_000  # 2 GB: 1e5 s every 0.01 s, 48 columns, is about 12 GB
    monkeypatch.setattr(room.shutil, "disk_usage", lambda _p: type("U", (), {"free": free}))
    out = tmp_path / "long"
    assert run_command(["run", "--stop-time", "1e5", "--fmu-dir", str(FMUS.resolve()),
                        "--output", str(out)]) == 2
    error = capsys.readouterr().err
    assert "a run of 100000 s recorded every 0.01 s would write up to" in error
    interval = float(error.split("--output-interval ")[1].split()[0])
    columns = int(error.split(" columns)")[0].split()[-1])
    assert round(interval / 0.001, 9) == round(interval / 0.001)  # a whole number of steps
    rows = 1e5 / interval + 1
    assert (rows + 1) * columns * room.VALUE_BYTES <= room.HEADROOM * free
    assert not (out / "results.csv").exists()  # refused before anything was written
    room.check_run_room(out, 1e5, 0.001, interval, [columns])  # the interval named fits


def test_a_study_adds_up_its_runs_which_write_at_the_same_time(tmp_path, monkeypatch, capsys):
    """Each of the study's two runs would fit alone; the two together do not."""
    from quadcosim.orchestrator.cli.commands import run_command

    one_run = (1e4 / 0.01 + 2) * 48 * room.VALUE_BYTES  # the larger loop's results.csv
    free = int(1.5 * one_run / room.HEADROOM)
    monkeypatch.setattr(room.shutil, "disk_usage", lambda _p: type("U", (), {"free": free}))
    out = tmp_path / "study"
    assert run_command(["study", "--stop-time", "1e4", "--fmu-dir", str(FMUS.resolve()),
                        "--output", str(out)]) == 2
    error = capsys.readouterr().err
    assert "2 runs of 10000 s recorded every 0.01 s would write up to" in error
    assert "the scenario's \"output_interval\": " in error and "--output-interval" not in error
    assert not any(out.glob("*/results.csv"))
