"""A study of a foreign plant takes the parameters of its figures from that plant (its
modelDescription's start values and the run's --set), not from the built-in plant's; a plant
that does not declare what the hover effort needs gets no such row, and is told so."""

import json
import re
import zipfile
from pathlib import Path

import pytest

from quadcosim.fmu_wrappers.build import build_file
from quadcosim.orchestrator.engine.interface import read_interface
from quadcosim.orchestrator.studies.metrics import hover_of
from quadcosim.orchestrator.studies.report import HOVER_EFFORT, table_markdown
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario
from quadcosim.orchestrator.studies.study import metrics_from_csv
from tests.cli_runner import quadcosim

HEAVY_KG = 3.1
HEAVY_PLANT = f'''"""The project's quadrotor with another mass, known to the study by path."""

from dataclasses import dataclass

from quadcosim.fmu_wrappers.base import parameters_of
from quadcosim.fmu_wrappers.plant import INPUTS, OUTPUTS
from quadcosim.fmu_wrappers.plant import QuadrotorPlant as Fmi2Slave
from quadcosim.plant.parameters import PlantParameters
from quadcosim.quantity import POSITIVE, quantity


@dataclass
class HeavyParameters(PlantParameters):
    m: float = quantity({HEAVY_KG!r}, "kg", "Total mass", bounds=POSITIVE)


class HeavyPlant(Fmi2Slave):
    PARAMETERS = HeavyParameters
    VARIABLES = INPUTS + OUTPUTS + parameters_of(HeavyParameters)
'''
THRUST = 1.0e-5  # b, given with --set
G = 9.81


@pytest.fixture(scope="module")
def heavy_plant(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("heavy")
    script = folder / "heavy_plant.py"
    script.write_text(HEAVY_PLANT)
    fmu, problems = build_file(script, folder / "elsewhere")
    assert problems == [], problems
    return fmu


def without_thrust_coefficient(fmu: Path, folder: Path) -> Path:
    """A copy of the plant whose modelDescription calls b 'thrust_gain': a plant that
    declares m and g but no b (the FMU runs as before: it is set by value reference)."""
    copy = folder / "Renamed.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(copy, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb'name="b"', b'name="thrust_gain"', data)
            dst.writestr(info, data)
    return copy


def study(fmu_dir: Path, plant: Path, out: Path, *extra: str):
    return quadcosim("study", "--controller", "idapbc", "--plant", plant, *extra,
                     "--stop-time", "1", "--quiet", "--fmu-dir", fmu_dir, "--output", out)


@pytest.mark.slow
def test_the_hover_effort_follows_the_foreign_plant_and_its_overrides(heavy_plant, fmu_dir,
                                                                      tmp_path):
    assert read_interface(heavy_plant).variables["m"].start_value == HEAVY_KG
    out = tmp_path / "study"
    done = study(fmu_dir, heavy_plant, out, "--set", f"plant.b={THRUST}")
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "idapbc" / "summary.json").read_text())
    assert summary["components"]["plant"]["fmu"] == "HeavyPlant.fmu"
    assert summary["components"]["plant"]["parameters_as_run"]["m"] == HEAVY_KG
    table = json.loads((out / "table.json").read_text())["idapbc"]
    hover = HEAVY_KG * G / (4 * THRUST)
    recomputed = metrics_from_csv(out / "idapbc", [], hover)[HOVER_EFFORT]
    built_in = metrics_from_csv(out / "idapbc", [], 2.24 * G / (4 * 9.5e-6))[HOVER_EFFORT]
    assert table[HOVER_EFFORT] == pytest.approx(recomputed, rel=1e-12)
    assert abs(recomputed - built_in) > 0.1 * recomputed  # the built-in plant's is far off
    assert "control effort beyond hover" in (out / "table.md").read_text()
    assert "beyond hover is left out" not in done.stdout


@pytest.mark.slow
def test_a_plant_without_the_hover_parameters_gets_no_hover_row(heavy_plant, fmu_dir,
                                                                tmp_path):
    renamed = without_thrust_coefficient(heavy_plant, tmp_path)
    out = tmp_path / "study"
    done = study(fmu_dir, renamed, out)
    assert done.returncode == 0, done.stderr
    why = ("the plant Renamed.fmu declares no parameter b (the hover Omega^2 is m g / (4 b cos "
           "alpha))")
    assert done.stdout.count("note: the control effort beyond hover is left out") == 1
    assert f"note: the control effort beyond hover is left out: {why}" in done.stdout
    for text in ((out / "table.md").read_text(), (out / "report.md").read_text()):
        assert "| control effort beyond hover" not in text
        assert f"The control effort beyond hover is left out: {why}." in text
    assert json.loads((out / "table.json").read_text())["idapbc"][HOVER_EFFORT] is None


def test_hover_of_says_why_a_plant_gives_none(fmu_dir, tmp_path):
    loop = closed_loop(load_scenario(), fmu_dir, "idapbc")
    assert hover_of(loop, "plant") == (pytest.approx(2.24 * G / (4 * 9.5e-6)), None)
    assert hover_of(loop.with_parameters({"plant.g": 0.0}), "plant") == (None, (
        "the plant QuadrotorPlant.fmu's m g / (4 b cos alpha) is not positive (m = 2.24, "
        "g = 0.0, b = 9.5e-06, alpha = 0.0)"))
    assert hover_of(loop, "reference") == (None, (
        "the plant ReferenceTrajectory.fmu declares no parameters m, g, b (the hover Omega^2 "
        "is m g / (4 b cos alpha))"))
    assert hover_of(loop, "observer") == (None, "the system has no component 'observer'")


def test_a_row_left_out_is_said_under_the_table():
    metrics = {HOVER_EFFORT: None, "control_effort_rad2_per_s": 5.0}
    text = table_markdown({"idapbc": metrics}, {HOVER_EFFORT: "no m"})
    assert "| control effort, integral of sum Omega_i^2 [rad2/s] | 5 |" in text
    assert "beyond hover" not in text.split("\n\n")[0]
    assert text.endswith("\n\nThe control effort beyond hover is left out: no m.\n")
