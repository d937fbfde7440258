"""QuadrotorPlant.fmu: validation, equality with the in-process model, isolation, errors."""

import json
import math
import subprocess
import sys
import venv
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from quadcosim.fmu_wrappers.build import build
from quadcosim.fmu_wrappers.catalog import spec_named
from quadcosim.plant.parameters import PlantParameters
from quadcosim.plant.signals import STATE
from quadcosim.plant.vehicle import LeftDomain, Quadrotor
from tests.fmi_slave import Slave

H = 1e-3
OMEGA2 = (6.1e5, 5.9e5, 6.0e5, 6.05e5)
SYMMETRIC = dict(rx=0.0, ry=0.0, rz=0.0, Ixy=0.0, Ixz=0.0, Iyz=0.0)
NOISY = dict(noise_std_lin=0.2, noise_std_ang=0.2, noise_seed=3)


@pytest.fixture()
def plant_fmu(fmu_dir) -> Path:
    return fmu_dir / "QuadrotorPlant.fmu"


def fmu_trajectory(path: Path, steps: int, **parameters) -> list[list[float]]:
    slave = Slave(path).start(**parameters)
    rows = []
    for k in range(steps):
        slave.set(**dict(zip(("Omega2_1", "Omega2_2", "Omega2_3", "Omega2_4"), OMEGA2)),
                  F_dist_x=1.0 if k < 100 else 0.0)
        slave.fmu.doStep(k * H, H)
        rows.append(slave.get(*STATE))
    slave.close()
    return rows


def model_trajectory(steps: int, **parameters) -> list[list[float]]:
    vehicle = Quadrotor(PlantParameters(**parameters))
    rows = []
    for k in range(steps):
        vehicle.step(list(OMEGA2), [1.0 if k < 100 else 0.0, 0.0, 0.0], H)
        rows.append(list(vehicle.state))
    return rows


def test_fmpy_validate_finds_no_problems(plant_fmu):
    assert validate_fmu(str(plant_fmu)) == []


def test_model_description_states_units_and_no_direct_feedthrough(plant_fmu):
    slave = Slave(plant_fmu)
    variables = {v.name: v for v in slave.md.modelVariables}
    assert variables["theta"].unit == "rad" and variables["theta"].displayUnit == "deg"
    assert variables["Omega2_1"].unit == "rad2/s2" and variables["m"].unit == "kg"
    assert all(v.description for v in slave.md.modelVariables)
    assert slave.md.defaultExperiment.stepSize == "0.001"
    outputs = slave.md.outputs
    assert [u.variable.name for u in outputs][:12] == list(STATE)
    assert all(u.dependencies == [] for u in outputs)
    assert len(slave.md.initialUnknowns) == len(outputs)
    slave.fmu.freeInstance()


def test_model_description_declares_the_parameter_ranges(plant_fmu):
    """min/max as FMI tools read them: inclusive, so an open end is declared as the end itself."""
    variables = {v.name: v for v in read_model_description(str(plant_fmu)).modelVariables}
    declared = {name: (v.min, v.max) for name, v in variables.items()
                if v.min is not None or v.max is not None}
    pitch = repr(math.radians(89.0))
    assert declared["m"] == ("0.0", None) and declared["g"] == ("0.0", None)
    assert declared["alpha"] == (repr(-math.pi / 2), repr(math.pi / 2))
    assert declared["theta0"] == ("-" + pitch, pitch)
    assert declared["n_substeps"] == ("1", "1000") and declared["noise_seed"] == ("0", None)
    assert set(declared) == {"m", "l", "b", "k_tau", "g", "alpha", "Omega2_max", "theta0",
                             "noise_std_lin", "noise_std_ang", "noise_seed", "n_substeps",
                             "tau_rotor"}


@pytest.mark.parametrize("parameters", [{}, NOISY, dict(m=2.0, alpha=0.07, n_substeps=3),
                                        dict(tau_rotor=0.02, n_substeps=2)])
def test_fmu_trajectory_equals_the_in_process_model(plant_fmu, parameters):
    through_fmi = fmu_trajectory(plant_fmu, 2000, **parameters)
    in_process = model_trajectory(2000, **parameters)
    worst = max(abs(a - b) for r1, r2 in zip(through_fmi, in_process) for a, b in zip(r1, r2))
    assert worst <= 1e-12


