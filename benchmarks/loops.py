"""The five ways the benchmark runs the paper closed loop (columns a-e of section 1).

Each column's figures are a `Run`: the wall time of the whole call (load, instantiate,
initialize, simulate, free), the wall time of the stepping loop alone where it can be separated,
the number of macro steps and the plant state at the stop time (for the equality checks).
(a) and (b) come from one call, run_interleaved, in which they take turns; so do (a) and the
floors in the growth runs.
"""

import contextlib
import ctypes
import gc
import shutil
import statistics
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from quadcosim.controllers.backstepping import Backstepping, BacksteppingParameters
from quadcosim.controllers.idapbc import IdaPbc, IdaPbcParameters
from quadcosim.controllers.pulses import PulseParameters, Pulses
from quadcosim.controllers.reference import Reference, ReferenceParameters
from quadcosim.orchestrator.engine.fmu import FmuPool
from quadcosim.orchestrator.engine.interface import FmuInterface, read_interface
from quadcosim.orchestrator.engine.master import Master, Observer, RunResult
from quadcosim.orchestrator.engine.system import System
from quadcosim.orchestrator.studies.run import run_system
from quadcosim.plant.parameters import PlantParameters
from quadcosim.plant.signals import STATE
from quadcosim.plant.vehicle import Quadrotor

LAWS = {"idapbc": (IdaPbc, IdaPbcParameters), "backstepping": (Backstepping,
                                                                 BacksteppingParameters)}


@dataclass
class Run:
    total: float  # s, the whole call
    loop: float | None  # s, the stepping loop alone (None: not separable)
    steps: int
    state: list[float]  # plant state at the stop time, quadcosim.plant.signals.STATE order
    rows: int = 0  # rows recorded
    steady: float | None = None  # s per step, median over the recording intervals or turns

    @property
    def loop_us(self) -> float | None:
        """us per step of the stepping loop."""
        return None if self.loop is None else self.loop / self.steps * 1e6


# --- (a) quadcosim ------------------------------------------------------------------------------


class LoopClock(Observer):
    """Notes the wall time of every recorded row: the first row is recorded after
    initialization at t = start, the last one after the last step, so the gaps between rows
    are the stepping loop (with its recording). Costs one perf_counter() and one append per
    recorded row."""

    def start(self, system, columns) -> None:
        self.marks: list[float] = []  # s, when each row arrived

    def record(self, row) -> None:
        self.marks.append(time.perf_counter())

    def gaps(self) -> list[float]:
        """s between consecutive rows."""
        return [b - a for a, b in zip(self.marks, self.marks[1:])]


# --- (b) the floor: raw ctypes over the same FMUs ------------------------------------------------


def _pointer(array, offset: int):
    """A double* to array[offset]: an FMU writes or reads a slice in place."""
    return ctypes.cast(ctypes.addressof(array) + offset * ctypes.sizeof(ctypes.c_double),
                       ctypes.POINTER(ctypes.c_double))


def value_references(interface: FmuInterface, names: Sequence[str]) -> ctypes.Array:
    """The value references of `names`, as the array a raw fmi2Get*/fmi2Set* call takes."""
    return (ctypes.c_uint * len(names))(*(interface.variables[n].value_reference
                                          for n in names))


def open_slave(component, pool: FmuPool, start: float):
    """fmpy loads and instantiates the component's FMU, sets up the experiment, sets the
    component's parameters and enters initialization mode."""
    from fmpy.fmi2 import FMU2Slave

    face = read_interface(component.fmu)
    slave = FMU2Slave(guid=face.guid, unzipDirectory=str(pool.unzip(component.fmu)),
                      modelIdentifier=face.model_identifier, instanceName=component.name)
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=start)
        for key, value in component.parameters.items():
            v = face.variables[key]
            if v.type == "Real":
                slave.setReal([v.value_reference], [float(value)])
            else:
                slave.setInteger([v.value_reference], [int(value)])
        slave.enterInitializationMode()
    except BaseException:
        slave.freeInstance()
        raise
    return slave


RAW = ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep")


