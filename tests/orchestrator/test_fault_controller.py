"""An exception inside a PythonFMU's doStep (fault_controller.py in the paper loop, from an SSP
as `quadcosim export-ssp` writes it) under both algorithms: the run fails, exit 1, naming the
FMU, the call and the time, with every row before it kept."""

import logging

import pytest

from quadcosim.fmu_wrappers.build import build
from quadcosim.fmu_wrappers.catalog import FmuSpec
from quadcosim.orchestrator.cli.commands import run_command
from quadcosim.orchestrator.engine.recorder import read_results

STRIKES = 0.05  # the step from 0.05 s on raises


@pytest.fixture(scope="module")
def fault_ssp(fmu_dir, tmp_path_factory):
    folder = tmp_path_factory.mktemp("fault_ssp")
    controller = build(FmuSpec("FaultController", "tests.orchestrator.fault_controller"), folder)
    ssp = folder / "fault.ssp"
    assert command("export-ssp", "--fmu-dir", fmu_dir, "--controller", controller, "--set",
                   "controller.fault=1", "--set", f"controller.strike_time={STRIKES}",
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
