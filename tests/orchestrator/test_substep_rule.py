"""The plant's rotor lag against its RK4 sub-step, refused before anything runs: the rule is
declared once (PlantParameters.SUBSTEP_RULES), the FMU carries it in its vendor annotation,
and every command's static checks read it there (exit 2, naming the n_substeps that fits);
a foreign plant without the annotation is not checked, the FMU's own refusal stays."""

import random
import re
import zipfile
from dataclasses import replace

import pytest

from quadcosim.orchestrator.cli.commands import run_command
from quadcosim.orchestrator.engine.checks import check_system
from quadcosim.orchestrator.engine.interface import read_interface
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario
from quadcosim.plant.parameters import MAX_SUBSTEPS, PlantParameters
from quadcosim.quantity import SubstepRule, fitting_substeps
from tests.cli_runner import quadcosim
from tests.orchestrator.test_cli import hand_edited_ssd

RULE = SubstepRule("n_substeps", "tau_rotor")
TOO_FAST = ("plant.tau_rotor = 0.0002 s is shorter than the RK4 sub-step h / n_substeps = "
            "0.001 / 1 s; set plant.n_substeps >= 5, or a step <= 0.0002 s, or a longer "
            "tau_rotor")


@pytest.fixture(scope="module")
def loop(fmu_dir):
    return closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=0.05)


def test_the_fewest_substeps_that_fit_are_the_fewest_the_plant_accepts():
    """As the plant divides: h / n <= tau, and h / (n - 1) > tau (none fewer would do)."""
    generator = random.Random(7)
    cases = [(1e-3, 2e-4), (1e-3, 1e-4), (1e-2, 1e-3), (0.3, 0.1), (1e-3, 1e-3), (1e-3, 0.5)]
    cases += [(10 ** generator.uniform(-4, -1), 10 ** generator.uniform(-6, -2))
              for _ in range(2000)]
    for step, tau in cases:
        n = fitting_substeps(step, tau)
        assert step / n <= tau and (n == 1 or step / (n - 1) > tau), (step, tau, n)
    assert fitting_substeps(1.0, 5e-324) >= 2**52  # no count fits: a bound, no endless loop


def test_the_step_the_message_names_fits():
    generator = random.Random(11)
    for _ in range(2000):
        tau, n = 10 ** generator.uniform(-6, -2), generator.randint(1, MAX_SUBSTEPS)
        step = n * tau * generator.uniform(1.001, 5e3)
        why = RULE.problem(step, n, tau, MAX_SUBSTEPS)
        largest = float(re.search(r"a step <= (\S+) s", why).group(1))
        with_substeps = n if fitting_substeps(step, tau) <= MAX_SUBSTEPS else MAX_SUBSTEPS
        assert largest / with_substeps <= tau < step / with_substeps, why


def test_the_rule_names_the_fix_or_the_largest_step_when_no_count_fits():
    assert RULE.problem(1e-3, 1, 0.0) is None  # no lag, no rule
    assert RULE.problem(1e-3, 5, 2e-4) is None
    assert RULE.problem(1e-3, 1, 2e-4, MAX_SUBSTEPS, "plant.") == TOO_FAST
    assert RULE.problem(1.0, 1000, 1e-4, MAX_SUBSTEPS, "plant.") == (
        "plant.tau_rotor = 0.0001 s is shorter than the RK4 sub-step h / n_substeps = 1.0 / "
        "1000 s; no plant.n_substeps up to its maximum 1000 fits: give a step <= 0.1 s with "
        "plant.n_substeps = 1000, or a longer tau_rotor")
    assert PlantParameters.SUBSTEP_RULES == (RULE,)


def test_the_plant_fmu_declares_the_rule_and_its_range_annotation_still_reads(fmu_dir):
    interface = read_interface(fmu_dir / "QuadrotorPlant.fmu")
    assert interface.substep_rules == (RULE,)
    assert interface.variables["m"].range_text == "> 0"  # beside it, in one annotation
    assert read_interface(fmu_dir / "IdaPbcController.fmu").substep_rules == ()


def test_the_fmi3_plant_declares_it_too_and_run_refuses_it(fmi3_dir, tmp_path):
    interface = read_interface(fmi3_dir / "QuadrotorPlant.fmu")
    assert interface.substep_rules == (RULE,) and interface.variables["m"].range_text == "> 0"
    done = quadcosim("run", "--fmi", "3", "--fmu-dir", fmi3_dir.parent, "--set",
                     "plant.tau_rotor=0.0002", "--stop-time", "0.05", "--output",
                     tmp_path / "out")
    assert done.returncode == 2 and TOO_FAST in done.stderr, done.stderr


