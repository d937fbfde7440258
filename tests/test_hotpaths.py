"""The generated hot paths: the compiler, and every generated function as `dump` writes it out,
checked by ruff and run against the plain-Python and numpy references of the other tests."""

import ctypes
import importlib.util
import inspect
import linecache
import shutil
import subprocess
import sys
import traceback
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from quadcosim.controllers.design_model import DesignModel, attitude
from quadcosim.controllers.idapbc import IdaPbc, IdaPbcParameters
from quadcosim.hotpaths import GENERATED, compiled_function
from quadcosim.hotpaths.__main__ import main
from quadcosim.orchestrator.engine.master import compiled_stepping_loop
from quadcosim.plant.dynamics import QuadrotorDynamics
from tests.controllers.paper_matrices import (
    TILT,
    Ixx,
    Iyy,
    Izz,
    b,
    g,
    k_tau,
    l,
    m,
    paper_input_matrix,
)
from tests.controllers.test_idapbc import DISTINCT_GAINS, REF, STATE, expected_parts
from tests.controllers.test_idapbc import grad_q_hamiltonian as reference_grad_q_hamiltonian
from tests.plant import euler_lagrange
from tests.plant.test_dynamics import ZERO3, random_case, textbook_rk4

SOURCE = "def scaled(x):\n    a, b = x\n    return gain * a + b\n"
MODEL = DesignModel(m, l, b, k_tau, g, Ixx, Iyy, Izz, TILT)
ATTITUDES = [(0.0, 0.0, 0.0), (0.3, -0.5, 2.0), (-1.2, 1.3, -3.0), (0.1, 1.5, -0.4)]


# --- the compiler -----------------------------------------------------------------------------

def test_a_compiled_function_reads_the_namespace_it_was_given():
    scaled = compiled_function("scaled", SOURCE, "tests.example", {"gain": 3.0})
    assert scaled((2.0, 1.0)) == 7.0
    assert scaled.__module__ == "tests.example"


def test_a_traceback_through_a_compiled_function_shows_its_line():
    scaled = compiled_function("scaled", SOURCE, "tests.example", {"gain": 3.0})
    with pytest.raises(ValueError) as caught:
        scaled((1.0, 2.0, 3.0))
    last = traceback.extract_tb(caught.value.__traceback__)[-1]
    assert (last.filename, last.lineno, last.line) == ("<tests.example.scaled>", 2, "a, b = x")


def test_variants_of_one_function_keep_their_own_lines():
    first = compiled_function("scaled", SOURCE, "tests.example", {"gain": 3.0}, variant="a")
    other = SOURCE.replace("a, b = x", "b, a = x")
    second = compiled_function("scaled", other, "tests.example", {"gain": 3.0}, variant="b")
    lines = []
    for function in (first, second):
        with pytest.raises(ValueError) as caught:
            function((1.0, 2.0, 3.0))
        lines.append(traceback.extract_tb(caught.value.__traceback__)[-1].line)
    assert lines == ["a, b = x", "b, a = x"]


def test_the_compiler_files_each_text_with_where_its_globals_come_from():
    compiled_function("scaled", SOURCE, "tests.example", {"gain": 3.0, "floor": np.floor},
                      variant="filed")
    filed = GENERATED["<tests.example.scaled[filed]>"]
    assert (filed.module, filed.name, filed.variant, filed.source) == (
        "tests.example", "scaled", "filed", SOURCE)
    assert filed.globals == {"gain": None, "floor": "numpy:floor"}


# --- the dump -------------------------------------------------------------------------------

PLANT, DESIGN, LAW = "plant_dynamics__", "controllers_design_model__", "controllers_idapbc__"
LOOP = "orchestrator_engine_master__take_steps__"
EXPECTED = {PLANT + "stage_accelerations", PLANT + "rk4_step", PLANT + "rk4_step_lagged",
            DESIGN + "transpose_times", DESIGN + "pseudo_inverse_times",
            DESIGN + "grad_q_hamiltonian", *(f"{LAW}command__damping_{d}" for d in (0, 1, 2)),
            LOOP + "0_transfers_0_components", LOOP + "4_transfers_2_components"}


