"""The master: co-simulation of the four FMUs against the same blocks stepped in-process."""

import dataclasses
import inspect
import math
import os
import threading
import zipfile

import numpy as np
import pytest

from quadcosim.controllers.backstepping import Backstepping, BacksteppingParameters
from quadcosim.controllers.idapbc import IdaPbc, IdaPbcParameters
from quadcosim.controllers.pulses import PulseParameters, Pulses
from quadcosim.controllers.reference import Reference, ReferenceParameters
from quadcosim.orchestrator.engine.fmu import FmuCallError, FmuInstance, FmuPool
from quadcosim.orchestrator.engine.interface import read_interface
from quadcosim.orchestrator.engine.master import Master, Observer, RunError, SystemCheckError
from quadcosim.orchestrator.engine.recorder import CsvRecorder, MemoryRecorder
from quadcosim.orchestrator.engine.schedule import Get, Set
from quadcosim.orchestrator.engine.system import Component, Experiment, System
from quadcosim.orchestrator.studies.metrics import hover_omega2
from quadcosim.orchestrator.studies.run import run_system
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario
from quadcosim.plant.parameters import PlantParameters
from quadcosim.plant.signals import STATE
from quadcosim.plant.vehicle import Quadrotor

H = 1e-3
CONTROLLERS = {"idapbc": lambda: IdaPbc(IdaPbcParameters()),
               "backstepping": lambda: Backstepping(BacksteppingParameters())}


def in_process(controller: str, seconds: float, delay: bool) -> np.ndarray:
    """The blocks without FMI at 1 kHz, zero-order hold; row k = plant state at t_k.

    `delay`: the plant gets the command computed from the previous step's state and reference
    (what a Jacobi master does to a direct-feedthrough controller). Time inside a block after a
    step is t + h computed as the FMU does, so both see the same instants bit for bit."""
    vehicle = Quadrotor(PlantParameters(noise_std_lin=0.2, noise_std_ang=0.2, noise_seed=1))
    law, reference = CONTROLLERS[controller](), Reference(ReferenceParameters())
    pulses = Pulses(PulseParameters())
    rows = [list(vehicle.state)]
    block_time = 0.0
    previous = law.command(vehicle.state, reference.at(block_time))
    for k in range(round(seconds / H)):
        t = k * H
        command = law.command(vehicle.state, reference.at(block_time))
        vehicle.step(previous if delay else command, pulses.force(block_time), H)
        previous = command
        block_time = t + H
        rows.append(list(vehicle.state))
    return np.array(rows)


def cosimulate(fmu_dir, controller: str, seconds: float, algorithm: str) -> np.ndarray:
    system = closed_loop(load_scenario(), fmu_dir, controller).with_experiment(stop=seconds)
    memory = MemoryRecorder()
    result = Master(system, algorithm, output_interval=H,
                    record=[f"plant.{n}" for n in STATE]).run([memory])
    assert result.ok, result.message
    data = memory.data
    return np.column_stack([data[f"plant.{n}"] for n in STATE])


@pytest.mark.parametrize("controller", sorted(CONTROLLERS))
def test_gauss_seidel_equals_a_zero_order_hold_controller_in_process(fmu_dir, controller):
    fmi = cosimulate(fmu_dir, controller, 10.0, "gauss-seidel")
    reference = in_process(controller, 10.0, delay=False)
    assert fmi.shape == reference.shape
    assert np.max(np.abs(fmi - reference)) <= 1e-9


@pytest.mark.parametrize("controller", sorted(CONTROLLERS))
def test_jacobi_equals_the_same_loop_with_a_one_step_delay(fmu_dir, controller):
    fmi = cosimulate(fmu_dir, controller, 10.0, "jacobi")
    delayed = in_process(controller, 10.0, delay=True)
    undelayed = in_process(controller, 10.0, delay=False)
    assert np.max(np.abs(fmi - delayed)) <= 1e-9
    assert np.max(np.abs(fmi - undelayed)) > 1e-6  # the delay is real, and it is one step


def test_gauss_seidel_reads_the_controller_after_writing_its_inputs(fmu_dir):
    master = Master(closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=1.0))
    order = master.order
    assert order.index(Set("controller", "Real")) < order.index(Get("controller", "Real"))
    assert order.index(Get("controller", "Real")) < order.index(Set("plant", "Real"))
    jacobi = Master(closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=1.0),
                    "jacobi").order
    assert all(isinstance(n, Get) for n in jacobi[:4]) and all(
        isinstance(n, Set) for n in jacobi[4:])


class AskingMaster(Master):
    """Asks every FMU for every recorded output at every row (no reuse of the exchange)."""

    def _compile_recorder(self, instances) -> None:
        self.landing = {}
        super()._compile_recorder(instances)