def raw_library(slave, keep_gil: bool = True):
    """The FMI functions of an fmpy-loaded slave for direct calls with ready ctypes arguments
    (c_void_p, arrays, c_size_t, c_double, c_int). keep_gil: through a second handle opened as
    ctypes.PyDLL without argument types, as quadcosim's master calls (its calls keep the GIL, a
    Python FMU takes it straight back anyway; no per-argument conversion); otherwise fmpy's own
    CDLL handle with its argument types, whose every call releases and re-acquires the GIL."""
    if not keep_gil:
        return slave.dll
    fast = ctypes.PyDLL(slave.dll._name)
    for name in RAW:
        getattr(fast, name).restype = ctypes.c_int
    return fast


def release_library(library, slave) -> None:
    """Close the second handle of raw_library (after fmi2FreeInstance)."""
    if library is not slave.dll:
        from fmpy import freeLibrary

        freeLibrary(library._handle)


class FloorLoop:
    """(b) with its FMUs open: fmpy loads and instantiates them, then the FMI functions are
    called straight from the shared libraries (see raw_library; quadcosim's master calls the
    same way) with preallocated arrays and arguments, no status checks, no recording.
    `advance(k0, k1)` takes macro steps k0 .. k1 - 1, each in quadcosim's Gauss-Seidel order
    (engine.schedule): get reference (12) and plant (12) into the controller's input array,
    get disturbance (3) into the plant's input array, set controller (24), get controller (4)
    into the plant's input array, set plant (7), doStep reference, controller, plant,
    disturbance. A context manager: leaving it terminates and frees the instances."""

    def __init__(self, system: System, keep_gil: bool = True) -> None:
        self.system, self.keep_gil = system, keep_gil
        self.experiment, self.steps = system.experiment, system.experiment.steps
        self.pool = FmuPool()
        self.slaves, self.libraries = {}, {}
        self.stepping = False  # past initialization (fmi2Terminate is allowed)
        self.state_bytes: list[int] = []  # the FMUs' serialized state at each renewal
        try:
            self._open(self.experiment.start)
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> "FloorLoop":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _open(self, start: float) -> None:
        system, keep_gil = self.system, self.keep_gil
        comps = {c.name: c for c in system.components}
        faces = {name: read_interface(c.fmu) for name, c in comps.items()}
        wires = {}  # (source, target) -> [(source variable, target variable)]
        for c in system.connections:
            wires.setdefault((c.source.component, c.target.component), []).append(
                (c.source.variable, c.target.variable))
        if len(wires) != 4:
            raise ValueError("the floor loop is written for the paper's 4 links, got "
                             f"{sorted(wires)}")
        ref_ctrl, plant_ctrl = wires["reference", "controller"], wires["plant", "controller"]
        ctrl_plant, dist_plant = wires["controller", "plant"], wires["disturbance", "plant"]
        for name in ("reference", "controller", "plant", "disturbance"):
            self.slaves[name] = open_slave(comps[name], self.pool, start)
            self.libraries[name] = raw_library(self.slaves[name], keep_gil)
        ctrl_in = (ctypes.c_double * (len(ref_ctrl) + len(plant_ctrl)))()
        plant_in = (ctypes.c_double * (len(ctrl_plant) + len(dist_plant)))()
        ref_vr = value_references(faces["reference"], [s for s, _ in ref_ctrl])
        plant_vr = value_references(faces["plant"], [s for s, _ in plant_ctrl])
        dist_vr = value_references(faces["disturbance"], [s for s, _ in dist_plant])
        ctrl_in_vr = value_references(faces["controller"], [t for _, t in ref_ctrl + plant_ctrl])
        ctrl_out_vr = value_references(faces["controller"], [s for s, _ in ctrl_plant])
        plant_in_vr = value_references(faces["plant"], [t for _, t in ctrl_plant + dist_plant])
        size = ctypes.c_size_t
        r, c, p, d = (ctypes.c_void_p(self.slaves[n].component)
                      for n in ("reference", "controller", "plant", "disturbance"))
        dll = self.libraries
        get_r, get_c = dll["reference"].fmi2GetReal, dll["controller"].fmi2GetReal
        get_p, get_d = dll["plant"].fmi2GetReal, dll["disturbance"].fmi2GetReal
        set_c, set_p = dll["controller"].fmi2SetReal, dll["plant"].fmi2SetReal
        step_r, step_c = dll["reference"].fmi2DoStep, dll["controller"].fmi2DoStep
        step_p, step_d = dll["plant"].fmi2DoStep, dll["disturbance"].fmi2DoStep
        # The six transfers of a step as (function, its arguments), in order; advance() has
        # them written out (no Python call per transfer), the initial exchange loops over them.
        self._transfers = (
            (get_r, (r, ref_vr, size(len(ref_vr)), _pointer(ctrl_in, 0))),
            (get_p, (p, plant_vr, size(len(plant_vr)), _pointer(ctrl_in, len(ref_vr)))),
            (get_d, (d, dist_vr, size(len(dist_vr)), _pointer(plant_in, len(ctrl_plant)))),
            (set_c, (c, ctrl_in_vr, size(len(ctrl_in_vr)), ctrl_in)),
            (get_c, (c, ctrl_out_vr, size(len(ctrl_out_vr)), _pointer(plant_in, 0))),
            (set_p, (p, plant_in_vr, size(len(plant_in_vr)), plant_in)),
        )
        self._do_steps = ((step_r, r), (step_c, c), (step_p, p), (step_d, d))
        self._state = (get_p, p, value_references(faces["plant"], list(STATE)))
        for call, args in self._transfers:  # start values along the connections, as the
            call(*args)  # master's initialization propagates them
        for slave in self.slaves.values():
            slave.exitInitializationMode()
        self.stepping = True

    def advance(self, k0: int, k1: int) -> None:
        """Macro steps k0 .. k1 - 1 (the step starting at start + k h is step k)."""
        ((get_r, (r, ref_vr, n_ref, ref_dst)), (get_p, (p, plant_vr, n_pl, plant_dst)),
         (get_d, (d, dist_vr, n_di, dist_dst)), (set_c, (c, ctrl_in_vr, n_ci, ctrl_in)),
         (get_c, (_, ctrl_out_vr, n_co, ctrl_dst)),
         (set_p, (_, plant_in_vr, n_pi, plant_in))) = self._transfers
        (step_r, _), (step_c, _), (step_p, _), (step_d, _) = self._do_steps
        start, h = self.experiment.start, self.experiment.step
        step, one = ctypes.c_double(h), ctypes.c_int(1)
        for k in range(k0, k1):
            t = ctypes.c_double(start + k * h)
            get_r(r, ref_vr, n_ref, ref_dst)
            get_p(p, plant_vr, n_pl, plant_dst)
            get_d(d, dist_vr, n_di, dist_dst)
            set_c(c, ctrl_in_vr, n_ci, ctrl_in)
            get_c(c, ctrl_out_vr, n_co, ctrl_dst)
            set_p(p, plant_in_vr, n_pi, plant_in)
            step_r(r, t, step, one)
            step_c(c, t, step, one)
            step_p(p, t, step, one)
            step_d(d, t, step, one)

    def state(self) -> list[float]:
        """The plant's state now, quadcosim.plant.signals.STATE order."""
        get_p, p, state_vr = self._state
        values = (ctypes.c_double * len(STATE))()
        if get_p(p, state_vr, ctypes.c_size_t(len(STATE)), values) != 0:
            raise RuntimeError("floor loop: the plant refused fmi2GetReal")
        return list(values)

    def renew(self, step: int) -> None:
        """New FMU instances in place of the old ones, which are freed, set up to start at step
        `step` and given the old ones' FMU state (serialized, then set into the new instance):
        the same trajectory, the plant's noise included, on fresh per-instance objects (the
        slaves, their models, pythonfmu's instances; the modules, the shared libraries and
        the interpreter stay). advance() goes on from that step. The serialized state's size
        is noted (state_bytes): a model state that grew would be carried along."""
        states = {}
        for name, slave in self.slaves.items():
            state = slave.getFMUstate()
            try:
                states[name] = slave.serializeFMUstate(state)
            finally:
                slave.freeFMUstate(state)
        self.state_bytes.append(sum(map(len, states.values())))
        self._free()
        self._open(self.experiment.start + step * self.experiment.step)
        for name, slave in self.slaves.items():
            state = slave.deSerializeFMUstate(states[name])
            try:
                slave.setFMUstate(state)
            finally:
                slave.freeFMUstate(state)

    def close(self) -> None:
        """Terminate and free every instance (each once, even if an earlier close failed)."""
        self._free()
        self.pool.close()

    def _free(self) -> None:
        """Each instance once: terminated if it got past initialization, then freed."""
        stepping, self.stepping = self.stepping, False
        self._transfers = self._do_steps = self._state = None  # no call into a freed instance
        while self.slaves:
            name, slave = self.slaves.popitem()
            library = self.libraries.pop(name, None)
            try:
                if stepping:
                    slave.terminate()
            finally:
                slave.freeInstance()
                if library is not None:
                    release_library(library, slave)