def test_energy_output_is_the_models_energy_after_every_step_it_is_read(plant_fmu):
    # E is computed lazily: read after some steps and not others, it must still be the energy
    # of the state the FMU shows (the same Python code on the same floats: exact).
    slave, vehicle = Slave(plant_fmu).start(), Quadrotor(PlantParameters())
    for k in range(200):
        slave.set(**dict(zip(("Omega2_1", "Omega2_2", "Omega2_3", "Omega2_4"), OMEGA2)),
                  F_dist_x=1.0 if k < 100 else 0.0)
        slave.fmu.doStep(k * H, H)
        vehicle.step(list(OMEGA2), [1.0 if k < 100 else 0.0, 0.0, 0.0], H)
        if k % 7 in (0, 1):
            assert slave.get("E") == [vehicle.energy()]
    assert vehicle.energy() != Quadrotor(PlantParameters()).energy()  # it did change
    slave.close()


def test_noise_with_the_same_seed_repeats_exactly(plant_fmu):
    assert fmu_trajectory(plant_fmu, 500, **NOISY) == fmu_trajectory(plant_fmu, 500, **NOISY)
    assert fmu_trajectory(plant_fmu, 500, **NOISY) != fmu_trajectory(
        plant_fmu, 500, **{**NOISY, "noise_seed": 4})


def test_two_instances_with_different_masses_stay_independent(plant_fmu):
    alone_light = fmu_trajectory(plant_fmu, 300, m=1.5)[-1]
    alone_heavy = fmu_trajectory(plant_fmu, 300, m=3.0)[-1]
    light, heavy = Slave(plant_fmu, "light").start(m=1.5), Slave(plant_fmu, "heavy").start(m=3.0)
    for k in range(300):
        for slave in (light, heavy):
            slave.set(**dict(zip(("Omega2_1", "Omega2_2", "Omega2_3", "Omega2_4"), OMEGA2)),
                      F_dist_x=1.0 if k < 100 else 0.0)
            slave.fmu.doStep(k * H, H)
    assert light.get(*STATE) == alone_light and heavy.get(*STATE) == alone_heavy
    assert alone_light != alone_heavy


def test_outputs_during_initialization_show_the_initial_state(plant_fmu):
    slave = Slave(plant_fmu)
    slave.fmu.setupExperiment(startTime=0.0)
    slave.fmu.enterInitializationMode()
    slave.set(x0=3.0, z0=2.0)
    assert slave.get("x", "y", "z") == [3.0, 1.0, 2.0]
    e = Quadrotor(PlantParameters(x0=3.0, z0=2.0)).energy()
    assert slave.get("E") == [pytest.approx(e, rel=1e-15)]
    slave.fmu.exitInitializationMode()
    slave.close()


@pytest.mark.parametrize("name, value, expected", [
    ("m", -1.0, "m = -1.0 must be a finite number > 0"),
    ("l", 0.0, "l = 0.0 must be"),
    ("b", 0.0, "b = 0.0 must be"),
    ("Ixy", 0.05, "not positive definite"),
    ("n_substeps", 0, "n_substeps = 0 must lie in [1, 1000]"),
    ("noise_seed", -3, "noise_seed = -3 must be an integer >= 0"),
    ("noise_std_lin", -0.1, "noise_std_lin = -0.1 must be a finite number >= 0"),
    ("tau_rotor", -0.01, "tau_rotor = -0.01 must be a finite number >= 0"),
])
def test_bad_parameters_fail_initialization_with_their_name(plant_fmu, name, value, expected):
    slave = Slave(plant_fmu, "bad")
    with pytest.raises(FMICallException) as failure:
        slave.start(**{name: value})
    assert failure.value.function == "fmi2ExitInitializationMode"
    errors = [message for status, message in slave.messages if status == "ERROR"]
    assert errors and expected in errors[0] and errors[0].startswith("bad: invalid parameters")
    assert "Traceback" not in slave.text()
    slave.fmu.freeInstance()


def test_non_finite_input_is_refused_with_its_name(plant_fmu):
    slave = Slave(plant_fmu, "p").start()
    slave.set(Omega2_3=math.nan)
    with pytest.raises(FMICallException):
        slave.fmu.doStep(0.0, H)
    assert "input Omega2_3 = nan at t = 0 s is not finite" in slave.text()
    slave.fmu.freeInstance()


