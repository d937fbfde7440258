"""Instances kept between runs (engine.reuse): a reused instance gives bit-identical rows to a
fresh one, after runs with other parameters, after a run that left the model's domain and
after one stopped by a failing FMU call; a rebuilt FMU file is unpacked and instantiated
again; a process that reuses does not grow sys.path."""

import shutil
import sys
from pathlib import Path

import pytest

from quadcosim.orchestrator.engine.interface import read_interface
from quadcosim.orchestrator.engine.master import Master
from quadcosim.orchestrator.engine.recorder import MemoryRecorder
from quadcosim.orchestrator.engine.reuse import InstanceKeeper
from quadcosim.orchestrator.studies.batch import study_system
from quadcosim.orchestrator.studies.scenarios import load_scenario

FMUS = Path("fmus")
STOP = 1.5
POINT = {"plant.noise_seed": 7, "plant.m": 1.1}  # the run compared
OTHER = {"plant.noise_seed": 3, "plant.m": 0.9, "plant.x0": 0.5}  # a run in between
DIVERGING = {"plant.theta_dot0": 50.0}  # out of the model's domain within a few steps


def rows_of(controller: str, overrides: dict, algorithm: str, fmu_dir: Path = FMUS,
            keeper: InstanceKeeper | None = None) -> tuple[str, list]:
    scenario = load_scenario()
    system = study_system(scenario, fmu_dir, controller, overrides, STOP)
    recorder = MemoryRecorder()
    result = Master(system, algorithm, scenario.output_interval, keeper=keeper).run([recorder])
    return result.status, recorder.rows


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("controller", ["idapbc", "backstepping"])
def test_reused_instances_give_the_rows_of_fresh_ones(controller, algorithm):
    status, fresh = rows_of(controller, POINT, algorithm)
    assert status == "completed" and len(fresh) > 100
    keeper = InstanceKeeper()
    try:
        assert rows_of(controller, OTHER, algorithm, keeper=keeper)[0] == "completed"
        assert rows_of(controller, DIVERGING, algorithm, keeper=keeper)[0] == "failed"
        status, reused = rows_of(controller, POINT, algorithm, keeper=keeper)
        assert status == "completed"
        assert keeper.reused >= 4  # the third run found every instance kept
        assert reused == fresh  # bit for bit: floats compared with ==
        assert rows_of(controller, POINT, algorithm, keeper=keeper)[1] == fresh
    finally:
        keeper.close()


def test_reused_fmi3_instances_give_the_rows_of_fresh_ones():
    fmi3 = FMUS / "fmi3"
    status, fresh = rows_of("idapbc", POINT, "gauss-seidel", fmi3)
    assert status == "completed"
    keeper = InstanceKeeper()
    try:
        rows_of("idapbc", OTHER, "gauss-seidel", fmi3, keeper)
        rows_of("idapbc", DIVERGING, "gauss-seidel", fmi3, keeper)
        assert rows_of("idapbc", POINT, "gauss-seidel", fmi3, keeper)[1] == fresh
        assert keeper.reused >= 4
    finally:
        keeper.close()


def test_an_instance_that_reported_error_is_freed_not_kept():
    plant = (FMUS / "QuadrotorPlant.fmu").resolve()
    keeper = InstanceKeeper()
    try:
        rows_of("idapbc", POINT, "gauss-seidel", keeper=keeper)
        kept = keeper.take("plant", read_interface(plant), plant)
        assert keeper.reused == 1
        kept.failed_status = 3  # as after a call that returned fmi2Error
        keeper.give_back(kept, plant)
        assert keeper.take("plant", read_interface(plant), plant) is not kept
        assert keeper.reused == 1
    finally:
        keeper.close()


def test_a_rebuilt_fmu_is_unpacked_and_instantiated_again(tmp_path):
    fmus = tmp_path / "fmus"
    shutil.copytree(FMUS, fmus)
    keeper = InstanceKeeper()
    try:
        _, before = rows_of("idapbc", POINT, "gauss-seidel", fmus, keeper)
        copy = fmus / "QuadrotorPlant.fmu"
        folder = keeper.pool.unzip(copy)
        shutil.copyfile(FMUS / "QuadrotorPlant.fmu", tmp_path / "new.fmu")
        (tmp_path / "new.fmu").replace(copy)  # a rebuild moves a new file into place
        reused = keeper.reused
        _, after = rows_of("idapbc", POINT, "gauss-seidel", fmus, keeper)
        assert after == before
        assert keeper.reused == reused + 3  # all but the plant
        assert not folder.exists() and keeper.pool.unzip(copy) != folder
    finally:
        keeper.close()


def test_reuse_adds_nothing_to_the_module_search_path():
    keeper = InstanceKeeper()
    try:
        rows_of("idapbc", POINT, "gauss-seidel", keeper=keeper)
        searched = list(sys.path)
        for _ in range(3):
            rows_of("idapbc", OTHER, "gauss-seidel", keeper=keeper)
        assert sys.path == searched
    finally:
        keeper.close()