# --- (a) and (b) interleaved ---------------------------------------------------------------------


class FloorBeside(Observer):
    """Runs open FloorLoops in the gaps of a master's run: at each recorded row after the
    first, each floor in turn takes the macro steps the master took since the row before, and
    each turn's time is noted. The loops then take turns every `steps_per_row` steps (10 ms of
    simulated time, a few ms of wall time), so a change of the machine's pace, which on a
    shared VM lasts seconds, reaches them alike; one run after the other, it can fall on one of
    them only. Two or more floors reverse their order every row: the loop that runs right after
    the master is slower (docs/performance.md, "(a) and (b) take turns in one run").

    With `life` (steps, a whole number of rows), the floors are renewed (FloorLoop.renew)
    each time they have taken that many steps, so that their instances are never older than
    that: beside a long run, a floor whose instances cannot grow with the run's length (a cost
    per step that rose along a run, in the master, its recording or the FMU instances, would
    show as the master's cost over the floor's rising; one that rose with the FMUs' state
    would not, as the renewed floor carries that state). The renewals are nobody's time."""

    def __init__(self, floors: Sequence[FloorLoop], steps_per_row: int,
                 life: int | None = None) -> None:
        if life is not None and (life <= 0 or life % steps_per_row):
            raise ValueError(f"a floor's life of {life} steps is not a positive whole number "
                             f"of rows of {steps_per_row} steps")
        self.floors, self.steps_per_row, self.life = floors, steps_per_row, life

    def start(self, system, columns) -> None:
        self.done = -1  # steps the master has taken by the row before; -1 until the first row
        self.turns: list[list[float]] = [[] for _ in self.floors]  # s, each floor's turns
        self.renewals: list[float] = []  # s spent renewing the floors before each turn

    def record(self, row) -> None:
        if self.done < 0:
            self.done = 0
            return
        renewing = 0.0
        if self.life is not None and self.done and self.done % self.life == 0:
            t0 = time.perf_counter()
            for floor in self.floors:
                floor.renew(self.done)
            renewing = time.perf_counter() - t0
        self.renewals.append(renewing)
        k0, k1 = self.done, min(self.done + self.steps_per_row, self.floors[0].steps)
        order = zip(self.floors, self.turns)
        for floor, turns in (order if len(self.turns[0]) % 2 == 0 else reversed(list(order))):
            t0 = time.perf_counter()
            floor.advance(k0, k1)
            turns.append(time.perf_counter() - t0)
        self.done = k1

    @property
    def time(self) -> float:
        """s spent in every floor's turns and renewals."""
        return sum(map(sum, self.turns)) + sum(self.renewals)