@pytest.mark.parametrize("algorithm, controller_asked", [("gauss-seidel", 9), ("jacobi", 13)])
def test_recorded_rows_reusing_the_exchange_equal_asking_every_fmu(fmu_dir, algorithm,
                                                                  controller_asked):
    system = closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=4.2)
    rows, masters = {}, {}
    for kind in (Master, AskingMaster):
        memory = MemoryRecorder()
        masters[kind] = kind(system, algorithm, output_interval=H)
        assert masters[kind].run([memory]).ok
        rows[kind] = np.array(memory.rows)
    assert np.array_equal(rows[Master], rows[AskingMaster])  # bit for bit, the 4 s pulse too
    reads = masters[Master].recording.extra_reads
    asked = sorted((name, n.value) for _, _, _, n, _, name in reads)
    # The reference and the disturbance are read whole by the exchange, so never asked again.
    # Gauss-Seidel reads the controller after setting its inputs: its 4 commands are reused;
    # Jacobi reads it before (they depend on the new inputs), so all 13 outputs are asked.
    # The plant: its 12 states are reused, E, Omega2_applied_1..4 (Real) and 2 Integers asked.
    assert asked == [("controller", controller_asked), ("plant", 2), ("plant", 5)]
    assert len(masters[AskingMaster].recording.extra_reads) == 5


def test_time_is_not_accumulated_and_the_last_instant_is_recorded(fmu_dir):
    system = closed_loop(load_scenario(), fmu_dir, "backstepping").with_experiment(stop=2.0)
    memory = MemoryRecorder()
    result = Master(system, output_interval=0.01, record=["plant.z"]).run([memory])
    times = memory.data["time"]
    assert len(times) == 201 and times[-1] == 2.0 and result.steps == 2000
    assert np.all(times == np.arange(201) * 10 * H)  # k h exactly, never a running sum


@pytest.mark.parametrize("settings, message", [
    (dict(algorithm="newton"), "unknown algorithm 'newton'; valid: gauss-seidel, jacobi"),
    (dict(output_interval=0.0015), r"must be a positive multiple of the step 0\.001 s "
                                   r"\(nearest: 0\.001 or 0\.002 s\)$"),
    (dict(output_interval=0.9995), r"\(nearest: 0\.999 or 1 s\)$"),  # 12 digits, not :g's 6
    (dict(output_interval=0.0005), r"step 0\.001 s \(nearest: 0\.001 s\)$"),
    (dict(output_interval=-0.01), r"-0\.01 s must be a positive multiple of the step 0\.001 s$"),
    (dict(output_interval=math.nan), r"nan s must be a positive multiple of the step 0\.001 s$"),
    (dict(record=["plant.z", "plant.nope"]), r"cannot record plant\.nope: plant has no "
                                            "variable 'nope'$"),
    (dict(record=["plnt.z"]), r"plnt\.z: no component 'plnt' \(components: reference, "
                              r"controller, plant, disturbance\)"),
])
def test_bad_master_settings_are_refused(fmu_dir, settings, message):
    system = closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=1.0)
    with pytest.raises(RunError, match=message):
        Master(system, **settings)


def test_stop_time_must_be_whole_steps(fmu_dir):
    system = closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=1.0005,
                                                                               step=1e-3)
    with pytest.raises(RunError, match="not a whole number"):
        Master(system)


def test_a_system_without_components_steps_through_time():
    # The stepping loop is compiled per system: with nothing to transfer or step it is still one.
    system = System([], [], Experiment(stop=0.01))
    memory = MemoryRecorder()
    result = Master(system, output_interval=0.005).run([memory])
    assert result.ok and result.steps == 10
    assert [row[0] for row in memory.rows] == pytest.approx([0.0, 0.005, 0.01])


def test_each_wiring_files_its_own_stepping_loop_source(fmu_dir):
    # Two systems of one name, other wiring: a traceback or inspect shows each its own lines.
    full = closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=0.002)
    alone = System([full.component("disturbance")], [], full.experiment, full.name)
    sources = []
    for system in (full, alone):
        master = Master(system, output_interval=H)
        assert master.run().ok
        sources.append(inspect.getsource(master._steps_function()))
    assert sources[0].count("fmi2DoStep") == 4 and sources[1].count("fmi2DoStep") == 1
    assert "status = f0(" in sources[0] and "status = f0(" not in sources[1]



class Holding(Observer):
    """Holds the run at its first row until `release` is set."""

    def __init__(self) -> None:
        self.started, self.release = threading.Event(), threading.Event()

    def record(self, row: list) -> None:
        self.started.set()
        self.release.wait(30)


def test_one_master_runs_once_at_a_time(fmu_dir):
    # Its instances live on the master: a second run at once would free the first's FMUs
    # (a segfault before).
    master = Master(closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=0.05))
    holding = Holding()
    first = threading.Thread(target=master.run, args=([holding],))
    first.start()
    assert holding.started.wait(30)
    with pytest.raises(RunError, match="this Master is running already"):
        master.run()
    holding.release.set()
    first.join(30)
    assert master.run().ok  # and again once it is done


