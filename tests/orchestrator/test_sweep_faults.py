"""A sweep whose runs meet faults inside their controller FMU (fault_controller.py, in place of
IDA-PBC): the run that segfaults is a failed row (its worker died, and again on the retry), the
run that hangs in its doStep is a timeout row although the master cannot look at its deadline,
and the run without a fault completes."""

import csv
import shutil
from pathlib import Path

import pytest

from quadcosim.fmu_wrappers.build import build
from quadcosim.fmu_wrappers.catalog import FmuSpec
from quadcosim.orchestrator.engine.interrupts import STOP_SECONDS
from quadcosim.orchestrator.studies.scenarios import BLOCKS, CONTROLLERS
from tests.cli_runner import quadcosim

TIMEOUT = 1.0


@pytest.fixture(scope="module")
def faulty_fmu_dir(fmu_dir, tmp_path_factory) -> Path:
    """The project's FMUs, with FaultController.fmu as IdaPbcController.fmu."""
    folder = tmp_path_factory.mktemp("faulty_fmus")
    for name in [*BLOCKS.values(), CONTROLLERS["backstepping"]]:
        (folder / name).symlink_to(fmu_dir / name)
    built = build(FmuSpec("FaultController", "tests.orchestrator.fault_controller"),
                  tmp_path_factory.mktemp("fault_controller"))
    shutil.copy(built, folder / CONTROLLERS["idapbc"])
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
