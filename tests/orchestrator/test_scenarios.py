"""Scenario files: the paper's loads, and every malformed one is refused with all its problems
named."""

import json
import os
import re

import pytest

from quadcosim.orchestrator.engine.checks import check_system
from quadcosim.orchestrator.engine.system import Experiment
from quadcosim.orchestrator.studies.scenarios import (
    PAPER,
    ScenarioError,
    closed_loop,
    load_scenario,
)


def test_the_paper_scenario_is_the_papers_experiment():
    scenario = load_scenario(PAPER)
    assert scenario.experiment == Experiment(0.0, 100.0, 0.001)
    assert (scenario.controller, scenario.algorithm, scenario.output_interval) == (
        "idapbc", "gauss-seidel", 0.01)
    assert scenario.parameters["plant"] == {"noise_std_lin": 0.2, "noise_std_ang": 0.2,
                                            "noise_seed": 1}


@pytest.mark.parametrize("controller", ["idapbc", "backstepping"])
def test_the_loop_carries_the_scenarios_parameters_to_each_component(fmu_dir, controller):
    scenario = load_scenario(PAPER)
    assert scenario.parameters["plant"] == {"noise_std_lin": 0.2, "noise_std_ang": 0.2,
                                            "noise_seed": 1}
    system = closed_loop(scenario, fmu_dir, controller)
    assert sorted(c.name for c in system.components) == ["controller", "disturbance", "plant",
                                                         "reference"]
    for component in system.components:
        assert component.parameters == scenario.parameters.get(component.name, {})


def test_a_scenarios_controller_block_serves_both_controllers(fmu_dir, tmp_path):
    # One file for both: each controller takes the gains it has, both take what both have; a
    # name neither has stays, and the checks name it.
    (tmp_path / "mine.json").write_text(json.dumps({"parameters": {"controller": {
        "kp_3": 60.0, "c_1": 3.0, "m": 2.5, "kp3": 1.0}}}))
    scenario = load_scenario(tmp_path / "mine.json")
    given = {c: closed_loop(scenario, fmu_dir, c).component("controller").parameters
             for c in ("idapbc", "backstepping")}
    assert given == {"idapbc": {"kp_3": 60.0, "m": 2.5, "kp3": 1.0},
                     "backstepping": {"c_1": 3.0, "m": 2.5, "kp3": 1.0}}
    problems = check_system(closed_loop(scenario, fmu_dir, "backstepping"))
    assert len(problems) == 1 and problems[0].startswith("controller.kp3: no such variable")


@pytest.mark.parametrize("content, message", [
    ([], "the file holds a JSON list; a scenario is an object with keys"),
    ({"experiment": {"stop": "abc"}}, "experiment stop = 'abc' must be a finite number"),
    # json.dumps writes 1e400 as Infinity, which is no JSON: refused as such (issue 27).
    ({"experiment": {"stop": 1e400}}, "not valid JSON (Infinity is not a JSON number"),
    ({"parameters": {"plant": {"m": "0_2"}}}, "parameter plant.m = '0_2': not a number as JSON "
                                              "writes it"),
    ({"experiment": {"end": 5}}, "experiment: unknown key 'end'; valid: start, stop, step"),
    ({"experiment": 5}, "'experiment' must be an object {start, stop, step}"),
    ({"output_interval": "x"}, "output_interval = 'x' must be a positive number of seconds"),
    ({"output_interval": 0}, "output_interval = 0 must be a positive number"),
    ({"parameters": {"plant": 5}}, "'plant' holds 5"),
    ({"parameters": {"motor": {}}}, "'motor' is not a block"),
    ({"controller": "pid"}, "controller 'pid' is not one of idapbc, backstepping"),
    ({"controller": ["idapbc"]}, "controller ['idapbc'] is not one of idapbc, backstepping"),
    ({"algorithm": "newton"}, "algorithm 'newton' is not one of gauss-seidel, jacobi"),
    ({"name": 3}, "'name' must be a string, got 3"),
    ({"colour": "red"}, "unknown keys ['colour']"),
])
def test_a_malformed_scenario_is_refused_naming_the_offender(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(content))
    with pytest.raises(ScenarioError, match="^" + str(path)) as error:
        load_scenario(path)
    assert message in str(error.value)


def test_every_problem_is_named_not_just_the_first(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"controller": "pid", "output_interval": -1,
                                "experiment": {"step": None}}))
    with pytest.raises(ScenarioError) as error:
        load_scenario(path)
    assert str(error.value).count("; ") == 2


@pytest.mark.parametrize("write, message", [
    (lambda p: p.mkdir(), "is a folder; give a .json file"),
    (lambda p: p.write_bytes(b"\xff\xfe{}"), "not valid JSON"),
    (lambda p: p.write_text("{"), "not valid JSON"),
    (lambda p: p.write_text('{"experiment": {"stop": 1e400}}'),
     "experiment stop = inf must be a finite number"),
    (lambda p: p.write_text('{"experiment": {"stop": ' + "1" * 5000 + "}}"),
     re.escape("a number too long to read (Exceeds the limit (4300 digits)")),
    (lambda p: p.write_text("[" * 100_000 + "]" * 100_000), "nested too deeply"),
    (lambda p: os.mkfifo(p), re.escape("a FIFO (named pipe), not a regular file")),
    (lambda p: p.write_text(" " * (1 << 20) + "{}"), "over the limit for a scenario"),
])
def test_a_file_that_is_no_json_is_refused(tmp_path, write, message):
    path = tmp_path / "bad.json"
    write(path)
    with pytest.raises(ScenarioError, match=message) as error:
        load_scenario(path)
    assert str(path) in str(error.value)


def test_an_over_long_scenario_name_is_named(tmp_path):
    path = tmp_path / ("s" * 300 + ".json")
    with pytest.raises(ScenarioError, match=re.escape(f"scenario {path}: the name is too long")):
        load_scenario(path)
