"""Per-block costs (section 2, sections/per_block.py): each block called in-process, and the same
block as its FMU through raw FMI calls, on inputs replayed from the paper closed loop (so every
call sees realistic values and the plant follows the same trajectory every repetition).

Through FMI a block costs, per co-simulation step, the calls the master makes for it:
  plant:      set 7 inputs, doStep (the RK4 step), get 12 outputs (refreshes E lazily)
  controller: set 24 inputs, get 4 outputs (the control law runs here), doStep (input check)
  reference:  doStep, get 12 outputs (the path is evaluated here)
  pulses:     doStep, get 3 outputs
Each call is timed by running the loop with and without it (perf_counter around the loop); the
calls go through a PyDLL handle with ready ctypes arguments, as quadcosim's master makes them.
"""

import ctypes
import time
from dataclasses import dataclass, replace

from quadcosim.benchmarks.loops import (
    in_process_blocks,
    open_slave,
    raw_library,
    release_library,
    value_references,
)
from quadcosim.controllers.signals import CONTROLLER_INPUTS, REFERENCE_SIGNALS
from quadcosim.orchestrator.engine.fmu import FmuPool
from quadcosim.orchestrator.engine.interface import read_interface
from quadcosim.plant.signals import DISTURBANCE_FORCES, ROTOR_COMMANDS, STATE
from quadcosim.plant.vehicle import Quadrotor

PLANT_STEP = "plant.step (saturation, noise, RK4 1 substep)"
QUIET_PLANT_STEP = "plant.step, noise off (saturation, RK4 1 substep)"
SPEED_PROBE = "speed probe: 1000 float updates, no model (the machine's pace)"


def speed_probe(k0: int, k1: int) -> None:
    """A fixed pure-Python float loop timed beside the blocks: on a shared VM whose speed moves
    within minutes (docs/performance.md), it tells at what pace the absolute figures were
    taken."""
    for _ in range(k0, k1):
        x = 0.1
        for _ in range(1000):
            x = x * 1.0000001 + 0.5 - x * 0.3


@dataclass
class Trace:
    """Inputs of every block over the first `steps` steps of the in-process closed loop."""

    h: float
    times: list[float]  # block time at each step (what the reference and pulses see)
    states: list[list[float]]  # plant state fed to the controller
    refs: list[tuple]  # reference fed to the controller
    forces: list[tuple]  # pulses fed to the plant
    commands: list[tuple]  # controller output fed to the plant
    final: list[float] | None = None  # plant state after the last step


def record_trace(scenario, controller: str, steps: int) -> Trace:
    x = scenario.experiment
    vehicle, law, reference, pulses = in_process_blocks(scenario, controller)
    trace = Trace(x.step, [], [], [], [], [])
    block_time = x.start
    for k in range(steps):
        state, ref, force = list(vehicle.state), reference.at(block_time), pulses.force(block_time)
        command = law.command(state, ref)
        for seq, value in zip((trace.times, trace.states, trace.refs, trace.forces,
                               trace.commands), (block_time, state, ref, force, command)):
            seq.append(value)
        vehicle.step(command, force, x.step)
        block_time = x.start + k * x.step + x.step
    trace.final = list(vehicle.state)
    return trace


CHUNK = 50  # steps per timed slice; the variants of a block alternate slice by slice
N4, N7, N12, N24 = (ctypes.c_size_t(n) for n in (4, 7, 12, 24))  # value counts of the calls


def _interleaved(variants: dict, n: int) -> dict[str, float]:
    """us per step of each variant; variants[name](k0, k1) runs steps k0..k1-1. The variants
    take turns slice by slice, so a burst of load from elsewhere hits them all alike."""
    spent = dict.fromkeys(variants, 0.0)
    clock = time.perf_counter
    for k0 in range(0, n, CHUNK):
        k1 = min(n, k0 + CHUNK)
        for name, run in variants.items():
            t0 = clock()
            run(k0, k1)
            spent[name] += clock() - t0
    return {name: t / n * 1e6 for name, t in spent.items()}


# --- in-process ---------------------------------------------------------------------------------


