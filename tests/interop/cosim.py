"""The cross-tool runs: one paper closed loop, exported with `write_ssp`, run by libcosim
(libcosimpy), by fmpy.ssp and by quadcosim's own master, plus replicas of our Jacobi master that
adopt one engine's convention at a time, so that every difference can be named and measured.

Every run returns the twelve plant states after each step, an array of shape (STEPS, 12) whose
row k - 1 holds the state at t_k = k h (k = 1 .. STEPS), whatever the engine's own labels:
- quadcosim's recorder labels a row with the instant it was read, before the step (row t_k is the
  state at t_k);
- fmpy.ssp labels a row with the START of the step whose result it holds (row t holds the state
  at t + h);
- libcosim's time series observer labels a sample with its step number and the time in integer
  nanoseconds (step k at k * 1e6 ns).

The runs are independent, so `run_all` spreads them over worker processes (each engine then also
has a process of its own, and its temporary files a folder of the caller's choosing).
`python -m tests.interop.measure` prints the figures docs/importing.md quotes.
"""

import ctypes
import multiprocessing
import os
import tempfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadcosim.orchestrator.engine.master import Master
from quadcosim.orchestrator.engine.recorder import MemoryRecorder
from quadcosim.orchestrator.engine.ssp import write_ssp
from quadcosim.orchestrator.engine.system import System
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario
from quadcosim.plant.signals import STATE

H = 1e-3  # s, the paper's communication step
STOP = 20.0  # s
STEPS = 20_000
NS = 1_000_000  # h in libcosim's integer nanoseconds
CONTROLLERS = ("idapbc", "backstepping")
NOISE_OFF = {"plant.noise_std_lin": 0.0, "plant.noise_std_ang": 0.0}
GROUPS = {"position": STATE[0:3], "attitude": STATE[3:6], "velocity": STATE[6:9],
          "angular rate": STATE[9:12]}
UNITS = {"position": "m", "attitude": "rad", "velocity": "m/s", "angular rate": "rad/s"}

# Max |Gauss-Seidel - Jacobi| per state group over the 20 s: the one-step delay Jacobi puts into
# the loop (the controller's command computed from the state one step old). docs/importing.md
# quotes these figures (a test checks); re-measure with `python -m tests.interop.measure`.
GAUSS_SEIDEL_VS_JACOBI = {
    "idapbc": {"position": 6.2e-3, "attitude": 7.3e-3, "velocity": 2.6e-2,
               "angular rate": 4.2e-2},
    "backstepping": {"position": 2.0e-3, "attitude": 4.7e-3, "velocity": 7.8e-3,
                     "angular rate": 4.0e-2},
}

# engine -> what it is; the first four are the ones users run, the rest are replicas.
ENGINES = {
    "jacobi": "quadcosim Master, Jacobi",
    "gauss-seidel": "quadcosim Master, Gauss-Seidel (the default)",
    "libcosim": "libcosimpy 0.0.6, CosimExecution.from_ssp_file",
    "fmpy.ssp": "fmpy 0.3.32, fmpy.ssp.simulate_ssp",
    "libcosim-clock": "our Jacobi master passing libcosim's t_k and h_k to fmi2DoStep",
    "fmpy-conventions": "our Jacobi master with fmpy.ssp's zero start and running-sum clock",
    "zero-start": "our Jacobi master with fmpy.ssp's zero start only",
}
# Longest first, so that two workers finish together.
ORDER = ("fmpy.ssp", "libcosim", "gauss-seidel", "jacobi", "zero-start", "libcosim-clock",
         "fmpy-conventions")
# The replicas that reproduce an engine bit for bit run over the first 5 s only (that includes
# the first force pulse, at 4 s): enough to show that nothing else differs, at a quarter of the
# cost. The other runs cover the whole 20 s.
REPLICA_STOP = 5.0
REPLICA_STEPS = 5_000


def paper_loop(fmu_dir: Path, controller: str) -> System:
    """The paper scenario's closed loop with `controller`, noise off, 20 s at 1 ms."""
    system = closed_loop(load_scenario(), Path(fmu_dir), controller)
    return system.with_parameters(NOISE_OFF).with_experiment(start=0.0, stop=STOP, step=H)


def export(fmu_dir: Path, controller: str, folder: Path) -> Path:
    return write_ssp(paper_loop(fmu_dir, controller), Path(folder) / f"paper_{controller}.ssp")


# --- the engines' clocks ---------------------------------------------------------------------