@pytest.mark.parametrize("parameters, problems", [
    ({"plant.tau_rotor": 2e-4}, [TOO_FAST]),
    ({"plant.tau_rotor": 2e-4, "plant.n_substeps": 5}, []),
    ({"plant.tau_rotor": 0.02}, []),
    ({"plant.tau_rotor": 2e-4, "plant.n_substeps": 0},  # the range check says it, alone
     ["plant.n_substeps = 0 is below the minimum 1 the FMU declares"]),
])
def test_the_static_checks_apply_the_rule_at_the_systems_step(loop, parameters, problems):
    assert check_system(loop.with_parameters(parameters)) == problems


def test_the_rule_follows_the_step(loop):
    fine = loop.with_experiment(step=2e-4, stop=0.05).with_parameters({"plant.tau_rotor": 2e-4})
    assert check_system(fine) == []


def test_a_foreign_plant_without_the_annotation_is_not_checked(loop, tmp_path):
    """Its parameters mean what its makers say; the FMU itself still refuses at its first step
    (tests/plant/test_rotor_lag.py)."""
    plant = loop.component("plant")
    stripped = tmp_path / "QuadrotorPlant.fmu"
    with zipfile.ZipFile(plant.fmu) as src, zipfile.ZipFile(stripped, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb"<VendorAnnotations>.*</VendorAnnotations>", b"", data,
                              flags=re.S)
            dst.writestr(info, data)
    lagged = loop.with_parameters({"plant.tau_rotor": 2e-4})
    foreign = replace(lagged, components=[replace(c, fmu=stripped) if c.name == "plant" else c
                                          for c in lagged.components])
    assert read_interface(stripped).substep_rules == ()
    assert check_system(foreign) == []


@pytest.mark.parametrize("command", ["run", "study"])
def test_run_and_study_refuse_it_before_any_folder_is_made(command, fmu_dir, tmp_path):
    out = tmp_path / "out"
    done = quadcosim(command, "--set", "plant.tau_rotor=0.0002", "--stop-time", "0.05",
                     "--output", out, fmu_dir=fmu_dir)
    assert done.returncode == 2, done.stderr
    assert TOO_FAST in done.stderr and "Traceback" not in done.stderr
    assert not out.exists()


def test_a_lag_that_fits_runs(fmu_dir, tmp_path):
    done = quadcosim("run", "--set", "plant.tau_rotor=0.0002", "--set", "plant.n_substeps=5",
                     "--stop-time", "0.05", "--quiet", "--output", tmp_path / "out",
                     fmu_dir=fmu_dir)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "out" / "results.csv").is_file()


def test_export_refuses_it_and_validate_reports_it_in_an_ssp(fmu_dir, tmp_path):
    export = quadcosim("export-ssp", "--set", "plant.tau_rotor=0.0002", "--fmu-dir", fmu_dir,
                       "-o", tmp_path / "loop.ssp")
    assert export.returncode == 2 and TOO_FAST in export.stderr
    assert not (tmp_path / "loop.ssp").exists()
    ssd = hand_edited_ssd(fmu_dir, tmp_path, "idapbc", [
        ('<ssv:Parameter name="noise_seed">', '<ssv:Parameter name="tau_rotor">\n'
         '              <ssv:Real value="0.0002" />\n            </ssv:Parameter>\n'
         '            <ssv:Parameter name="noise_seed">')])
    result = quadcosim("validate", ssd)
    assert result.returncode == 1, result.stdout  # validate's "problems found"
    assert "1 problem(s)" in result.stdout and TOO_FAST in result.stdout
    run = quadcosim("run", ssd, "--stop-time", "0.05", "--output", tmp_path / "run")
    assert run.returncode == 2 and TOO_FAST in run.stderr


def test_a_sweep_refuses_the_runs_whose_pair_does_not_fit_before_any_run(fmu_dir, tmp_path,
                                                                          capsys):
    """A grid of tau_rotor x n_substeps holds the pair (2e-4 s, 1); a zip of the same values
    pairs them so that each fits, and is accepted."""
    out = tmp_path / "sweep"
    common = ["--controller", "idapbc", "--stop-time", "0.05", "--fmu-dir", str(fmu_dir),
              "--output", str(out), "--no-report"]
    code = run_command(["sweep", *common, "--vary", "plant.tau_rotor=0.02,0.0002",
                        "--vary", "plant.n_substeps=1,5"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"idapbc loop: {TOO_FAST}" in err
    assert err.count("is shorter than the RK4 sub-step") == 1
    assert not out.exists()
    spec = tmp_path / "zip.json"
    spec.write_text('{"zip": [{"plant.tau_rotor": [0.02, 0.0002], "plant.n_substeps": [1, 5]}]}')
    assert run_command(["sweep", str(spec), *common]) == 0, capsys.readouterr().err