@pytest.fixture(scope="module")
def dumped(tmp_path_factory) -> dict[str, Path]:
    """`python -m quadcosim.hotpaths dump DIR` in a fresh interpreter: its files by stem."""
    directory = tmp_path_factory.mktemp("hotpaths") / "dumped"
    done = subprocess.run([sys.executable, "-m", "quadcosim.hotpaths", "dump", str(directory)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout == f"{len(EXPECTED)} generated functions written to {directory}\n"
    return {path.stem: path for path in directory.iterdir()}


def load(path: Path):
    """A dumped file imported as a module of its own."""
    spec = importlib.util.spec_from_file_location(f"dumped_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_generated_function_is_dumped_and_checked_below(dumped):
    assert set(dumped) == EXPECTED
    assert {name for name in EXPECTED if name.startswith(LOOP)} | set(CHECKS) == EXPECTED


def ruff() -> str:
    """The ruff of this environment (the dev extras), next to the interpreter or on PATH."""
    beside = Path(sys.executable).with_name("ruff")
    found = str(beside) if beside.exists() else shutil.which("ruff")
    assert found, "ruff is not installed: install the dev extras (make venv)"
    return found


def test_each_dumped_source_passes_ruff(dumped):
    paths = sorted(str(p) for p in dumped.values())
    done = subprocess.run([ruff(), "check", "--isolated", "--no-cache", "--select", "F,E9",
                           "--output-format", "concise", *paths],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.parametrize("live", [
    QuadrotorDynamics.rk4_step, DesignModel.pseudo_inverse_times,
    IdaPbc(replace(IdaPbcParameters(), damping=2)).command, compiled_stepping_loop(4, 2)],
    ids=["rk4_step", "pseudo_inverse_times", "command[damping=2]", "take_steps"])
def test_a_dumped_file_holds_the_text_that_runs(dumped, live):
    stem = {"rk4_step": PLANT + "rk4_step", "pseudo_inverse_times": DESIGN +
            "pseudo_inverse_times", "command": LAW + "command__damping_2",
            "take_steps": LOOP + "4_transfers_2_components"}[live.__name__]
    code = live.__code__
    running = "".join(linecache.getlines(code.co_filename))
    assert running and running in dumped[stem].read_text()
    assert inspect.getsource(live) in running


# --- each dumped function against its reference ------------------------------------------------
# Bit for bit against the function that runs (same text, same numbers), and within the
# tolerances of tests/plant/test_dynamics.py, tests/controllers/test_design_model.py and
# tests/controllers/test_idapbc.py against their independent references.

def check_rk4_step(module) -> None:
    rng = np.random.default_rng(7)
    worst = 0.0
    for trial in range(24):
        _, dynamics, state, omega2 = random_case(rng, trial)
        force = tuple(rng.uniform(-20.0, 20.0, 3)) if trial % 3 else ZERO3
        noise = tuple(rng.normal(0.0, 0.5, 6))
        wrench = dynamics.body_wrench(*omega2)
        h = float(rng.choice([1e-3, 1e-2]))
        args = (list(state), dynamics.load(wrench), force, noise, h)
        ours = module.rk4_step(dynamics, *args)
        assert ours == dynamics.rk4_step(*args)
        reference = textbook_rk4(dynamics, state, wrench, force, noise, h)
        worst = max(worst, np.max(np.abs(ours - reference) / np.maximum(1.0, np.abs(reference))))
    assert worst < 1e-13


def textbook_lagged_rk4(dynamics, s, rotors, command, tau, force, noise, h):
    """Classical RK4 on the 16-state ODE of the plant with its rotors lagging `command`."""
    def f(x):
        wrench = dynamics.body_wrench(*x[12:])
        return np.concatenate([x[6:12], dynamics.accelerations(list(x[:12]), wrench, force, noise),
                               (np.asarray(command) - x[12:]) / tau])
    x = np.concatenate([s, rotors])
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return (x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4))[:12]


def check_rk4_step_lagged(module) -> None:
    rng = np.random.default_rng(8)
    worst = 0.0
    for trial in range(24):
        _, dynamics, state, command = random_case(rng, trial)
        rotors, tau = rng.uniform(0.0, 2.5e6, 4), float(rng.uniform(0.02, 0.1))
        force = tuple(rng.uniform(-20.0, 20.0, 3)) if trial % 3 else ZERO3
        noise = tuple(rng.normal(0.0, 0.5, 6))
        h = float(rng.choice([1e-3, 1e-2]))
        # The rotors' stage values, as the plant computes them: RK4 on w' = (c - w) / tau.
        k1 = (command - rotors) / tau
        k2 = (command - (rotors + 0.5 * h * k1)) / tau
        k3 = (command - (rotors + 0.5 * h * k2)) / tau
        stages = (rotors, rotors + 0.5 * h * k1, rotors + 0.5 * h * k2, rotors + h * k3)
        loads = tuple(dynamics.rotor_load(*map(float, w)) for w in stages)
        args = (list(state), loads, force, noise, h)
        ours = module.rk4_step_lagged(dynamics, *args)
        assert ours == dynamics.rk4_step_lagged(*args)
        same = (list(state), (loads[0],) * 4, force, noise, h)
        assert module.rk4_step_lagged(dynamics, *same) == dynamics.rk4_step(
            list(state), loads[0], force, noise, h)
        reference = textbook_lagged_rk4(dynamics, state, rotors, command, tau, force, noise, h)
        worst = max(worst, np.max(np.abs(ours - reference) / np.maximum(1.0, np.abs(reference))))
    assert worst < 1e-13


def check_stage_accelerations(module) -> None:
    rng = np.random.default_rng(2024)
    worst = 0.0
    for trial in range(24):
        p, dynamics, state, omega2 = random_case(rng, trial)
        force = tuple(rng.uniform(-20.0, 20.0, 3))
        args = (*state[3:6], *state[9:12], dynamics.rotor_load(*omega2), force, (0.0,) * 3)
        ours = module.stage_accelerations(dynamics, *args)
        assert ours == dynamics.stage_accelerations(*args)
        with_gravity = np.array(ours) - np.array([0.0, 0.0, p.g, 0.0, 0.0, 0.0])
        reference = euler_lagrange.accelerations(p, state, omega2, force)
        worst = max(worst, np.max(np.abs(with_gravity - reference)
                                  / np.maximum(1.0, np.abs(reference))))
    assert worst < 1e-10


def check_transpose_times(module) -> None:
    rng = np.random.default_rng(3)
    for angles in ATTITUDES:
        v = tuple(map(float, rng.normal(size=6)))
        ours = module.transpose_times(MODEL, attitude(*angles), v)
        assert ours == MODEL.transpose_times(attitude(*angles), v)
        np.testing.assert_allclose(ours, paper_input_matrix(*angles).T @ v, rtol=1e-13,
                                   atol=1e-20)


def check_pseudo_inverse_times(module) -> None:
    rng = np.random.default_rng(3)
    for angles in ATTITUDES:
        v = tuple(map(float, rng.normal(size=6) * np.array([10, 10, 30, 0.1, 0.1, 0.1])))
        ours = module.pseudo_inverse_times(MODEL, attitude(*angles), v)
        assert ours == MODEL.pseudo_inverse_times(attitude(*angles), v)
        expected = np.linalg.pinv(paper_input_matrix(*angles)) @ v
        np.testing.assert_allclose(ours, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def check_grad_q_hamiltonian(module) -> None:
    rng = np.random.default_rng(3)
    for angles in ATTITUDES:
        q, q_dot = np.array([0.4, -0.3, 1.7, *angles]), rng.normal(size=6)
        ours = module.grad_q_hamiltonian(MODEL, attitude(*angles), *map(float, q_dot[3:]))
        assert ours == MODEL.grad_q_hamiltonian(attitude(*angles), *map(float, q_dot[3:]))
        np.testing.assert_allclose(ours, reference_grad_q_hamiltonian(q, q_dot), rtol=1e-10,
                                   atol=1e-12)


def command_check(damping: int):
    def check(module) -> None:
        for changes in ({}, DISTINCT_GAINS):
            p = replace(IdaPbcParameters(), damping=damping, **changes)
            dumped_law, live_law = IdaPbc(p), IdaPbc(p)
            command = module.command(dumped_law, STATE, REF)
            assert command == live_law.command(STATE, REF)
            assert (dumped_law.u_me, dumped_law.u_aa, dumped_law.H_d) == (
                live_law.u_me, live_law.u_aa, live_law.H_d)
            u_me, u_aa, h_d = expected_parts(dumped_law, p, STATE, REF)
            np.testing.assert_allclose(dumped_law.u_me, u_me, rtol=1e-9)
            np.testing.assert_allclose(dumped_law.u_aa, u_aa, rtol=1e-12)
            assert dumped_law.H_d == pytest.approx(h_d, rel=1e-12)
    return check


CHECKS = {PLANT + "rk4_step": check_rk4_step,
          PLANT + "rk4_step_lagged": check_rk4_step_lagged,
          PLANT + "stage_accelerations": check_stage_accelerations,
          DESIGN + "transpose_times": check_transpose_times,
          DESIGN + "pseudo_inverse_times": check_pseudo_inverse_times,
          DESIGN + "grad_q_hamiltonian": check_grad_q_hamiltonian,
          **{f"{LAW}command__damping_{d}": command_check(d) for d in (0, 1, 2)}}


@pytest.mark.parametrize("stem", sorted(CHECKS))
def test_each_dumped_function_computes_what_its_reference_does(dumped, stem):
    CHECKS[stem](load(dumped[stem]))


# --- the master's stepping loop against the plain loop it writes out --------------------------

class Refused(Exception):
    """What the stub master's _fail raises, as FmuInstance.fail raises FmuCallError."""


class StubMaster:
    """What take_steps uses of the master, logging every call."""

    def __init__(self, log: list, stop_at: float | None = None) -> None:
        self.log, self.stop_at, self.completed, self.t = log, stop_at, 0, None

    @property
    def stop_requested(self) -> bool:
        return self.stop_at is not None and self.t is not None and self.t >= self.stop_at

    def _record(self, t, observers) -> None:
        self.log.append(("record", t, tuple(observers)))

    def _fail(self, name, function, status, t) -> None:
        self.log.append(("fail", name, function, status, t))
        raise Refused


def stub_terms(log: list, master: StubMaster, transfers: int, components: int,
               refuse: tuple[str, int] | None = None) -> tuple:
    """Transfers and doSteps that log their arguments; `refuse`: (name, k), the call of
    transfer or doStep `name` at step k answers 3 (Error)."""
    calls: dict[str, int] = {}

    def answer(name: str) -> int:
        calls[name] = calls.get(name, -1) + 1
        return 3 if refuse == (name, calls[name]) else 0

    def transfer(i):
        def fmi2_get_real(c, refs, n, values):
            log.append(("transfer", i, c, refs, n, values))
            return answer(f"t{i}")
        return fmi2_get_real

    def do_step(i):
        def step(c, now, h, flag):
            master.t = now.value + h.value  # what the stub's stop_requested looks at
            log.append(("doStep", i, c, now.value, h.value, flag.value))
            return answer(f"s{i}")
        return step

    ops = [(transfer(i), f"c{i}", f"refs{i}", i, f"values{i}", f"t{i}") for i in range(transfers)]
    steppers = [(do_step(i), f"s{i}", f"s{i}") for i in range(components)]
    return (*(x for op in ops for x in op), *(x for s in steppers for x in s)), ops, steppers


def plain_steps(master, observers, steps, start, h, every, poll, ops, steppers) -> None:
    """The stepping loop as plain Python, as the master's docstring describes it."""
    for k in range(steps):
        t = start + k * h
        for f, c, refs, n, values, name in ops:
            status = f(c, refs, n, values)
            if status > 1:
                master._fail(name, f.__name__, status, t)
        if k % poll == 0:
            if master.stop_requested:
                master._record(t, observers)
                raise KeyboardInterrupt
            if k % every == 0:
                master._record(t, observers)
        for do_step, s, name in steppers:
            status = do_step(s, ctypes.c_double(t), ctypes.c_double(h), ctypes.c_int(1))
            if status > 1:
                master._fail(name, "fmi2DoStep", status, t)
        master.completed = k + 1


# (transfers, components), what happens, then how the loop ends: 20 steps of 1 ms, a row every
# 5 steps (k = 0, 5, 10, 15; the last row at 20 steps is _simulate's).
LOOP_CASES = {
    "empty": ((0, 0), {}, ("completed", 20, 4)),
    "completed": ((4, 2), {}, ("completed", 20, 4)),
    "stopped": ((4, 2), {"stop_at": 0.012}, ("KeyboardInterrupt", 15, 4)),
    "transfer refused": ((4, 2), {"refuse": ("t2", 7)}, ("Refused", 7, 2)),
    "doStep refused": ((4, 2), {"refuse": ("s1", 4)}, ("Refused", 4, 1)),
}


@pytest.mark.parametrize("case", LOOP_CASES)
def test_the_dumped_stepping_loop_runs_as_the_plain_loop(dumped, case):
    (transfers, components), event, expected = LOOP_CASES[case]
    take_steps = load(dumped[f"{LOOP}{transfers}_transfers_{components}_components"]).take_steps
    outcomes = []
    for loop in ("dumped", "plain"):
        log: list = []
        master = StubMaster(log, event.get("stop_at"))
        terms, ops, steppers = stub_terms(log, master, transfers, components, event.get("refuse"))
        settings = (master, ("observer",), 20, 0.0, 1e-3, 5, 5)
        try:
            if loop == "dumped":
                take_steps(*settings, terms)
            else:
                plain_steps(*settings, ops, steppers)
            ending = "completed"
        except (KeyboardInterrupt, Refused) as error:
            ending = type(error).__name__
        outcomes.append((ending, master.completed, log))
    assert outcomes[0] == outcomes[1]
    ending, completed, log = outcomes[0]
    assert (ending, completed, sum(entry[0] == "record" for entry in log)) == expected
    assert sum(entry[0] == "doStep" for entry in log) == components * (
        completed + (ending == "Refused" and event["refuse"][0].startswith("s")))


def test_a_directory_that_cannot_be_made_is_refused_by_name(tmp_path, capsys):
    blocker = tmp_path / "a file"
    blocker.write_text("")
    assert main(["dump", str(blocker / "hotpaths")]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"error: cannot write the hot paths into {blocker / 'hotpaths'}: ")
    assert "Traceback" not in error
