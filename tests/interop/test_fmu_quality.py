"""What a strict importer checks: fmpy's validation, capability flags that tell the truth, and
GUIDs (and bytes) that survive a rebuild of the same sources, so that a model or an SSP that
refers to an FMU keeps working after `make fmus`."""

import ctypes
import io
import math
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, fmi2, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions
from fmpy.validation import validate_fmu

from quadcosim.fmu_wrappers import bundle as bundler
from quadcosim.fmu_wrappers import model_description
from quadcosim.fmu_wrappers.build import build, expected_guid, is_current
from quadcosim.fmu_wrappers.catalog import CATALOG
from quadcosim.orchestrator.engine.fmu import unpack_problem
from quadcosim.orchestrator.engine.master import Master
from quadcosim.orchestrator.engine.recorder import MemoryRecorder
from quadcosim.orchestrator.engine.ssp import read_ssp, write_ssp
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario
from quadcosim.plant.signals import STATE
from tests.fmi_slave import Slave, without_front

pytestmark = pytest.mark.interop
NAMES = [spec.name for spec in CATALOG]
H = 1e-3
HOVER = 2.24 * 9.81 / (4 * 9.5e-6)

# Parameters that make every part of each FMU's state matter: the plant's noise generator, a
# force pulse that switches on and off inside the stepped window, a time-varying reference.
PARAMETERS = {
    "QuadrotorPlant": {"noise_std_lin": 0.2, "noise_std_ang": 0.2, "noise_seed": 5},
    "ForcePulses": {"t_x": 0.05, "t_y": 0.055, "t_z": 0.06, "width": 0.01},
    "ReferenceTrajectory": {"path": 2, "ramp_time": 0.05},
    "IdaPbcController": {},
    "BacksteppingController": {},
}


def inputs_at(name: str, k: int) -> dict[str, float]:
    """Inputs that change every step (none for the source blocks)."""
    if name == "QuadrotorPlant":
        rotors = {f"Omega2_{i}": HOVER * (1 + 0.01 * math.sin(0.1 * k + i)) for i in range(1, 5)}
        return {**rotors, "F_dist_x": 0.3 * math.cos(0.05 * k), "F_dist_y": 0.1,
                "F_dist_z": 0.0}
    if name.endswith("Controller"):
        state = {n: 0.1 * math.sin(0.03 * k + i) for i, n in enumerate(STATE)}
        state["z"] += 1.0
        ref = {"x_ref": 0.2, "y_ref": -0.1, "z_ref": 1.2, "psi_ref": 0.1}
        ref |= {f"{n}_dot": 0.01 * k for n in ref} | {f"{n}_ddot": 0.0 for n in ref}
        return {**state, **ref}
    return {}


def outputs_of(slave: Slave) -> list[str]:
    return [v.name for v in slave.md.modelVariables if v.causality == "output"]


def open_slave(fmu_dir: Path, name: str, instance: str = "instance") -> Slave:
    return Slave(fmu_dir / f"{name}.fmu", instance).start(**PARAMETERS[name])


def close(slave: Slave) -> None:
    slave.close()
    shutil.rmtree(slave.unzip_dir, ignore_errors=True)


def advance(slave: Slave, name: str, steps: range, times=None, sizes=None) -> np.ndarray:
    """Step k for k in `steps` (at times[k] with sizes[k], default k h and h) with
    inputs_at(k); the outputs after each step."""
    outputs = outputs_of(slave)
    rows = []
    for k in steps:
        slave.set(**inputs_at(name, k))
        t = k * H if times is None else times[k]
        h = H if sizes is None else sizes[k]
        slave.fmu.doStep(t, h)
        rows.append(slave.get(*outputs))
    return np.array(rows, dtype=float)


