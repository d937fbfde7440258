"""Bring your own controller: the scaffold writes a controller that builds, validates clean,
passes its own tests and tracks the paper's path in the loop; a controller FMU given by path
drops into the loop, and one that does not fit is refused with every unfed signal named."""

import json
import subprocess
import sys

import pytest

from quadcosim.fmu_wrappers.build import build_file
from quadcosim.fmu_wrappers.catalog import SlaveScriptError, spec_for_file
from quadcosim.fmu_wrappers.scaffold import ScaffoldError, class_name, new_controller
from quadcosim.orchestrator.studies.run import run_system
from quadcosim.orchestrator.studies.scenarios import ScenarioError, closed_loop, load_scenario
from tests.cli_runner import quadcosim


@pytest.fixture(scope="module")
def scaffolded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mine")
    script, test = new_controller("my_pd", folder)
    fmu, problems = build_file(script, folder)
    return folder, script, test, fmu, problems


def test_the_scaffold_builds_an_fmu_that_validates_clean(scaffolded):
    folder, script, test, fmu, problems = scaffolded
    assert (script.name, test.name, fmu.name) == ("my_pd.py", "test_my_pd.py", "MyPd.fmu")
    assert problems == []


def test_the_scaffolds_own_tests_pass(scaffolded):
    folder, _, test, _, _ = scaffolded
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          test.name], cwd=folder, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "3 passed" in run.stdout


def test_a_controller_fmu_by_path_runs_in_the_paper_loop(scaffolded, tmp_path):
    fmu = scaffolded[3]
    system = closed_loop(load_scenario(), controller=fmu).with_experiment(stop=12.0)
    assert system.name == "paper_MyPd"
    outcome = run_system(system, tmp_path)
    assert outcome.result.status == "completed"
    # a plain PD law: within 10 cm of the path once the start transient is over
    assert outcome.metrics["position_error_rms_after_10s_m"] < 0.10


def test_scenario_gains_of_the_built_in_laws_stay_with_them(scaffolded, fmu_dir):
    scenario = load_scenario()
    scenario.parameters["controller"] = {"kp_3": 60.0, "kp_pos": 5.0}
    system = closed_loop(scenario, fmu_dir, controller=scaffolded[3])
    assert system.component("controller").parameters == {"kp_pos": 5.0}


def test_a_controller_that_does_not_fit_the_loop_is_refused_naming_each_signal(fmu_dir):
    with pytest.raises(ScenarioError) as caught:
        closed_loop(load_scenario(), fmu_dir, controller=fmu_dir / "ForcePulses.fmu")
    message = str(caught.value)
    for rotor in range(1, 5):
        assert f"plant input 'Omega2_{rotor}' is fed by no signal" in message


@pytest.mark.parametrize("name", ["MyPd", "1pd", "my-pd", "class", "my__pd", "pd_", ""])
def test_a_name_that_is_no_module_name_is_refused(name, tmp_path):
    with pytest.raises(ScaffoldError, match="controller name"):
        new_controller(name, tmp_path)
    assert not list(tmp_path.iterdir())


def test_existing_files_are_kept_unless_forced(tmp_path):
    new_controller("mine", tmp_path)
    (tmp_path / "mine.py").write_text("# edited\n")
    with pytest.raises(ScaffoldError, match="exist"):
        new_controller("mine", tmp_path)
    assert (tmp_path / "mine.py").read_text() == "# edited\n"
    new_controller("mine", tmp_path, force=True)
    assert "class Mine(Fmi2Slave)" in (tmp_path / "mine.py").read_text()


def test_class_names_follow_the_module_name():
    assert class_name("my_pd") == "MyPd"
    assert class_name("lqr") == "Lqr"


@pytest.mark.parametrize("text, why", [
    ("x = 1\n", "found: none"),
    ("class A(Fmi2Slave): pass\nclass B(Fmi2Slave): pass\n", "found: A, B"),
    ("class A(Fmi2Slave)\n", "not valid Python"),
])
def test_a_script_without_exactly_one_slave_is_refused(tmp_path, text, why):
    script = tmp_path / "block.py"
    script.write_text(text)
    with pytest.raises(SlaveScriptError, match=why):
        spec_for_file(script)


def test_the_command_line_takes_a_controller_from_nothing_to_a_run(tmp_path, fmu_dir):
    made = quadcosim("new-controller", "my_law", "--dir", tmp_path / "mine")
    assert made.returncode == 0, made.stderr
    assert "quadcosim build" in made.stdout
    built = quadcosim("build", tmp_path / "mine" / "my_law.py", "-o", tmp_path / "mine")
    assert built.returncode == 0, built.stdout + built.stderr
    assert "MyLaw.fmu: built, fmpy validate: no problems" in built.stdout
    run = quadcosim("run", "--controller", tmp_path / "mine" / "MyLaw.fmu", "--stop-time", "2",
                    "--set", "controller.kp_pos=5", "--quiet", cwd=tmp_path, fmu_dir=fmu_dir)
    assert run.returncode == 0, run.stderr
    summary = json.loads((tmp_path / "results" / "MyLaw" / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["components"]["controller"]["parameters_as_run"]["kp_pos"] == 5


@pytest.mark.parametrize("argument, message", [
    ("lqr", "neither a built-in controller"),
    ("missing/Nothing.fmu", "given by path does not exist; check the path"),
])
def test_a_controller_that_is_neither_is_refused_with_exit_2(argument, message, tmp_path,
                                                            fmu_dir):
    run = quadcosim("run", "--controller", argument, "--stop-time", "1", cwd=tmp_path,
                    fmu_dir=fmu_dir)
    assert run.returncode == 2
    assert message in run.stderr and "Traceback" not in run.stderr


def test_a_study_compares_any_number_of_controllers(scaffolded, tmp_path, fmu_dir):
    fmu = scaffolded[3]
    run = quadcosim("study", "--controller", "idapbc", "--controller", fmu, "--stop-time", "2",
                    "--output", tmp_path / "two", "--fmu-dir", fmu_dir, "--quiet")
    assert run.returncode == 0, run.stderr
    (header,) = [line for line in run.stdout.splitlines() if line.startswith("| metric")]
    assert header == "| metric | IDA-PBC | MyPd |"
    assert {p.name for p in (tmp_path / "two").iterdir() if p.is_dir()} == {"idapbc", "MyPd"}


def test_new_controller_refuses_a_bad_name_with_exit_2(tmp_path):
    run = quadcosim("new-controller", "My-Law", "--dir", tmp_path)
    assert run.returncode == 2 and "snake_case" in run.stderr