@dataclass
class Interleaved:
    a: Run  # the master's run, every floor's turns left out of its times
    floors: list[Run]  # each floor: its opening and closing, and its turns
    a_gaps: list[float]  # s, the master's time for steps [10 i, 10 i + 10) (10 = steps per row)
    turns: list[list[float]]  # s, each floor's time for the same steps
    state_bytes: list[int]  # the first floor's serialized FMU state at each renewal

    @property
    def ratios(self) -> list[float]:
        """a over the first floor, per turn."""
        return [a / b for a, b in zip(self.a_gaps, self.turns[0])]


def run_interleaved(system: System, record: list[str] | None | str = "run_system",
                    floors: Sequence[bool] = (True,), output_interval: float = 0.01,
                    life: int | None = None, floor_system: System | None = None
                    ) -> Interleaved:
    """A master's run with FloorBeside over the same FMUs (other instances), each column's
    times without the others'. record "run_system": what `quadcosim run` does (results.csv,
    metrics, summary.json); otherwise Master.run alone with that record argument: [] records
    nothing (the loop's machinery only), None reads every output every 10 ms and hands the
    rows to no one. floors: one FloorLoop per entry, its keep_gil (see raw_library). life:
    the floors are renewed every that many steps (FloorBeside). floor_system: the floors'
    system when it is not the master's (the paper loop beside a system of several vehicles;
    same experiment)."""
    if floor_system is not None and floor_system.experiment != system.experiment:
        raise ValueError(f"the floors' experiment {floor_system.experiment} is not the "
                         f"master's {system.experiment}")
    every = round(output_interval / system.experiment.step)
    with contextlib.ExitStack() as stack:
        openings = []
        for keep_gil in floors:
            t0 = time.perf_counter()
            floor = stack.enter_context(FloorLoop(floor_system or system, keep_gil))
            openings.append((floor, time.perf_counter() - t0))
        beside, clock = FloorBeside([f for f, _ in openings], every, life), LoopClock()
        if record == "run_system":
            wall, a_state, rows, steps = _run_system_beside(system, output_interval,
                                                            [clock, beside])
        else:
            t1 = time.perf_counter()
            result = Master(system, "gauss-seidel", output_interval, record).run([clock, beside])
            wall = time.perf_counter() - t1
            require_completed(result, "master run")
            a_state, rows, steps = [], 0, result.steps
        a_total = wall - beside.time
        if beside.done != steps:
            raise RuntimeError(f"the floors took {beside.done} of {steps} steps")
        runs = []
        for (floor, opening), turns in zip(openings, beside.turns):
            t2 = time.perf_counter()
            state = floor.state()
            floor.close()
            runs.append(Run(opening + sum(turns) + time.perf_counter() - t2, sum(turns),
                            steps, state, steady=statistics.median(turns) / every))
    # The turns at row i take the steps the master took from row i-1 to row i; they run inside
    # the next gap (row i to row i+1), the last ones after every gap; so do the renewals.
    gaps = clock.gaps()
    in_gap = [sum(t) + renewing for *t, renewing in zip(*beside.turns, beside.renewals)]
    a_gaps = gaps[:1] + [g - c for g, c in zip(gaps[1:], in_gap)]
    a = Run(a_total, sum(a_gaps), steps, a_state, rows, statistics.median(a_gaps) / every)
    return Interleaved(a, runs, a_gaps, beside.turns, openings[0][0].state_bytes)