# --- fmpy validate ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_finds_no_problem(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", NAMES)
def test_declared_capabilities(fmu_dir, name):
    """What each flag claims, tested below; what the FMUs cannot do is declared false."""
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    cs = md.coSimulation
    assert md.modelExchange is None
    assert cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.canBeInstantiatedOnlyOncePerProcess
    assert cs.canNotUseMemoryManagementFunctions
    assert cs.needsExecutionTool  # a CPython on the machine (docs/importing.md)
    # pythonfmu implements neither directional derivatives nor input interpolation nor
    # asynchronous stepping: none is claimed.
    assert not cs.providesDirectionalDerivative
    assert not cs.canInterpolateInputs and cs.maxOutputDerivativeOrder == 0
    assert not cs.canRunAsynchronuously


# --- declared ranges --------------------------------------------------------------------------


def _beyond(variable, bound: str) -> float:
    """The nearest value past a declared end: one for an Integer, a relative 1e-9 for a Real."""
    end = float(getattr(variable, bound))
    step = 1.0 if variable.type == "Integer" else max(abs(end) * 1e-9, 1e-12)
    return end - step if bound == "min" else end + step


@pytest.mark.parametrize("name", NAMES)
def test_the_declared_ranges_are_the_blocks_own_rule(fmu_dir, name):
    """An importer that trusts min/max sets nothing the FMU then refuses, and misses nothing
    inside it: every start lies within, and a value just past either end fails initialization
    with a message naming the parameter."""
    path = fmu_dir / f"{name}.fmu"
    md = read_model_description(str(path))
    ends = [(v, b) for v in md.modelVariables for b in ("min", "max")
            if getattr(v, b) is not None]
    assert ends and all(v.causality == "parameter" for v, _ in ends)
    for v, _ in ends:
        low, high = float(v.min or "-inf"), float(v.max or "inf")
        assert low <= float(v.start) <= high, v.name
    unzip_dir = extract(str(path))
    try:
        for v, bound in ends:
            slave = Slave(path, instance="ranged", unzip_dir=unzip_dir)
            value = _beyond(v, bound)
            with pytest.raises(FMICallException):
                slave.start(**{v.name: value})
            assert f"{v.name} = " in slave.text(), (v.name, bound, value)
            slave.fmu.freeInstance()
    finally:
        shutil.rmtree(unzip_dir, ignore_errors=True)


# --- canGetAndSetFMUstate / canSerializeFMUstate ---------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_restoring_a_saved_state_repeats_the_steps_exactly(fmu_dir, name):
    """Save after 30 steps, step 40 more, restore, step the same 40 again (twice), and once more
    from the serialized state, in this instance and in a second one: identical outputs,
    bit for bit, including the plant's noise and the pulse switching in that window."""
    slave = open_slave(fmu_dir, name)
    other = open_slave(fmu_dir, name, "other")
    try:
        outputs = outputs_of(slave)
        advance(slave, name, range(30))
        saved = slave.fmu.getFMUstate()
        at_save = slave.get(*outputs)
        first = advance(slave, name, range(30, 70))
        assert len(np.unique(first, axis=0)) > 1  # the outputs change in that window
        for _ in range(2):
            slave.fmu.setFMUstate(saved)
            assert slave.get(*outputs) == at_save
            assert np.array_equal(advance(slave, name, range(30, 70)), first)
        blob = slave.fmu.serializeFMUstate(saved)
        assert isinstance(blob, bytes) and len(blob) > 0
        restored = slave.fmu.deSerializeFMUstate(blob)
        slave.fmu.setFMUstate(restored)
        assert np.array_equal(advance(slave, name, range(30, 70)), first)
        elsewhere = other.fmu.deSerializeFMUstate(blob)
        other.fmu.setFMUstate(elsewhere)
        assert other.get(*outputs) == at_save
        assert np.array_equal(advance(other, name, range(30, 70)), first)
        for state in (saved, restored):
            slave.fmu.freeFMUstate(state)
        other.fmu.freeFMUstate(elsewhere)
    finally:
        close(slave)
        close(other)


# --- canHandleVariableCommunicationStepSize --------------------------------------------------

PATTERN = (0.5e-3, 1.5e-3, 1.0e-3, 0.75e-3, 1.25e-3)  # sums to 5 ms
CYCLES = 40  # 200 steps, 0.2 s