def test_the_process_exits_cleanly_after_fmu_errors(plant_fmu, tmp_path):
    """pythonfmu's exception cleanup would corrupt reference counts (segfault at exit)."""
    script = tmp_path / "errors.py"
    script.write_text(
        "import sys\n"
        f"sys.path.insert(0, {str(Path(__file__).resolve().parents[2])!r})\n"
        "from tests.fmi_slave import Slave\n"
        "for k in range(20):\n"
        f"    s = Slave({str(plant_fmu)!r}, 'bad')\n"
        "    try:\n"
        "        s.start(m=-1.0)\n"
        "    except Exception:\n"
        "        pass\n"
        "    s.fmu.freeInstance()\n"
        "print('done')\n")
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0 and result.stdout.strip() == "done", result.stderr


def test_setting_an_output_is_refused(plant_fmu):
    slave = Slave(plant_fmu, "p").start()
    with pytest.raises(FMICallException):
        slave.set(x=2.0)
    assert "x is an output" in slave.text()
    slave.fmu.freeInstance()


def test_integers_read_as_integers_and_a_real_read_as_one_is_refused(plant_fmu):
    slave = Slave(plant_fmu, "p").start(noise_seed=7)
    for k in range(3):
        slave.set(Omega2_1=3.0e6)  # above Omega2_max = 2.5e6: clamped every step
        slave.fmu.doStep(k * H, H)
    counts = slave.fmu.getInteger([slave.vr["saturated"], slave.vr["saturated_steps"],
                                   slave.vr["noise_seed"]])
    assert counts == [1, 3, 7] and all(type(n) is int for n in counts)
    with pytest.raises(FMICallException):
        slave.fmu.getInteger([slave.vr["saturated_steps"], slave.vr["x"]])
    assert "x is a Real; read it with fmi2GetReal" in slave.text()
    slave.fmu.freeInstance()


def test_an_integer_set_as_a_real_is_refused_not_truncated(plant_fmu):
    slave = Slave(plant_fmu, "p")
    slave.fmu.setupExperiment(startTime=0.0)
    slave.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        slave.fmu.setReal([slave.vr["noise_std_lin"], slave.vr["noise_seed"]], [0.1, 2.7])
    assert "noise_seed is an Integer; set it with fmi2SetInteger" in slave.text()
    slave.fmu.freeInstance()


def test_leaving_the_domain_discards_the_step_with_time_and_state(plant_fmu):
    slave = Slave(plant_fmu, "p").start(**SYMMETRIC)
    with pytest.raises(FMICallException) as failure:
        for k in range(5000):
            slave.set(Omega2_3=2.0e6)
            slave.fmu.doStep(k * H, H)
    assert failure.value.status == 2  # fmi2Discard
    assert "DISCARD" in [status for status, _ in slave.messages]
    assert "left the model's domain at t = " in slave.text() and "theta = " in slave.text()
    assert abs(slave.get("theta")[0]) >= math.radians(89)
    with pytest.raises(LeftDomain):
        vehicle = Quadrotor(PlantParameters(**SYMMETRIC))
        for _ in range(5000):
            vehicle.step([0.0, 0.0, 2.0e6, 0.0], [0.0] * 3, H)
    slave.fmu.freeInstance()


def test_saved_state_restores_and_repeats_the_step_exactly(plant_fmu):
    slave = Slave(plant_fmu, "p").start(**NOISY)
    for k in range(50):
        slave.set(Omega2_1=7e5)
        slave.fmu.doStep(k * H, H)
    saved = slave.fmu.getFMUstate()
    serialized = slave.fmu.serializeFMUstate(saved)

    def run_on():  # past step 250, where the plant draws its next batch of noise
        for k in range(50, 300):
            slave.set(Omega2_1=7e5)
            slave.fmu.doStep(k * H, H)
        return slave.get(*STATE, "E", "saturated_steps")

    first = run_on()
    slave.fmu.setFMUstate(saved)
    assert run_on() == first
    slave.fmu.setFMUstate(slave.fmu.deSerializeFMUstate(serialized))
    assert run_on() == first
    slave.fmu.freeFMUstate(saved)
    slave.close()


