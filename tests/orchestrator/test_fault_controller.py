"""Faults inside a PythonFMU (fault_controller.py, in the paper loop in place of IDA-PBC):
an exception in its doStep, run from an SSP as `quadcosim export-ssp` writes it under both
algorithms, fails the run (exit 1) naming the FMU, the call and the time, every row before it
kept; in a sweep, the run that segfaults is a failed row (its worker died, and again on the
retry), the run that hangs in its doStep a timeout row although the master cannot look at its
deadline, and the run without a fault completes."""

import csv
import logging
import shutil
from pathlib import Path

import pytest

from quadcosim.fmu_wrappers.build import build
from quadcosim.fmu_wrappers.catalog import FmuSpec
from quadcosim.orchestrator.cli.commands import run_command
from quadcosim.orchestrator.engine.interrupts import STOP_SECONDS
from quadcosim.orchestrator.engine.recorder import read_results
from quadcosim.orchestrator.studies.scenarios import BLOCKS, CONTROLLERS
from tests.cli_runner import quadcosim

STRIKES = 0.05  # the step from 0.05 s on raises
TIMEOUT = 1.0


@pytest.fixture(scope="module")
def fault_controller(tmp_path_factory) -> Path:
    return build(FmuSpec("FaultController", "tests.orchestrator.fault_controller"),
                 tmp_path_factory.mktemp("fault_controller"))


@pytest.fixture(scope="module")
def fault_ssp(fmu_dir, fault_controller, tmp_path_factory):
    ssp = tmp_path_factory.mktemp("fault_ssp") / "fault.ssp"
    assert command("export-ssp", "--fmu-dir", fmu_dir, "--controller", fault_controller,
                   "--set", "controller.fault=1", "--set", f"controller.strike_time={STRIKES}",
                   "-o", ssp) == 0
    return ssp


def command(*args) -> int:
    fmu_log = logging.getLogger("quadcosim.fmu")
    level = fmu_log.level
    try:
        return run_command([str(a) for a in args])
    finally:
        fmu_log.setLevel(level)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_an_exception_in_a_python_fmus_step_fails_the_run_keeping_the_rows(
        fault_ssp, tmp_path, capsys, algorithm):
    code = command("run", fault_ssp, "--algorithm", algorithm, "--stop-time", "0.2",
                   "--output-interval", "0.001", "--quiet", "--output", tmp_path)
    error = capsys.readouterr().err
    assert code == 1, error
    assert ("error: run failed: controller: fmi2DoStep returned Error at t = 0.05 s: controller: "
            "internal error at t = 0.05 s: RuntimeError: injected exception at t = 0.05 s"
            ) in error
    data = read_results(tmp_path / "results.csv")
    assert list(data["time"][:51].round(6)) == [k / 1000 for k in range(51)]
    assert len(data) == 52 and data["time"][-1] == pytest.approx(0.051)  # the failed step's end


@pytest.fixture(scope="module")
def faulty_fmu_dir(fmu_dir, fault_controller, tmp_path_factory) -> Path:
    """The project's FMUs, with FaultController.fmu as IdaPbcController.fmu."""
    folder = tmp_path_factory.mktemp("faulty_fmus")
    for name in [*BLOCKS.values(), CONTROLLERS["backstepping"]]:
        (folder / name).symlink_to(fmu_dir / name)
    shutil.copy(fault_controller, folder / CONTROLLERS["idapbc"])
    return folder


@pytest.mark.slow
def test_a_segfaulting_and_a_hanging_run_are_rows_and_the_other_completes(faulty_fmu_dir,
                                                                          tmp_path):
    out = tmp_path / "sweep"
    result = quadcosim("sweep", "--controller", "idapbc", "--fmu-dir", faulty_fmu_dir,
                       "--vary", "controller.fault=0,2,3", "--set", "controller.strike_time=0.05",
                       "--stop-time", "0.2", "--workers", "2", "--timeout", TIMEOUT,
                       "--no-report", "--output", out, timeout=240)
    assert result.returncode == 0, result.stderr  # failed runs are rows, not a failed sweep
    assert "Traceback" not in result.stderr
    with open(out / "runs.csv", newline="") as f:
        rows = {row["controller.fault"]: row for row in csv.DictReader(f)}
    assert rows["0"]["status"] == "completed" and float(rows["0"]["end_time_s"]) == 0.2
    hang = rows["2"]
    assert hang["status"] == "timeout"
    assert hang["message"].startswith(f"stopped after the --timeout of {TIMEOUT:g} s wall time, "
                                      f"in an FMU call that had not returned {STOP_SECONDS:g} s")
    assert float(hang["end_time_s"]) == pytest.approx(0.05)
    crash = rows["3"]
    assert crash["status"] == "failed"
    assert crash["message"].startswith("the worker process running it died, and again on the "
                                       "retry")