def pattern_clock() -> tuple[list[float], list[float]]:
    sizes = list(PATTERN) * CYCLES
    times, t = [], 0.0
    for h in sizes:
        times.append(t)
        t += h
    return times, sizes


def run_with(fmu_dir, name, parameters, steps, times=None, sizes=None, inputs=None):
    slave = Slave(fmu_dir / f"{name}.fmu").start(**parameters)
    try:
        outputs = outputs_of(slave)
        rows = []
        for k in range(steps):
            slave.set(**(inputs or {}))
            slave.fmu.doStep(k * H if times is None else times[k],
                             H if sizes is None else sizes[k])
            rows.append(slave.get(*outputs))
        return np.array(rows, dtype=float)
    finally:
        close(slave)


@pytest.mark.parametrize("name", NAMES)
def test_varying_step_sizes_reach_the_same_state_at_the_same_time(fmu_dir, name):
    """Steps of 0.5, 1.5, 1, 0.75, 1.25 ms, repeated to 0.2 s, against 200 steps of 1 ms, with
    constant inputs and compared at the instants both hit (every 5 ms).

    Blocks without dynamics (controllers: memoryless; reference and pulses: functions of time)
    must agree to round-off: their only input is the time, which the varying run reaches as a
    running sum a few ulp off, moving a smooth output by a few ulp of itself (the reference's
    second derivatives reach 2e3 here, with a 0.05 s fade-in): 1e-12, relative or absolute.
    The plant integrates with RK4, so two step sequences differ by their truncation errors: the
    1 ms run's error e is estimated against a run of 0.125 ms steps, and the varying run, whose
    steps are at most 1.5 times longer, has an error at most 1.5^4 e (about 5 e); the two then
    differ by at most about 6 e, asserted as 10 e (plus 1e-13 of round-off) per state.
    Measured: e <= 4e-14 (RK4 at 1 ms on this motion is near round-off), difference <= 1.4 e.
    """
    parameters = {k: v for k, v in PARAMETERS[name].items() if not k.startswith("noise_std")}
    inputs = inputs_at(name, 7)
    times, sizes = pattern_clock()
    varying = run_with(fmu_dir, name, parameters, len(sizes), times, sizes, inputs)
    constant = run_with(fmu_dir, name, parameters, 200, inputs=inputs)
    common_varying, common_constant = varying[len(PATTERN) - 1::len(PATTERN)], constant[4::5]
    if name != "QuadrotorPlant":
        np.testing.assert_allclose(common_varying, common_constant, rtol=1e-12, atol=1e-12)
        return
    fine = run_with(fmu_dir, name, parameters, 1600, [k * H / 8 for k in range(1600)],
                    [H / 8] * 1600, inputs)[39::40]
    error = np.abs(common_constant - fine).max(axis=0)
    difference = np.abs(common_varying - common_constant).max(axis=0)
    dynamic = slice(0, len(STATE) + 1)  # the states and the energy E; the rest describe inputs
    assert np.all(difference[dynamic] <= 10 * error[dynamic] + 1e-13), (difference, error)
    assert np.array_equal(common_varying[:, dynamic.stop:], common_constant[:, dynamic.stop:])


# --- canBeInstantiatedOnlyOncePerProcess = false ---------------------------------------------

SECOND = {
    "QuadrotorPlant": {"m": 2.5, "noise_std_lin": 0.1, "noise_seed": 9},
    "ForcePulses": {"t_x": 0.01, "amplitude": -3.0},
    "ReferenceTrajectory": {"path": 1, "z_hover": 2.0},
    "IdaPbcController": {"kp_3": 30.0},
    "BacksteppingController": {"m": 2.0},
}