def test_a_state_restored_into_an_instance_of_other_parameters_runs_as_saved(plant_fmu):
    source = Slave(plant_fmu, "source").start(**NOISY, m=2.6)
    for k in range(50):
        source.fmu.doStep(k * H, H)
    state = source.fmu.serializeFMUstate(source.fmu.getFMUstate())
    target = Slave(plant_fmu, "target").start()  # no noise, default mass
    target.fmu.setFMUstate(target.fmu.deSerializeFMUstate(state))
    for k in range(50, 300):
        source.fmu.doStep(k * H, H)
        target.fmu.doStep(k * H, H)
    assert target.get(*STATE) == source.get(*STATE)
    fresh = Slave(plant_fmu, "fresh")
    fresh.set(m=2.24)  # checked (a parameter may be set here), the check cached ...
    fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(state))
    with pytest.raises(FMICallException):  # ... and dropped: the restored state is initialized
        fresh.set(m=60.0)
    assert "parameter m is fixed after initialization" in fresh.text()
    source.close()
    for slave in (target, fresh):
        slave.fmu.freeInstance()


@pytest.mark.parametrize("call, message", [
    (lambda fmu: fmu.doStep(0.0, -H), "communication step size -0.001 s: it must be a finite "
                                      "number > 0"),
    (lambda fmu: fmu.doStep(0.0, math.nan), "communication step size nan s"),
    (lambda fmu: (fmu.terminate(), fmu.doStep(0.0, H)),
     "fmi2DoStep in state terminated (after fmi2Terminate): FMI 2.0 allows it only in state "
     "stepComplete (after fmi2ExitInitializationMode)"),
    (lambda fmu: fmu.getReal([9999]), "no variable has valueReference 9999"),
    (lambda fmu: fmu.setInteger([9999], [3]), "no variable has valueReference 9999"),
    (lambda fmu: fmu.setInteger([0], [3]), "Omega2_1 is a Real; set it with fmi2SetReal"),
    (lambda fmu: fmu.setInteger([25], [3]), "saturated_steps is an output; only inputs and "
                                            "parameters can be set"),
    (lambda fmu: fmu.setInteger([56], [3]), "parameter noise_seed is fixed after "
                                            "initialization"),
    (lambda fmu: fmu.getBoolean([0]), "has no Boolean variables"),
])
def test_calls_fmi_does_not_allow_are_refused_naming_the_offender(plant_fmu, call, message):
    slave = Slave(plant_fmu, "p%s%n").start()  # '%' in a message must not reach printf as one
    with pytest.raises(FMICallException):
        call(slave.fmu)
    assert f"p%%s%%n: {message}" in slave.text()  # printf gives the name back
    assert "Traceback" not in slave.text()
    slave.fmu.freeInstance()


def test_a_step_before_initialization_is_refused(plant_fmu):
    slave = Slave(plant_fmu, "early")
    slave.fmu.setupExperiment(startTime=0.0)
    with pytest.raises(FMICallException):
        slave.fmu.doStep(0.0, H)
    assert ("early: fmi2DoStep in state instantiated (after fmi2Instantiate or fmi2Reset): "
            "FMI 2.0 allows it only in state stepComplete") in slave.text()
    slave.fmu.freeInstance()


def test_guid_and_archive_are_stable_across_rebuilds(tmp_path):
    spec = spec_named("QuadrotorPlant")
    first = build(spec, tmp_path / "a").read_bytes()
    second = build(spec, tmp_path / "b").read_bytes()
    assert first == second


def test_runs_in_a_bare_venv_with_nothing_installed(plant_fmu, tmp_path):
    env_dir = tmp_path / "bare"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    job = {"fmu": str(plant_fmu), "parameters": {"m": 2.5, "noise_std_lin": 0.1},
           "inputs": dict(zip(("Omega2_1", "Omega2_2", "Omega2_3", "Omega2_4"), OMEGA2)),
           "steps": 200, "step": H, "outputs": list(STATE)}
    (tmp_path / "job.json").write_text(json.dumps(job))
    host = Path(__file__).resolve().parents[1] / "bare_host.py"
    result = subprocess.run(
        [str(env_dir / "bin" / "python"), "-I", str(host), str(tmp_path / "job.json")],
        capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert Path(report["prefix"]).resolve() == env_dir.resolve() and report["installed"] == []
    assert report["modules"] and all(m.startswith("qcs_") for m in report["modules"])
    vehicle = Quadrotor(PlantParameters(m=2.5, noise_std_lin=0.1))
    for row in report["rows"]:
        vehicle.step(list(OMEGA2), [0.0] * 3, H)
        assert row == pytest.approx(vehicle.state, abs=1e-12)
