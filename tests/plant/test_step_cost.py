"""Parameters that set the work of one step declare a maximum (issue 27, defect 4): with
n_substeps only ">= 1", `--set plant.n_substeps=1e6` passed every check and one step took
minutes."""

import subprocess
import sys
import time
from dataclasses import fields
from pathlib import Path

import pytest

from quadcosim.orchestrator.engine.interface import read_interface
from quadcosim.plant.parameters import MAX_SUBSTEPS, PlantParameters
from quadcosim.plant.vehicle import Quadrotor
from quadcosim.quantity import Bounds, declared_range, quantity

REPO = Path(__file__).resolve().parents[2]


def test_a_per_step_cost_without_a_maximum_cannot_be_declared():
    with pytest.raises(ValueError, match="must declare a finite maximum"):
        quantity(1, "", "iterations per step", bounds=Bounds(1), per_step_cost=True)
    with pytest.raises(ValueError, match="must declare a finite maximum"):
        quantity(1, "", "iterations per step", per_step_cost=True)


def test_every_per_step_cost_declares_its_maximum_in_the_fmu(fmu_dir):
    variables = read_interface(fmu_dir / "QuadrotorPlant.fmu").variables
    costs = [f for f in fields(PlantParameters) if f.metadata.get("per_step_cost")]
    assert [f.name for f in costs] == ["n_substeps"]
    for f in costs:
        assert variables[f.name].maximum == declared_range(f)[1] == MAX_SUBSTEPS


def test_n_substeps_is_a_per_step_cost_with_a_maximum_a_step_can_afford():
    n_substeps = next(f for f in fields(PlantParameters) if f.name == "n_substeps")
    assert n_substeps.metadata["per_step_cost"] and declared_range(n_substeps) == (1, MAX_SUBSTEPS)
    vehicle = Quadrotor(PlantParameters(n_substeps=MAX_SUBSTEPS))
    began = time.perf_counter()
    vehicle.step([0.0] * 4, [0.0] * 3, 1e-3)
    assert time.perf_counter() - began < 1.0  # one step at the maximum: well under a second
    assert PlantParameters(n_substeps=MAX_SUBSTEPS + 1).problems() == [
        f"n_substeps = {MAX_SUBSTEPS + 1} must lie in [1, {MAX_SUBSTEPS}]"]


@pytest.mark.parametrize("value", ["1e6", "2147483647"])
def test_the_cli_refuses_a_step_cost_over_the_maximum(fmu_dir, value):
    result = subprocess.run([sys.executable, "-m", "quadcosim", "run", "--set",
                             f"plant.n_substeps={value}", "--stop-time", "0.01", "--fmu-dir",
                             str(fmu_dir), "--quiet"], cwd=REPO, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert f"above the maximum {MAX_SUBSTEPS}" in result.stderr