def require_completed(result: RunResult, what: str) -> None:
    """A run that did not complete is no measurement: it ends the benchmark, as Ctrl-C when
    the master stopped for one (it catches the press and returns)."""
    if result.status == "interrupted":
        raise KeyboardInterrupt
    if not result.ok:
        raise RuntimeError(f"{what} failed: {result.message}")


def _run_system_beside(system: System, output_interval: float, observers: list[Observer]
                       ) -> tuple[float, list[float], int, int]:
    """run_system into a scratch folder: its wall time, the plant's final state (read back
    from results.csv afterwards), rows, steps."""
    out = Path(tempfile.mkdtemp(prefix="qcs_bench_"))
    try:
        t0 = time.perf_counter()
        outcome = run_system(system, out, "gauss-seidel", output_interval, observers=observers)
        wall = time.perf_counter() - t0
        require_completed(outcome.result, "quadcosim run")
        data = outcome.data
        return (wall, [float(data[-1][f"plant.{n}"]) for n in STATE], len(data),
                outcome.result.steps)
    finally:
        shutil.rmtree(out, ignore_errors=True)


# --- (c) the same blocks in-process -------------------------------------------------------------


def in_process_blocks(scenario, controller: str):
    """Fresh blocks with the scenario's parameters: vehicle, law, reference, pulses."""
    params = scenario.parameters
    law_class, law_parameters = LAWS[controller]
    return (Quadrotor(PlantParameters(**params.get("plant", {}))),
            law_class(law_parameters(**params.get("controller", {}))),
            Reference(ReferenceParameters(**params.get("reference", {}))),
            Pulses(PulseParameters(**params.get("disturbance", {}))))