def libcosim_times(steps: int = STEPS) -> np.ndarray:
    """t_k as libcosim passes it to fmi2DoStep: integer nanoseconds converted to seconds,
    k NS / 1e9 (std::chrono::duration<double>); its h_k is t_{k+1} - t_k."""
    return np.array([k * NS / 1e9 for k in range(steps + 1)])


def running_sum_times(steps: int = STEPS, h: float = H) -> np.ndarray:
    """t_k as fmpy.ssp passes it: time += step_size from 0.0."""
    times, t = [], 0.0
    for _ in range(steps + 1):
        times.append(t)
        t += h
    return np.array(times)


# --- quadcosim's master and its replicas -----------------------------------------------------


class ReplicaMaster(Master):
    """quadcosim's Jacobi master with one or both of another engine's conventions.

    `zero_start`: every connected input is 0.0 during the first step instead of the connected
    output after initialization (fmpy.ssp initializes every connector to 0.0). `times`: the
    t_k passed to fmi2DoStep, with h_k = times[k + 1] - times[k] when `step_from_times`
    (libcosim) or the nominal h (fmpy.ssp adds h to a running sum and passes h itself).
    Everything else is the master under test, unchanged.
    """

    def __init__(self, system: System, *, zero_start: bool = False,
                 times: np.ndarray | None = None, step_from_times: bool = False) -> None:
        super().__init__(system, "jacobi", system.experiment.step,
                         record=[f"plant.{n}" for n in STATE])
        self.zero_start, self.times, self.step_from_times = zero_start, times, step_from_times

    def _compile(self, instances) -> None:
        super()._compile(instances)
        self.first_step = True
        if self.zero_start:
            getters = {id(f) for inst in instances.values() for f in inst.raw["get"].values()}
            self.ops = [(self._zero_first(op[0]), *op[1:]) if id(op[0]) in getters else op
                        for op in self.ops]
        self.steppers = [(self._clocked(f), c, name) for f, c, name in self.steppers]

    def _zero_first(self, get):
        """A transfer that writes zeros instead of reading the source until the first step."""

        def transfer(c, refs, n, values):
            if self.first_step:
                ctypes.memset(values, 0, n.value * ctypes.sizeof(values._type_))
                return 0
            return get(c, refs, n, values)

        transfer.__name__ = get.__name__
        return transfer

    def _clocked(self, do_step):
        x, times = self.system.experiment, self.times

        def step(c, t, h, flag):  # t, h: ctypes.c_double, as the master passes them
            self.first_step = False
            if times is not None:
                k = round((t.value - x.start) / x.step)
                t = ctypes.c_double(times[k])
                if self.step_from_times:
                    h = ctypes.c_double(times[k + 1] - times[k])
            return do_step(c, t, h, flag)

        step.__name__ = "fmi2DoStep"
        return step


def _states(recorder: MemoryRecorder) -> np.ndarray:
    data = recorder.data
    return np.column_stack([data[f"plant.{n}"] for n in STATE])[1:]  # after steps 1 .. N


def run_master(system: System, algorithm: str) -> np.ndarray:
    recorder = MemoryRecorder()
    result = Master(system, algorithm, system.experiment.step,
                    record=[f"plant.{n}" for n in STATE]).run([recorder])
    assert result.ok, result.message
    return _states(recorder)


def run_replica(system: System, **conventions) -> np.ndarray:
    recorder = MemoryRecorder()
    result = ReplicaMaster(system, **conventions).run([recorder])
    assert result.ok, result.message
    return _states(recorder)


# --- the other engines -----------------------------------------------------------------------


def run_libcosim(ssp: Path) -> np.ndarray:
    """The SSP in libcosim, its step read from the OSP annotation write_ssp puts in the SSD."""
    from libcosimpy import _internal
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    try:
        execution = CosimExecution.from_ssp_file(str(ssp))
    except AssertionError:
        raise RuntimeError(f"libcosim refused {ssp}: {_internal.get_last_error_message()}") \
            from None
    observer = CosimObserver.create_time_series(buffer_size=STEPS + 1)
    execution.add_observer(observer)
    plant = execution.slave_index_from_instance_name("plant")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}
    for name in STATE:
        observer.start_time_series(plant, refs[name], CosimVariableType.REAL)
    assert execution.simulate_until(STEPS * NS), _internal.get_last_error_message()
    assert execution.status().current_time == STEPS * NS
    columns = []
    for name in STATE:
        # From step 1: libcosimpy trims as many samples off the end as it finds step numbers
        # equal to 0, so a read that includes step 0 loses the last sample.
        times, steps, values = observer.time_series_real_samples(plant, refs[name], 1, STEPS)
        assert list(steps) == list(range(1, STEPS + 1)), "libcosim skipped or repeated a step"
        assert list(times) == [k * NS for k in range(1, STEPS + 1)]
        columns.append(values)
    del execution
    return np.column_stack(columns)


