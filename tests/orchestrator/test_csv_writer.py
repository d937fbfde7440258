"""The results.csv writer process (orchestrator/engine/csv_writer.py), driven through its pipe as
CsvRecorder drives it: rows arrive whole whatever the reads cut, a cut last row is an error, and
its memory does not grow with the number of sends."""

import contextlib
import csv as pycsv
import random
import resource
import signal
import subprocess
import sys
import time
from array import array
from pathlib import Path

import numpy as np
import pytest

from quadcosim.orchestrator.engine.recorder import WRITER, CsvRecorder

COLUMNS = 48  # the paper loop's 47 outputs and the time


def start_writer(csv: Path) -> subprocess.Popen:
    csv.write_text("")
    return subprocess.Popen([sys.executable, "-I", "-S", str(WRITER), str(csv), str(COLUMNS)],
                            stdin=subprocess.PIPE, stderr=subprocess.PIPE)


def rows_of_every_width(rng: random.Random, n: int) -> list[list[float]]:
    """Values whose %.17g texts range from '0' to 23 characters, so every string the writer
    makes has its own length."""
    def value() -> float:
        r = rng.random()
        if r < 0.2:
            return 0.0
        if r < 0.3:
            return float(rng.randint(-9, 9))
        return rng.gauss(0.0, 1.0) * 10.0 ** rng.randint(-300, 300)

    return [[value() for _ in range(COLUMNS)] for _ in range(n)]


def test_rows_cut_anywhere_by_the_reads_arrive_whole_and_exact(tmp_path):
    rng = random.Random(7)
    rows = rows_of_every_width(rng, 400)
    data = array("d", [v for row in rows for v in row]).tobytes()
    writer = start_writer(tmp_path / "out.csv")
    at = 0
    while at < len(data):  # pieces of 1 byte to 3 rows, each flushed: reads end mid-row
        size = rng.randint(1, 3 * 8 * COLUMNS)
        writer.stdin.write(data[at:at + size])
        writer.stdin.flush()
        at += size
        if rng.random() < 0.05:
            time.sleep(0.002)  # let the writer read what has come so far
    writer.stdin.close()
    assert writer.wait() == 0, writer.stderr.read().decode()
    lines = (tmp_path / "out.csv").read_text().splitlines()
    assert [[float(v) for v in line.split(",")] for line in lines] == rows


def test_a_cut_last_row_is_reported(tmp_path):
    writer = start_writer(tmp_path / "out.csv")
    writer.stdin.write(array("d", [1.0] * (COLUMNS + 3)).tobytes())
    writer.stdin.close()
    assert writer.wait() == 1
    assert "24 bytes of an incomplete row at the end" in writer.stderr.read().decode()
    assert (tmp_path / "out.csv").read_text().count("\n") == 1


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc")
def test_memory_does_not_grow_with_the_sends(tmp_path):
    """3000 sends of 1-85 rows: after the first 500 the peak RSS grew by 1.66 MB when the
    writer made fresh objects of the read's size at every read (glibc heap fragmentation; in a
    1000 s run it reached 35 MB against 10 MB at 20 s) and grows by 0.31 MB now (measured)."""
    rng = random.Random(1)
    rows = [array("d", row) for row in rows_of_every_width(rng, 2000)]
    writer = start_writer(tmp_path / "out.csv")

    def peak_kb() -> int:
        status = Path(f"/proc/{writer.pid}/status").read_text().splitlines()
        return int(next(line for line in status if line.startswith("VmHWM")).split()[1])

    for k in range(3000):
        batch = array("d")
        for _ in range(rng.randint(1, 85)):
            batch.extend(rows[rng.randrange(len(rows))])
        writer.stdin.write(batch)
        writer.stdin.flush()
        if k == 500:
            warm = peak_kb()
    grown = peak_kb() - warm
    writer.stdin.close()
    assert writer.wait() == 0
    assert grown < 1024, f"the writer grew by {grown} kB"


def test_a_full_disk_cuts_the_file_back_to_its_last_whole_row(tmp_path):
    """A file size limit (RLIMIT_FSIZE: EFBIG, as ENOSPC on a full disk) mid-row: the file ends
    with its last whole row, which numpy.loadtxt and Python's csv then read."""
    csv = tmp_path / "out.csv"
    csv.write_text(",".join(f"c{i}" for i in range(COLUMNS)) + "\n")
    limit = 20_011  # no row boundary falls there

    def limited() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of the process killed
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    rows = rows_of_every_width(random.Random(3), 100)  # about 90 kB of text
    writer = subprocess.Popen([sys.executable, "-I", "-S", str(WRITER), str(csv), str(COLUMNS)],
                              stdin=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=limited)
    with contextlib.suppress(BrokenPipeError):
        writer.stdin.write(array("d", [v for row in rows for v in row]).tobytes())
        writer.stdin.close()
    assert writer.wait() == 1
    assert "cut back to its last whole row" in writer.stderr.read().decode()
    data = csv.read_bytes()
    assert data.endswith(b"\n") and limit - 24 * COLUMNS < len(data) <= limit  # within a row of it
    kept = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    assert kept.tolist() == rows[:len(kept)]
    with csv.open(newline="") as f:
        assert all(len(row) == COLUMNS for row in pycsv.reader(f))


def test_a_symbolic_link_as_results_csv_is_not_followed(tmp_path):
    target = tmp_path / "elsewhere.txt"
    link = tmp_path / "results.csv"
    link.symlink_to(target)  # dangling
    with pytest.raises(OSError):
        CsvRecorder(link).start(None, ["a"])
    writer = subprocess.run([sys.executable, "-I", "-S", str(WRITER), str(link), "1"],
                            input=b"", capture_output=True)
    assert writer.returncode == 1 and b"Too many levels of symbolic links" in writer.stderr
    assert not target.exists()
