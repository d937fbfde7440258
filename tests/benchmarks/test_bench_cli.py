"""benchmarks/bench.py as a command: options out of range and missing FMUs are refused before
anything runs, each named with what would be valid; a section that fails or is interrupted
ends the run with a message, not a traceback, and keeps what the sections before it measured
in results.partial.json, leaving the last complete run's results.json alone."""

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from orchestrator.master import RunResult

REPO = Path(__file__).resolve().parents[2]
BENCH = REPO / "benchmarks" / "bench.py"
sys.path.insert(0, str(REPO / "benchmarks"))
try:
    import bench
    import loops
finally:
    sys.path.remove(str(REPO / "benchmarks"))


def run_bench(*options: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(BENCH), *options], capture_output=True,
                          text=True, timeout=120)


def test_every_option_out_of_range_is_named_at_once(fmu_dir: Path, tmp_path: Path) -> None:
    done = run_bench("--fmus", str(fmu_dir), "--out", str(tmp_path), "--reps", "0",
                     "--growth-reps", "-2", "--stop", "-1", "--vehicle-stop", "0.0105",
                     "--profile-stop", "inf", "--budget", "nan")
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    for named in ("--reps 0: must be a whole number >= 1", "--growth-reps -2:",
                  "--stop -1: must be a simulated time > 0 s in whole 0.001 s steps",
                  "--vehicle-stop 0.0105:", "not a whole number of 0.001 s steps",
                  "--profile-stop inf:", "--budget nan:"):
        assert named in done.stderr
    for fine in ("--peer-reps", "--breakdown-stop", "--block-steps"):
        assert fine not in done.stderr.split("out of range:")[1]
    assert list(tmp_path.iterdir()) == []  # refused before anything ran


def test_missing_fmus_are_refused_before_anything_runs(tmp_path: Path) -> None:
    done = run_bench("--fmus", str(tmp_path / "none"), "--out", str(tmp_path))
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert "QuadrotorPlant.fmu" in done.stderr and "make fmus" in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_defaults_are_in_range() -> None:
    args = bench.build_parser().parse_args([])
    assert bench.argument_problems(args, 1e-3) == []


def fake_sections(monkeypatch, failure: BaseException) -> None:
    """Section 1 measures something, the breakdown fails with `failure`, nothing after it
    may run."""
    monkeypatch.setattr(bench, "closed_loop_section", lambda *a: {"measured": 1.25})

    def breakdown(*a):
        raise failure

    def never(*a):
        raise AssertionError("a section after the failed one ran")

    monkeypatch.setattr(bench, "breakdown_section", breakdown)
    for name in ("blocks_section", "growth_section", "profile_section", "memory_section"):
        monkeypatch.setattr(bench, name, never)


@pytest.mark.parametrize("failure, code, said", [
    (RuntimeError("plant FMU: fmi2DoStep returned Error"), 1,
     "failed: RuntimeError: plant FMU: fmi2DoStep returned Error"),
    (KeyboardInterrupt(), 130, "interrupted"),
])
def test_a_failing_section_keeps_the_sections_before_it(monkeypatch, capsys, fmu_dir: Path,
                                                        tmp_path: Path, failure, code: int,
                                                        said: str) -> None:
    fake_sections(monkeypatch, failure)
    (tmp_path / "results.json").write_text('{"the last complete run": true}\n')
    args = bench.build_parser().parse_args(["--fmus", str(fmu_dir), "--out", str(tmp_path)])
    assert bench.benchmark(args, SimpleNamespace(), tmp_path) == code
    err = capsys.readouterr().err
    assert "section '1b. breakdown of (a) - (b)' " + said in err
    assert "Traceback" not in err
    partial = json.loads((tmp_path / bench.PARTIAL).read_text(encoding="utf-8"))
    assert partial["closed_loop"] == {"measured": 1.25}
    assert "breakdown" not in partial and "targets" not in partial
    assert partial["stopped"]["section"] == "1b. breakdown of (a) - (b)"
    assert any("breakdown" in line for line in partial["stopped"]["traceback"])
    assert json.loads((tmp_path / "results.json").read_text()) == {"the last complete run": True}
    assert not (tmp_path / "results.md").exists()


def test_a_complete_run_removes_a_failed_runs_partial_results(monkeypatch, fmu_dir: Path,
                                                              tmp_path: Path) -> None:
    (tmp_path / bench.PARTIAL).write_text("{}\n")
    monkeypatch.setattr(bench, "markdown", lambda r: "# results\n")
    bench.write_results(tmp_path, {"targets": []})
    assert not (tmp_path / bench.PARTIAL).exists()
    assert (tmp_path / "results.md").read_text() == "# results\n"


def run_result(status: str, message: str = "") -> RunResult:
    return RunResult(status, message, 0.5, 500, 0.1, ["time"], {})


def test_a_run_that_did_not_complete_is_no_measurement() -> None:
    loops.require_completed(run_result("completed"), "quadcosim run")
    with pytest.raises(RuntimeError, match="quadcosim run failed: plant left the domain"):
        loops.require_completed(run_result("failed", "plant left the domain"), "quadcosim run")
    # the master catches Ctrl-C and returns: the benchmark stops as for Ctrl-C
    with pytest.raises(KeyboardInterrupt):
        loops.require_completed(run_result("interrupted", "interrupted by the user"), "run")
