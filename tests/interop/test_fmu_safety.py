"""No FMI call crashes the host, whatever its arguments, and the FMUs follow FMI 2.0's calling
sequence: a usage error is fmi2Error with a message naming what was expected, fmi2Fatal is
left for an instance that cannot go on. The misuse runs in a process of its own
(hostile_calls.py), whose exit code tells a crash."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException

from quadcosim.errors import SetupError
from quadcosim.fmu_wrappers.catalog import CATALOG
from quadcosim.fmu_wrappers.pythonfmu_front import FrontBuildError, compile_front
from quadcosim.orchestrator.engine.fmu import FmuCallError, FmuInstance, FmuPool
from quadcosim.orchestrator.engine.interface import read_interface
from tests.fmi_slave import Slave, without_front

pytestmark = pytest.mark.interop
NAMES = [spec.name for spec in CATALOG]
HOSTILE = Path(__file__).with_name("hostile_calls.py")
REPO = Path(__file__).resolve().parents[2]
H = 1e-3
OK, ERROR = 0, 3
# hostile_calls.py's `sequence`: each call and the status FMI 2.0 gives it at that point
SEQUENCE = [
    ("fmi2GetReal while instantiated", ERROR),
    ("fmi2ExitInitializationMode without enter", ERROR),
    ("fmi2EnterInitializationMode before fmi2SetupExperiment", ERROR),
    ("fmi2DoStep while instantiated", ERROR),
    ("fmi2Terminate while instantiated", ERROR),
    ("fmi2SetupExperiment", OK),
    ("fmi2EnterInitializationMode", OK),
    ("fmi2SetupExperiment in initialization mode", ERROR),
    ("fmi2DoStep in initialization mode", ERROR),
    ("fmi2ExitInitializationMode", OK),
    ("fmi2ExitInitializationMode twice", ERROR),
    ("fmi2SetupExperiment after initialization", ERROR),
    ("fmi2DoStep(0, h)", OK),
    ("fmi2DoStep(0, h) again: time going backwards", ERROR),
    ("fmi2DoStep(nan, h)", ERROR),
    ("fmi2DoStep(0.5, h): time skipped", ERROR),
    ("fmi2DoStep(h, h)", OK),
    ("fmi2Terminate", OK),
    ("fmi2Terminate twice", ERROR),
    ("fmi2DoStep after fmi2Terminate", ERROR),
    ("fmi2GetReal after fmi2Terminate", OK),
]


@pytest.fixture(scope="module")
def hostile(fmu_dir):
    """name -> (exit code, report) of hostile_calls.py on that FMU."""
    results = {}
    for name in NAMES:
        run = subprocess.run([sys.executable, str(HOSTILE), str(fmu_dir / f"{name}.fmu")],
                             capture_output=True, text=True, timeout=120, cwd=REPO,
                             env={**os.environ, "PYTHONPATH": str(REPO)})
        report = json.loads(run.stdout) if run.returncode == 0 else run.stderr[-2000:]
        results[name] = run.returncode, report
    return results


def case(hostile, name: str, label: str) -> tuple[list, str]:
    code, report = hostile[name]
    assert code == 0, f"{name}: the host died (exit {code}): {report}"
    return report[label]["statuses"], "\n".join(m for _, m in report[label]["messages"])


@pytest.mark.parametrize("name", NAMES)
def test_value_references_out_of_range_are_errors_even_those_that_wrap_around(hostile, name):
    statuses, text = case(hostile, name, "wraparound")
    assert statuses == [ERROR] * 12 + [OK]  # get/set Real/Integer x 3 references; then alive
    for vr in (4294967295, 4294967238, 2147483648):
        assert f"no variable has valueReference {vr}" in text


@pytest.mark.parametrize("name", NAMES)
def test_bytes_that_hold_no_state_are_refused_every_time_and_the_instance_goes_on(hostile,
                                                                                  name):
    statuses, text = case(hostile, name, "bad_state_bytes")
    assert statuses == [ERROR] * 6 + [OK]
    assert text.count(f"fmi2DeSerializeFMUstate: the bytes hold no state of {name}") == 6


@pytest.mark.parametrize("name", NAMES)
def test_a_state_freed_twice_or_used_after_free_is_an_error(hostile, name):
    statuses, text = case(hostile, name, "states")
    # get, size, serialize into a buffer of the wrong size, free; then the freed state: free
    # again, set, size; and a step
    assert statuses == [OK, OK, ERROR, OK, ERROR, ERROR, ERROR, OK]
    assert text.count("the state was freed already") == 3


@pytest.mark.parametrize("name", NAMES)
def test_instantiation_refuses_what_it_cannot_run_with_a_message(hostile, name):
    statuses, text = case(hostile, name, "instantiation")
    # wrong GUID, NULL GUID, ModelExchange, resources "", NULL and elsewhere, NULL logger,
    # NULL callbacks, NULL name: no instance; a file:/ URI with every letter escaped: one
    assert statuses == [None] * 9 + ["instance"]
    assert "fmuGUID {00000000-0000-0000-0000-000000000000} is not this FMU's {" in text
    assert "this FMU implements co-simulation only" in text
    assert 'fmuResourceLocation "" is not a file URI' in text
    assert "fmuResourceLocation (null) is not a file URI" in text
    assert "file:///nonexistent/resources holds no slavemodule.txt" in text
    assert "instanceName must be a non-empty string" in text


@pytest.mark.parametrize("name", NAMES)
def test_an_instance_freed_twice_or_called_after_free_does_not_crash(hostile, name):
    statuses, _ = case(hostile, name, "freed")
    assert statuses == [ERROR, ERROR, ERROR]  # getReal, doStep, terminate on the freed one


@pytest.mark.parametrize("name", NAMES)
def test_the_fmi_calling_sequence_is_enforced(hostile, name):
    statuses, text = case(hostile, name, "sequence")
    assert [label for label, _ in SEQUENCE] and statuses == [s for _, s in SEQUENCE], [
        (label, got) for (label, want), got in zip(SEQUENCE, statuses) if got != want]
    assert "fmi2Terminate in state terminated (after fmi2Terminate): FMI 2.0 allows it only in " \
           "state initializationMode (after fmi2EnterInitializationMode) or stepComplete" in text
    assert "fmi2DoStep from t = nan s: the last step ended at t = 0.001 s" in text


@pytest.mark.parametrize("name", NAMES)
def test_no_usage_error_is_reported_as_fatal(hostile, name):
    code, report = hostile[name]
    assert code == 0, report
    for label, result in report.items():
        assert 4 not in result["statuses"], label
        assert all(status != 4 for status, _ in result["messages"]), label
        assert not any("Fatal" in message for _, message in result["messages"]), label


def test_plain_pythonfmu_crashes_where_the_front_library_refuses(fmu_dir, tmp_path):
    """What the front library stands in for: the same misuse of the FMU as plain pythonfmu
    builds it takes the host down."""
    plain = without_front(fmu_dir / "ForcePulses.fmu", tmp_path / "ForcePulses.fmu")
    run = subprocess.run([sys.executable, str(HOSTILE), str(plain)], capture_output=True,
                         text=True, timeout=120, cwd=REPO,
                         env={**os.environ, "PYTHONPATH": str(REPO)})
    assert run.returncode < 0  # killed by a signal (SIGSEGV or SIGABRT)


# --- the messages, in this process (nothing here can crash it) -------------------------------


@pytest.fixture
def plant(fmu_dir):
    slave = Slave(fmu_dir / "QuadrotorPlant.fmu", "plant")
    yield slave
    slave.fmu.freeInstance()


def refusal(slave: Slave, call) -> str:
    """The status and messages of a call that FMI refuses."""
    slave.messages.clear()
    with pytest.raises(FMICallException) as failure:
        call()
    assert failure.value.status == ERROR
    return slave.text()


def test_get_real_on_an_integer_is_refused(plant):
    plant.start()
    text = refusal(plant, lambda: plant.fmu.getReal([plant.vr["saturated_steps"]]))
    assert "plant: saturated_steps is an Integer; read it with fmi2GetInteger" in text


def test_outputs_are_readable_from_initialization_mode_on(plant):
    text = refusal(plant, lambda: plant.fmu.getReal([plant.vr["x"]]))
    assert "fmi2GetReal in state instantiated" in text
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.enterInitializationMode()
    plant.set(x0=1.5)
    assert plant.get("x") == [1.5]


def test_the_experiment_must_be_a_finite_start_and_a_later_stop(plant):
    dll, c = plant.fmu.dll, plant.fmu.component
    assert dll.fmi2SetupExperiment(c, 0, 0.0, math.nan, 0, 0.0) == ERROR
    assert dll.fmi2SetupExperiment(c, 0, 0.0, 1.0, 1, 0.5) == ERROR
    assert dll.fmi2SetupExperiment(c, 0, 0.0, 1.0, 0, 0.5) == OK  # stopTime not defined
    assert "startTime = nan s is not finite" in plant.text()
    assert "stopTime = 0.5 s is before startTime = 1.0 s" in plant.text()
    plant.fmu.enterInitializationMode()
    plant.fmu.exitInitializationMode()
    plant.fmu.doStep(1.0, H)  # the experiment starts at 1 s


def test_a_step_that_does_not_start_where_the_last_ended_is_refused_and_changes_nothing(plant):
    plant.start()
    plant.set(Omega2_1=7e5)
    plant.fmu.doStep(0.0, H)
    before = plant.get("x", "theta", "E")
    for t in (0.0, -1.0, 2 * H, math.inf, math.nan):
        text = refusal(plant, lambda t=t: plant.fmu.doStep(t, H))
        assert f"fmi2DoStep from t = {t!r} s: the last step ended at t = 0.001 s" in text
    assert plant.get("x", "theta", "E") == before
    plant.fmu.doStep(H * (1 + 1e-12), H)  # a master's own rounding of t_k is no gap


def test_a_state_the_model_refuses_leaves_the_instance_as_it_was(fmu_dir, plant):
    plant.start()
    for k in range(5):
        plant.set(Omega2_1=7e5)
        plant.fmu.doStep(k * H, H)
    good = json.loads(plant.fmu.serializeFMUstate(plant.fmu.getFMUstate()).decode())
    pulses = Slave(fmu_dir / "ForcePulses.fmu", "pulses").start()
    other = pulses.fmu.serializeFMUstate(pulses.fmu.getFMUstate())
    pulses.fmu.freeInstance()
    before = plant.get("x", "theta")
    text = refusal(plant, lambda: plant.fmu.deSerializeFMUstate(other))
    assert "the bytes hold no state of QuadrotorPlant (a state of QuadrotorPlant holds" in text
    broken = dict(good, model={"not": "the plant's"})
    state = plant.fmu.deSerializeFMUstate(json.dumps(broken).encode())
    text = refusal(plant, lambda: plant.fmu.setFMUstate(state))
    assert "fmi2SetFMUstate: the state does not fit this FMU" in text
    assert plant.get("x", "theta") == before
    plant.fmu.doStep(5 * H, H)  # still stepping, from where it was


def test_the_master_refuses_a_pythonfmu_that_could_not_import_its_slave(fmu_dir, tmp_path):
    """Plain pythonfmu segfaults in fmi2Instantiate when its slave module is missing; the
    master checks first (orchestrator.engine.fmu.slave_module_problem)."""
    plain = without_front(fmu_dir / "ForcePulses.fmu", tmp_path / "ForcePulses.fmu")
    pool = FmuPool()
    try:
        folder = pool.unzip(plain)
        (folder / "resources" / "slavemodule.txt").write_text("gone\n")
        with pytest.raises(FmuCallError, match="slavemodule.txt names the module 'gone', but "
                                               "there is no resources/gone.py"):
            FmuInstance("pulses", read_interface(plain), folder)
    finally:
        pool.close()


def test_a_build_without_a_c_compiler_says_so_as_a_setup_error(monkeypatch):
    """A SetupError: `python -m quadcosim.fmu_wrappers build` (make fmus) prints it and exits 2."""
    monkeypatch.setenv("CC", "no-such-cc")
    with pytest.raises(FrontBuildError) as refusal:
        compile_front("{guid}", "ForcePulses")
    assert str(refusal.value).startswith("no C compiler 'no-such-cc' (set CC)")
    assert isinstance(refusal.value, SetupError) and refusal.value.exit_code == 2