@pytest.mark.parametrize("name", NAMES)
def test_two_instances_in_one_process_are_independent(fmu_dir, name):
    """Two instances with different parameters stepped alternately: each gives exactly what it
    gives alone."""
    alone = {}
    for label, parameters in (("a", PARAMETERS[name]), ("b", SECOND[name])):
        slave = Slave(fmu_dir / f"{name}.fmu", label).start(**parameters)
        alone[label] = advance(slave, name, range(50))
        close(slave)
    a = Slave(fmu_dir / f"{name}.fmu", "a").start(**PARAMETERS[name])
    b = Slave(fmu_dir / f"{name}.fmu", "b").start(**SECOND[name])
    try:
        rows = {"a": [], "b": []}
        for k in range(50):
            for label, slave in (("a", a), ("b", b)):
                rows[label].append(advance(slave, name, range(k, k + 1))[0])
        assert np.array_equal(np.array(rows["a"]), alone["a"])
        assert np.array_equal(np.array(rows["b"]), alone["b"])
        assert not np.array_equal(alone["a"], alone["b"])
    finally:
        close(a)
        close(b)


# --- canNotUseMemoryManagementFunctions = true -----------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_the_fmu_never_calls_the_hosts_allocator(fmu_dir, name):
    """The flag says the FMU manages its own memory: allocateMemory/freeMemory are never
    called, through a whole run with state serialization."""
    calls = []
    libc = ctypes.CDLL(None)
    libc.calloc.restype, libc.calloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t] * 2
    libc.free.argtypes = [ctypes.c_void_p]

    def allocate(n, size):
        calls.append("allocate")
        return libc.calloc(n, size)

    def release(pointer):
        calls.append("free")
        libc.free(pointer)

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2.defaultCallbacks.logger
    callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(allocate)
    callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(release)
    path = fmu_dir / f"{name}.fmu"
    md = read_model_description(str(path))
    folder = extract(str(path))
    try:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="alloc")
        fmu.instantiate(callbacks=callbacks)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        for k in range(10):
            fmu.doStep(k * H, H)
        state = fmu.getFMUstate()
        fmu.setFMUstate(fmu.deSerializeFMUstate(fmu.serializeFMUstate(state)))
        fmu.terminate()
        fmu.freeInstance()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    assert calls == []


# --- GUIDs across rebuilds -------------------------------------------------------------------


def guid_of(fmu: bytes | Path) -> str:
    data = fmu if isinstance(fmu, bytes) else Path(fmu).read_bytes()
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        text = archive.read("modelDescription.xml").decode()
    return text.split('guid="', 1)[1].split('"', 1)[0]


@pytest.fixture(scope="module")
def rebuilt(tmp_path_factory) -> tuple[Path, Path]:
    """Every FMU built twice from the same sources, into two folders."""
    first, second = tmp_path_factory.mktemp("build_1"), tmp_path_factory.mktemp("build_2")
    for folder in (first, second):
        for spec in CATALOG:
            build(spec, folder)
    return first, second


@pytest.mark.parametrize("name", NAMES)
def test_a_rebuild_gives_the_same_guid_and_the_same_bytes(rebuilt, fmu_dir, name):
    first, second = (folder / f"{name}.fmu" for folder in rebuilt)
    assert first.read_bytes() == second.read_bytes()
    spec = next(s for s in CATALOG if s.name == name)
    assert guid_of(first) == guid_of(second) == expected_guid(spec) == guid_of(
        fmu_dir / f"{name}.fmu")


@pytest.mark.parametrize("module", [model_description, bundler],
                         ids=["modelDescription completion", "bundler"])
def test_editing_build_code_makes_every_fmu_stale(fmu_dir, monkeypatch, module):
    # The completion and the bundler are build code, not bundled into the FMUs: their changes
    # must still reach the GUID, or `make fmus` and the tests would keep archives they no
    # longer write.
    assert all(is_current(spec, fmu_dir / f"{spec.name}.fmu") for spec in CATALOG)
    edited, read_text = Path(module.__file__), Path.read_text
    monkeypatch.setattr(Path, "read_text", lambda self, *args, **kwargs: read_text(
        self, *args, **kwargs) + ("# edited\n" if self == edited else ""))
    assert not any(is_current(spec, fmu_dir / f"{spec.name}.fmu") for spec in CATALOG)