def in_process_costs(scenario, trace: Trace, law_trace: dict[str, Trace]) -> dict[str, float]:
    """One repetition: us per call of each block method (interleaved slice by slice)."""
    n, h = len(trace.times), trace.h
    vehicle, _, reference, pulses = in_process_blocks(scenario, "idapbc")
    quiet = Quadrotor(replace(vehicle.p, noise_std_lin=0.0, noise_std_ang=0.0))
    dyn = vehicle.dynamics  # constants only: sharing it leaves the vehicle's run untouched
    load = dyn.rotor_load(*trace.commands[0])
    noise = (0.0,) * 6
    commands, forces, states, times = trace.commands, trace.forces, trace.states, trace.times

    def plant_step(k0, k1):
        step = vehicle.step
        for k in range(k0, k1):
            step(commands[k], forces[k], h)

    def quiet_step(k0, k1):
        step = quiet.step
        for k in range(k0, k1):
            step(commands[k], forces[k], h)

    def rk4_only(k0, k1):
        rk4 = dyn.rk4_step
        for k in range(k0, k1):
            rk4(states[k], load, forces[k], noise, h)

    def energy(k0, k1):
        e = dyn.energy
        for k in range(k0, k1):
            e(states[k])

    variants = {PLANT_STEP: plant_step, QUIET_PLANT_STEP: quiet_step,
                "plant RK4 step alone (dynamics.rk4_step)": rk4_only,
                "plant energy()": energy}
    for name, tr in law_trace.items():
        law = in_process_blocks(scenario, name)[1]

        def command(k0, k1, c=law.command, s=tr.states, r=tr.refs):
            for k in range(k0, k1):
                c(s[k], r[k])

        variants[f"{name}.command"] = command

    def ref_at(k0, k1):
        at = reference.at
        for k in range(k0, k1):
            at(times[k])

    def pulse_force(k0, k1):
        force = pulses.force
        for k in range(k0, k1):
            force(times[k])

    variants["reference.at"] = ref_at
    variants["pulses.force"] = pulse_force
    variants[SPEED_PROBE] = speed_probe
    out = _interleaved(variants, n)
    drift = max(abs(a - b) for a, b in zip(vehicle.state, trace.final))
    if drift > 1e-9:
        raise RuntimeError(f"the in-process plant left the traced trajectory (by {drift:.3g})")
    return out


# --- through FMI --------------------------------------------------------------------------------


def _arrays(rows, width: int) -> list:
    """One preallocated ctypes array per step (no Python-to-C conversion inside the timing)."""
    return [(ctypes.c_double * width)(*row) for row in rows]


class _Block:
    """One FMU instance initialized with its component's parameters, raw functions at hand."""

    def __init__(self, component, pool: FmuPool, start: float) -> None:
        self.slave = open_slave(component, pool, start)
        self.slave.exitInitializationMode()
        self.face = read_interface(component.fmu)
        self.library = dll = raw_library(self.slave)
        self.c = ctypes.c_void_p(self.slave.component)
        self.get, self.set, self.step = dll.fmi2GetReal, dll.fmi2SetReal, dll.fmi2DoStep

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()
        release_library(self.library, self.slave)


def fmi_costs(system, trace: Trace, law_trace: dict[str, Trace], systems: dict) -> dict:
    """One repetition: us per FMI call for every block, each call's cost the difference of two
    loops that differ by that call alone; fresh instances each repetition (every plant instance
    starts from the traced initial state and follows the trace)."""
    comps = {c.name: c for c in system.components}
    start = system.experiment.start
    pool = FmuPool()
    blocks = []

    def block(component) -> _Block:
        blocks.append(_Block(component, pool, start))
        return blocks[-1]

    try:
        out = {"plant": _plant_calls(block, comps["plant"], trace, start)}
        for name, tr in law_trace.items():
            controller = next(c for c in systems[name].components if c.name == "controller")
            out[name] = _controller_calls(block(controller), tr, start)
        for name, label, names in (("reference", "reference", REFERENCE_SIGNALS),
                                   ("disturbance", "pulses", tuple(f"F_{a}" for a in "xyz"))):
            out[label] = _source_calls(block(comps[name]), names, trace, start)
    finally:
        for b in blocks:
            b.free()
        pool.close()
    return out