def run_in_process(scenario, controller: str) -> Run:
    """tests/orchestrator/test_master.py's zero-order-hold loop (what Gauss-Seidel computes),
    without rows: each block's time after a step is t + h, as inside the FMU."""
    x = scenario.experiment
    t0 = time.perf_counter()
    vehicle, law, reference, pulses = in_process_blocks(scenario, controller)
    step, command, at, force = vehicle.step, law.command, reference.at, pulses.force
    start, h, steps = x.start, x.step, x.steps
    block_time = start
    t1 = time.perf_counter()
    for k in range(steps):
        step(command(vehicle.state, at(block_time)), force(block_time), h)
        block_time = start + k * h + h
    loop = time.perf_counter() - t1
    return Run(time.perf_counter() - t0, loop, steps, list(vehicle.state))


# --- (d) fmpy.ssp, (e) libcosim on the exported SSP ----------------------------------------------


def fmpy_parameter_set(system: System):
    """The scenario's parameter values as fmpy.ssp's own parameter_set (it ignores the SSD's
    bindings), names `<component>.<variable>`."""
    from fmpy.ssp.ssd import Parameter, ParameterSet

    parameters = []
    for c in system.components:
        face = read_interface(c.fmu)
        for name, value in c.parameters.items():
            kind = face.variables[name].type
            kind = "Integer" if kind == "Enumeration" else kind
            parameters.append(Parameter(name=f"{c.name}.{name}", type=kind, value=str(value)))
    return ParameterSet(parameters=parameters)


def run_fmpy_ssp(ssp: Path, system: System) -> Run:
    """fmpy.ssp.simulate_ssp: fixed-step Jacobi, one scalar per get/set, one row per step with
    every connector (its own recording); time accumulated by addition, so it takes one step
    more than stop / step. Row k holds the outputs after the step that starts at row k's time."""
    from fmpy.ssp.simulation import simulate_ssp

    x = system.experiment
    parameter_set = fmpy_parameter_set(system)
    gc.collect()
    t0 = time.perf_counter()
    result = simulate_ssp(str(ssp), start_time=x.start, stop_time=x.stop, step_size=x.step,
                          parameter_set=parameter_set)
    total = time.perf_counter() - t0
    at_stop = result[x.steps - 1]  # after the step starting at (steps - 1) h: state at stop
    if abs(float(at_stop["time"]) + x.step - x.stop) > 1e-6:
        raise RuntimeError(f"fmpy.ssp row {x.steps - 1} is at t = {at_stop['time']}")
    return Run(total, None, len(result), [float(at_stop[f"plant.{n}"]) for n in STATE],
               len(result))


def run_libcosim(ssp: Path, system: System) -> Run:
    """libcosimpy: CosimExecution.from_ssp_file (applies the SSD's parameter bindings), a
    last-value observer (to read the final state), step to the stop time, destroy."""
    from libcosimpy import _internal
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    x = system.experiment
    step_ns = round(x.step * 1e9)
    gc.collect()
    t0 = time.perf_counter()
    try:
        execution = CosimExecution.from_ssp_file(str(ssp), step_size=step_ns)
    except AssertionError:
        raise RuntimeError("libcosim refused the SSP: "
                           f"{_internal.get_last_error_message()}") from None
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    t1 = time.perf_counter()
    if not execution.step(x.steps):
        raise RuntimeError(f"libcosim failed: {_internal.get_last_error_message()}")
    loop = time.perf_counter() - t1
    now = execution.status().current_time
    if now != round(x.stop * 1e9):
        raise RuntimeError(f"libcosim stopped at {now} ns")
    plant = execution.slave_index_from_instance_name("plant")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}
    state = observer.last_real_values(plant, [refs[n] for n in STATE])
    del observer, execution
    gc.collect()
    return Run(time.perf_counter() - t0, loop, x.steps, [float(v) for v in state])
