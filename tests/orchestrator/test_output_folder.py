"""One live run per output folder (issue 27, defect 1): a second run or study into a folder in
use is refused, naming the folder and the process; the lock goes with its holder, and a stale
one left by a killed process is taken over with a note. results.csv is never written through
a symbolic link (defect 14)."""

import json
import logging
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadcosim.errors import SetupError
from quadcosim.orchestrator.engine.master import Observer
from quadcosim.orchestrator.engine.recorder import read_results
from quadcosim.orchestrator.studies.folder_lock import LOCK_NAME, FolderInUseError, folder_lock
from quadcosim.orchestrator.studies.run import run_system
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario

REPO = Path(__file__).resolve().parents[2]
HOLD = """
import sys, time
from pathlib import Path
from quadcosim.orchestrator.studies.folder_lock import folder_lock
with folder_lock(Path(sys.argv[1]), "quadcosim study"):
    print("held", flush=True)
    time.sleep(60)
"""


@pytest.fixture
def held(tmp_path):
    """An output folder whose lock another live process holds; yields (folder, its pid)."""
    folder = tmp_path / "out"
    folder.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], stdout=subprocess.PIPE,
                              text=True)
    assert holder.stdout.readline() == "held\n"
    yield folder, holder.pid
    holder.kill()
    holder.wait()


def short_loop(fmu_dir: Path, stop: float = 0.05):
    return closed_loop(load_scenario(), fmu_dir, "backstepping").with_experiment(stop=stop)


def test_a_folder_held_by_a_live_process_is_refused(fmu_dir, held):
    folder, pid = held
    (folder / "results.csv").write_text("time\n0\n")  # the live run's: left alone
    with pytest.raises(FolderInUseError, match=re.escape(
            f"the output folder {folder} is in use by process {pid} (quadcosim study on ")):
        run_system(short_loop(fmu_dir), folder)
    assert (folder / "results.csv").read_text() == "time\n0\n"
    assert issubclass(FolderInUseError, SetupError) and FolderInUseError.exit_code == 2


def test_the_cli_refuses_it_with_exit_2(fmu_dir, held):
    folder, pid = held
    result = subprocess.run([sys.executable, "-m", "quadcosim", "run", "--stop-time", "0.05",
                             "--fmu-dir", str(fmu_dir), "--output", str(folder), "--quiet"],
                            cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.startswith(f"error: the output folder {folder} is in use by process "
                                    f"{pid}")
    assert "Traceback" not in result.stderr


def test_two_runs_into_one_folder_never_mix(fmu_dir, tmp_path):
    # The defect: both exited 0, results.csv held the second run's rows, summary.json the first.
    # The first run is long (1000 s) and stopped by SIGTERM once the second was refused, so the
    # check does not depend on which of the two a loaded machine lets start first (SIGTERM, not
    # Ctrl-C: a test worker may run with SIGINT ignored, which a run inherits and keeps).
    folder = tmp_path / "results" / "backstepping"
    command = [sys.executable, "-m", "quadcosim", "run", "--controller", "backstepping",
               "--fmu-dir", str(fmu_dir), "--output", str(folder), "--quiet"]
    first = subprocess.Popen([*command, "--stop-time", "1000"], cwd=REPO,
                             stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not (folder / "results.csv").exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        second = subprocess.run([*command, "--stop-time", "1"], cwd=REPO, capture_output=True,
                                text=True, timeout=120)
        assert first.poll() is None, "the first run ended before the second was tried"
        assert second.returncode == 2 and f"{folder} is in use by process {first.pid}" in \
            second.stderr
    finally:
        first.send_signal(signal.SIGTERM)
        code = first.wait(timeout=120)
    assert code == 128 + signal.SIGTERM, first.stderr.read()
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert read_results(folder / "results.csv")["time"][-1] == summary["end_time"]


class Fails(Observer):
    def record(self, row: list) -> None:
        raise OSError("no space left")


def test_the_lock_goes_with_any_end_of_the_run(fmu_dir, tmp_path):
    outcome = run_system(short_loop(fmu_dir), tmp_path, observers=[Fails()])
    assert outcome.result.status == "failed"
    assert not (tmp_path / LOCK_NAME).exists()
    assert run_system(short_loop(fmu_dir), tmp_path).result.ok  # the folder is free again


def test_a_stale_lock_of_a_dead_process_is_taken_over_with_a_note(fmu_dir, tmp_path, caplog):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    (tmp_path / LOCK_NAME).write_text(f"{dead} somehost 2026-01-01 00:00:00 quadcosim run\n")
    with caplog.at_level(logging.WARNING):
        assert run_system(short_loop(fmu_dir), tmp_path).result.ok
    assert f"was locked by process {dead} (quadcosim run on somehost" in caplog.text
    assert "taken over" in caplog.text
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_lock_is_held_once_within_a_process_too(tmp_path):
    with folder_lock(tmp_path, "quadcosim run"), pytest.raises(FolderInUseError), \
            folder_lock(tmp_path, "quadcosim run"):
        pass
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_symbolic_link_named_results_csv_is_not_followed(fmu_dir, tmp_path):
    target = tmp_path / "elsewhere" / "victim.txt"
    target.parent.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").symlink_to(target)  # dangling: the run would have created it
    assert run_system(short_loop(fmu_dir), out).result.ok
    assert not target.exists()
    assert not (out / "results.csv").is_symlink() and len(read_results(out / "results.csv")) == 6


@pytest.mark.slow
def test_a_study_holds_its_folder(fmu_dir, held):
    folder, pid = held
    result = subprocess.run([sys.executable, "-m", "quadcosim", "study", "--stop-time", "0.05",
                             "--fmu-dir", str(fmu_dir), "--output", str(folder), "--quiet"],
                            cwd=REPO, capture_output=True, text=True, timeout=120,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    assert result.returncode == 2, result.stderr
    assert f"{folder} is in use by process {pid}" in result.stderr
    assert not (folder / "idapbc").exists()
