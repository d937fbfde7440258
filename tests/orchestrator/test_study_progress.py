"""`quadcosim study` shows a bar with percentage and ETA per law on a terminal, and a line per
phase on a terminal and off it (issue 28: `make demo` was silent for 10-15 s)."""

import os
import pty
import subprocess
import sys

import pytest

from quadcosim.orchestrator.engine.recorder import progress_text
from tests.cli_runner import REPO, quadcosim

PHASES = ["study: drawing figures", "study: writing the table and report"]


@pytest.mark.parametrize("t, elapsed, text", [
    (0.0, 0.0, "L [..........]   0 %  ETA    ? s"),
    (25.0, 1.0, "L [##........]  25 %  ETA  3.0 s"),
    (100.0, 4.0, "L [##########] 100 %  ETA  0.0 s"),
])
def test_the_bar_shows_the_share_done_and_the_time_left(t, elapsed, text):
    assert progress_text("L", t, 0.0, 100.0, elapsed, width=10, detail=False) == text
    assert "real time" in progress_text("L", t, 0.0, 100.0, elapsed)  # run's own line


def test_off_a_terminal_a_study_prints_a_line_per_phase_and_no_bar(tmp_path, fmu_dir):
    run = quadcosim("study", "--controller", "idapbc", "--stop-time", "0.5", "--output",
                    tmp_path / "study", fmu_dir=fmu_dir)
    assert run.returncode == 0, run.stderr
    assert run.stderr.splitlines() == ["study: running idapbc", *PHASES]


@pytest.mark.slow
def test_on_a_terminal_a_study_draws_each_laws_bar_then_its_phases(tmp_path, fmu_dir):
    """Both laws side by side for 5 s (long enough for the bar to be redrawn)."""
    parent, child = pty.openpty()
    env = {**os.environ, "QUADCOSIM_FMU_DIR": str(fmu_dir)}
    study = subprocess.Popen([sys.executable, "-m", "quadcosim", "study", "--stop-time", "5",
                              "--output", str(tmp_path / "study")], cwd=REPO, env=env,
                             stdin=subprocess.DEVNULL, stdout=child, stderr=child)
    os.close(child)
    shown = b""
    while chunk := _read(parent):
        shown += chunk
    os.close(parent)
    assert study.wait(timeout=300) == 0
    text = shown.decode()
    assert text.startswith("study: running idapbc and backstepping side by side")
    bars = text[:text.index(PHASES[0])]
    for law in ("IDA-PBC [", "backstepping ["):
        assert law in bars
    assert " %  ETA " in bars and "\r" in bars  # redrawn in place
    assert text.index(PHASES[0]) < text.index(PHASES[1]) < text.index("study written to")


def _read(fd: int) -> bytes:
    """What the pty gives next; b"" once the child closed it (Linux reports EIO then)."""
    try:
        return os.read(fd, 4096)
    except OSError:
        return b""