def _plant_calls(block, component, trace: Trace, start: float) -> dict[str, float]:
    """set 7, doStep, get 12; one instance per variant, all following the trace."""
    h, H, ONE = trace.h, ctypes.c_double(trace.h), ctypes.c_int(1)  # as the master passes
    plant_in = _arrays([list(c) + list(f) for c, f in zip(trace.commands, trace.forces)], 7)
    variants, buffers = {}, []
    for variant in ("set", "set+doStep", "set+doStep+get"):
        plant = block(component)
        vr_in = value_references(plant.face, ROTOR_COMMANDS + DISTURBANCE_FORCES)
        vr_out = value_references(plant.face, STATE)
        buf = (ctypes.c_double * 12)()
        buffers.append(buf)
        c, fset, fstep, fget = plant.c, plant.set, plant.step, plant.get
        if variant == "set":
            def run(k0, k1, c=c, fset=fset, vr_in=vr_in):
                for k in range(k0, k1):
                    fset(c, vr_in, N7, plant_in[k])
        elif variant == "set+doStep":
            def run(k0, k1, c=c, fset=fset, fstep=fstep, vr_in=vr_in):
                for k in range(k0, k1):
                    fset(c, vr_in, N7, plant_in[k])
                    fstep(c, ctypes.c_double(start + k * h), H, ONE)
        else:
            def run(k0, k1, c=c, fset=fset, fstep=fstep, fget=fget, vr_in=vr_in,
                    vr_out=vr_out, buf=buf):
                for k in range(k0, k1):
                    fset(c, vr_in, N7, plant_in[k])
                    fstep(c, ctypes.c_double(start + k * h), H, ONE)
                    fget(c, vr_out, N12, buf)
        variants[variant] = run
    measured = _interleaved(variants, len(trace.times))
    drift = max(abs(a - b) for a, b in zip(buffers[-1], trace.final))
    if drift > 1e-9:
        raise RuntimeError(f"the plant FMU left the traced trajectory (by {drift:.3g})")
    return {"set(7)": measured["set"],
            "doStep": measured["set+doStep"] - measured["set"],
            "get(12)": measured["set+doStep+get"] - measured["set+doStep"],
            "per step": measured["set+doStep+get"]}


def _controller_calls(ctrl: _Block, tr: Trace, start: float) -> dict[str, float]:
    """set 24, get 4 (runs the law), doStep; memoryless, one instance."""
    h, H, ONE = tr.h, ctypes.c_double(tr.h), ctypes.c_int(1)
    ins = _arrays([list(s) + list(r) for s, r in zip(tr.states, tr.refs)], 24)
    vr_in = value_references(ctrl.face, CONTROLLER_INPUTS)
    vr_out = value_references(ctrl.face, ROTOR_COMMANDS)
    cmd = (ctypes.c_double * 4)()
    c, fset, fget, fstep = ctrl.c, ctrl.set, ctrl.get, ctrl.step

    # Defaults, not closure cells: the loops read locals, as the plant's do.
    def only_set(k0, k1, c=c, fset=fset, ins=ins, vr_in=vr_in):
        for k in range(k0, k1):
            fset(c, vr_in, N24, ins[k])

    def set_get(k0, k1, c=c, fset=fset, fget=fget, ins=ins, vr_in=vr_in, vr_out=vr_out,
                cmd=cmd):
        for k in range(k0, k1):
            fset(c, vr_in, N24, ins[k])
            fget(c, vr_out, N4, cmd)

    def set_get_step(k0, k1, c=c, fset=fset, fget=fget, fstep=fstep, ins=ins, vr_in=vr_in,
                     vr_out=vr_out, cmd=cmd):
        for k in range(k0, k1):
            fset(c, vr_in, N24, ins[k])
            fget(c, vr_out, N4, cmd)
            fstep(c, ctypes.c_double(start + k * h), H, ONE)

    measured = _interleaved({"set": only_set, "set+get": set_get,
                             "set+get+doStep": set_get_step}, len(tr.times))
    return {"set(24)": measured["set"],
            "get(4) (runs the law)": measured["set+get"] - measured["set"],
            "doStep": measured["set+get+doStep"] - measured["set+get"],
            "per step": measured["set+get+doStep"]}


def _source_calls(src: _Block, names: tuple[str, ...], trace: Trace, start: float
                  ) -> dict[str, float]:
    """Reference or pulses: doStep, get (evaluates the block at the FMU's time)."""
    h, H, ONE = trace.h, ctypes.c_double(trace.h), ctypes.c_int(1)
    width = len(names)
    vr = value_references(src.face, names)
    buf, size = (ctypes.c_double * width)(), ctypes.c_size_t(width)
    c, fstep, fget = src.c, src.step, src.get

    def step_only(k0, k1, c=c, fstep=fstep):
        for k in range(k0, k1):
            fstep(c, ctypes.c_double(start + k * h), H, ONE)

    def step_get(k0, k1, c=c, fstep=fstep, fget=fget, vr=vr, buf=buf, size=size):
        for k in range(k0, k1):
            fstep(c, ctypes.c_double(start + k * h), H, ONE)
            fget(c, vr, size, buf)

    measured = _interleaved({"doStep": step_only, "doStep+get": step_get}, len(trace.times))
    return {"doStep": measured["doStep"],
            f"get({width}) (evaluates the block)": measured["doStep+get"] - measured["doStep"],
            "per step": measured["doStep+get"]}