def fmpy_parameter_set(ssp: Path):
    """The SSD's parameter bindings as the parameter_set simulate_ssp takes (it applies no
    binding itself): fmpy's own reading of the file, names `component.variable`."""
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

    ssd = read_ssd(str(ssp))
    parameters = [Parameter(name=f"{component.name}.{p.name}", type=p.type, value=p.value)
                  for component in ssd.system.elements
                  for binding in component.parameterBindings
                  for parameter_set in binding.parameterValues
                  for p in parameter_set.parameters]
    return ParameterSet(parameters=parameters)


def run_fmpy_ssp(ssp: Path) -> np.ndarray:
    from fmpy.ssp.simulation import simulate_ssp

    result = simulate_ssp(str(ssp), stop_time=STOP, step_size=H,
                          parameter_set=fmpy_parameter_set(ssp))
    # Rows are labelled with the running sum that starts each step (the last one < STOP).
    assert len(result) == STEPS
    assert np.array_equal(result["time"], running_sum_times()[:STEPS])
    return np.column_stack([result[f"plant.{n}"] for n in STATE])


# --- running them all ------------------------------------------------------------------------


@dataclass(frozen=True)
class Run:
    engine: str
    controller: str
    fmu_dir: str
    ssp: str


def run(job: Run) -> np.ndarray:
    """One engine on one closed loop: the plant states at t_1 .. t_N."""
    if job.engine == "libcosim":
        return run_libcosim(Path(job.ssp))
    if job.engine == "fmpy.ssp":
        return run_fmpy_ssp(Path(job.ssp))
    system = paper_loop(Path(job.fmu_dir), job.controller)
    if job.engine in ("jacobi", "gauss-seidel"):
        return run_master(system, job.engine)
    short = system.with_experiment(stop=REPLICA_STOP)
    if job.engine == "libcosim-clock":
        return run_replica(short, times=libcosim_times(REPLICA_STEPS), step_from_times=True)
    if job.engine == "fmpy-conventions":
        return run_replica(short, zero_start=True, times=running_sum_times(REPLICA_STEPS))
    if job.engine == "zero-start":
        return run_replica(system, zero_start=True)
    raise ValueError(f"unknown engine {job.engine!r}; known: {', '.join(ENGINES)}")


def _worker_setup(temp: str) -> None:
    """Temporary files of fmpy (unzipped FMUs), libcosim (its extracted SSP) and our master
    into `temp`: both take the folder from TMPDIR, Python's tempfile caches it."""
    os.environ["TMPDIR"] = temp
    tempfile.tempdir = temp


def run_all(fmu_dir: Path, folder: Path, workers: int | None = None,
            controllers=CONTROLLERS, engines=ORDER) -> dict[tuple[str, str], np.ndarray]:
    """(controller, engine) -> states, for every pair, on `workers` processes (default: the
    number of cores, at most 2). The SSPs and every temporary file go under `folder`."""
    folder = Path(folder)
    temp = folder / "tmp"
    temp.mkdir(parents=True, exist_ok=True)
    ssps = {c: export(fmu_dir, c, folder) for c in controllers}
    jobs = [Run(e, c, str(fmu_dir), str(ssps[c])) for e in engines for c in controllers]
    workers = workers or min(2, os.cpu_count() or 1)
    context = multiprocessing.get_context("spawn")  # a clean interpreter per worker
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_setup,
                             initargs=(str(temp),)) as pool:
        futures = {(j.controller, j.engine): pool.submit(run, j) for j in jobs}
        return {key: future.result(timeout=600) for key, future in futures.items()}


def group_max(a: np.ndarray, b: np.ndarray, rows: slice = slice(None)) -> dict[str, float]:
    """Max |a - b| per state group, over the given rows of the instants both runs cover."""
    n = min(len(a), len(b))
    diff = np.abs(a[:n][rows] - b[:n][rows])
    return {group: float(diff[:, [STATE.index(n) for n in names]].max())
            for group, names in GROUPS.items()}


def window(t0: float, t1: float) -> slice:
    """The rows of the instants t_k with t0 < t_k <= t1."""
    return slice(round(t0 / H), round(t1 / H))