def plant_states(system) -> np.ndarray:
    recorder = MemoryRecorder()
    result = Master(system, "gauss-seidel", system.experiment.step,
                    record=[f"plant.{n}" for n in STATE]).run([recorder])
    assert result.ok, result.message
    return np.column_stack([recorder.data[f"plant.{n}"] for n in STATE])


def libcosim_states(ssp: Path, steps: int) -> list[float]:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(str(ssp))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.step(steps)
    plant = execution.slave_index_from_instance_name("plant")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}
    values = observer.last_real_values(plant, [refs[n] for n in STATE])
    del execution
    return values


def test_an_ssp_written_before_a_rebuild_still_runs_after_it(rebuilt, tmp_path, monkeypatch):
    """`make ssp`, then `make fmus`: the SSP made from the first build and the FMUs of the
    rebuild carry the same GUIDs, so a host that checks the GUID it recorded against the FMU it
    loads accepts them (the FMUs themselves do not check); the SSP written again from the
    rebuild is byte-identical; and an unpacked SSP whose FMU files are replaced by the rebuilt
    ones (the SSD referring to FMU files on disk) runs in libcosim and in our master with
    results identical to the original archive's."""
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # libcosim's extraction folder
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # fmpy's, read_ssp's cache
    first, second = rebuilt
    no_noise = {"plant.noise_std_lin": 0.0, "plant.noise_std_ang": 0.0}
    before = closed_loop(load_scenario(), first, "idapbc").with_parameters(no_noise)
    before = before.with_experiment(stop=0.1)
    ssp = write_ssp(before, tmp_path / "before.ssp")
    with zipfile.ZipFile(ssp) as archive:
        recorded = {Path(n).name: guid_of(archive.read(n)) for n in archive.namelist()
                    if n.endswith(".fmu")}
    assert recorded == {f.name: guid_of(f) for f in second.glob("*.fmu") if f.name in recorded}
    after = closed_loop(load_scenario(), second, "idapbc").with_parameters(no_noise)
    rewritten = write_ssp(after.with_experiment(stop=0.1), tmp_path / "after.ssp")
    assert rewritten.read_bytes() == ssp.read_bytes()

    unpacked = tmp_path / "unpacked"
    with zipfile.ZipFile(ssp) as archive:
        archive.extractall(unpacked)
    for fmu in (unpacked / "resources").glob("*.fmu"):
        shutil.copyfile(second / fmu.name, fmu)  # what `make fmus` does to referenced files
    ssd = unpacked / "SystemStructure.ssd"
    assert np.array_equal(plant_states(read_ssp(ssd)), plant_states(read_ssp(ssp)))
    assert libcosim_states(ssd, 100) == libcosim_states(ssp, 100)


@pytest.mark.parametrize("name", ["a+b", "caf\u00e9", "a b", "a~b"])
def test_a_pythonfmu_crashes_its_host_exactly_where_the_master_refuses_to_unpack(
        fmu_dir, tmp_path, name):
    # pythonfmu 0.7 decodes only %20 of the resource URI fmpy passes (percent-encoded); it then
    # cannot import its slave and calls through a NULL pointer. If this starts to pass for a
    # refused folder, pythonfmu got fixed and orchestrator.engine.fmu.unpack_problem can go.
    # This project's FMUs decode the URI in their front library and run anywhere.
    folder = tmp_path / name
    folder.mkdir()
    plain = without_front(fmu_dir / "ForcePulses.fmu", tmp_path / "ForcePulses.fmu")

    def exit_code(fmu: Path) -> int:
        run = subprocess.run([sys.executable, "-m", "fmpy", "simulate", str(fmu),
                              "--stop-time", "0.01"], capture_output=True, text=True,
                             timeout=120, env={**os.environ, "TMPDIR": str(folder)})
        return run.returncode

    refused = unpack_problem(folder) is not None
    assert refused == (name in ("a+b", "caf\u00e9"))
    assert exit_code(plain) == (-11 if refused else 0)
    assert exit_code(fmu_dir / "ForcePulses.fmu") == 0