def test_the_master_checks_the_system_it_is_given(fmu_dir):
    # The Python API's own door: what run_system and the CLI refuse, Master refuses too.
    loop = closed_loop(load_scenario(), fmu_dir, "idapbc")
    twice = dataclasses.replace(loop, components=[*loop.components, loop.component("plant")])
    misspelt = loop.with_parameters({"plant.mass": 3.0})
    for system, problem in ((twice, "component name 'plant' is used more than once"),
                            (misspelt, "plant.mass: no such variable")):
        with pytest.raises(SystemCheckError) as refused:
            Master(system)
        assert any(p.startswith(problem) for p in refused.value.problems)


def test_an_unforeseen_error_fails_the_run_and_finishes_every_observer(fmu_dir, tmp_path,
                                                                       monkeypatch):
    master = Master(closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(stop=0.05))

    def broken(_instances) -> None:
        raise ValueError("a bug")

    monkeypatch.setattr(master, "_initialize", broken)
    csv = CsvRecorder(tmp_path / "results.csv")
    result = master.run([csv])
    assert result.status == "failed" and result.message.startswith("ValueError: a bug (at ")
    assert result.message.endswith(" in broken)")  # where, for a bug report
    assert csv.writer.poll() is not None  # the writer process ended with the run


@pytest.mark.parametrize("record, message", [
    ("plant.z", "record takes a list of 'instance.variable' names, not the string 'plant.z'"),
    (["plant.z", "plant.z"], "plant.z is named twice"),
    (["z", "plant.zz"], "'z' is not of the form instance.variable; plant.zz: plant has no "
                        "variable 'zz'"),
    ([123], "123 is not a name"),
])
def test_a_bad_record_selection_names_every_offender(fmu_dir, record, message):
    with pytest.raises(RunError, match=message):
        Master(closed_loop(load_scenario(), fmu_dir, "idapbc"), record=record)


def test_metrics_the_recorded_columns_cannot_tell_are_none(fmu_dir, tmp_path):
    pose = [f"plant.{n}" for n in ("x", "y", "z", "phi", "theta", "psi")]
    reference = [f"reference.{n}_ref" for n in ("x", "y", "z", "psi")]
    outcome = run_system(closed_loop(load_scenario(), fmu_dir, "idapbc").with_experiment(
        stop=0.1), tmp_path, record=pose + reference)
    assert outcome.metrics["position_error_rms_m"] > 0
    assert [outcome.metrics[k] for k in ("saturated_steps", "control_effort_rad2_per_s",
                                         "control_effort_beyond_hover_rad2_per_s")] == [None] * 3


def test_hover_takes_the_rotor_tilt_into_account():
    # A rotor tilted by alpha lifts with b cos(alpha) Omega^2.
    plant = {"m": 2.0, "g": 9.81, "b": 1e-5}
    assert hover_omega2(plant) == pytest.approx(2.0 * 9.81 / 4e-5)
    assert hover_omega2({**plant, "alpha": 0.3}) == pytest.approx(2.0 * 9.81 / (4e-5
                                                                            * math.cos(0.3)))


def test_a_memory_recorder_that_never_started_holds_an_empty_time_column():
    assert MemoryRecorder().data.dtype.names == ("time",) and len(MemoryRecorder().data) == 0


@pytest.mark.parametrize("name", ["a,b", 'say "a"', "", "tab\there", "line\nbreak"])
def test_a_component_name_that_would_break_its_columns_is_refused(fmu_dir, name):
    system = System([Component(name, fmu_dir / "ReferenceTrajectory.fmu")], [],
                    Experiment(stop=0.01))
    with pytest.raises(SystemCheckError, match="component name "):
        Master(system)


@pytest.mark.parametrize("name", ["reference 1", "ref.v2"])
def test_a_component_name_with_spaces_or_dots_runs(fmu_dir, name):  # as an SSP may name one
    system = System([Component(name, fmu_dir / "ReferenceTrajectory.fmu")], [],
                    Experiment(stop=0.01))
    memory = MemoryRecorder()
    assert Master(system).run([memory]).ok and f"{name}.x_ref" in memory.data.dtype.names


def test_an_experiment_of_strings_is_refused_naming_the_fields():
    why = Experiment("0", 1.0, "0.001").problem()
    assert why == "experiment start = '0', step = '0.001': a time in seconds is a number"
    assert Experiment(0, np.int64(1), np.float32(0.5)).problem() is None  # numpy's numbers too


def test_a_library_that_fails_to_load_leaves_the_working_directory_where_it_was(fmu_dir,
                                                                                tmp_path):
    # fmpy changes into the library's folder to load it, and does not change back on failure.
    broken = tmp_path / "ForcePulses.fmu"
    with zipfile.ZipFile(fmu_dir / "ForcePulses.fmu") as src, \
            zipfile.ZipFile(broken, "w") as dst:
        for info in src.infolist():
            garbage = info.filename.endswith(".so")
            dst.writestr(info, b"not an ELF file" if garbage else src.read(info))
    pool, before = FmuPool(), os.getcwd()
    try:
        with pytest.raises(FmuCallError, match="^pulses: loading its library failed: Failed "
                                               "to load shared library .*ForcePulses.so"):
            FmuInstance("pulses", read_interface(broken), pool.unzip(broken))
    finally:
        pool.close()
    assert os.getcwd() == before
