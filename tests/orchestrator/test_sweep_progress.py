"""The sweep's progress line: done, not completed, running and queued, runs/s and an ETA."""

import io

from quadcosim.orchestrator.studies.sweep.progress import Progress


def test_the_line_tells_running_from_queued_and_projects_the_end():
    progress = Progress(10, already=2, stream=io.StringIO())
    progress.running(8, threads=2)  # the client keeps 4 per worker thread in flight
    progress.finished("completed")
    progress.finished("diverged")
    now = progress.start + 4.0  # 2 runs of this session in 4 s: 0.5 runs/s, 6 left
    assert progress.line(now) == ("sweep: 4/10 done (1 not completed), 2 running, 6 queued, "
                                  "0.50 runs/s, ETA 0m12s")
    progress.running(1)  # the last one: the thread count stays known
    assert "1 running, 0.50" in progress.line(now)


def test_off_a_terminal_a_line_is_written_at_the_end_and_not_redrawn():
    stream = io.StringIO()
    progress = Progress(2, stream=stream)
    progress.running(2, threads=2)
    progress.finished("completed")  # within 30 s of the start: shown once, at the first
    progress.finished("completed")  # the last: always shown
    progress.close()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue() and lines[-1].startswith("sweep: 2/2 done")
