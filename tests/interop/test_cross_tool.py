"""The paper's closed loops in two independent co-simulation engines: libcosim (libcosimpy) and
fmpy.ssp, each running the `.ssp` file `write_ssp` exports, against quadcosim's own master.

Both engines are fixed-step Jacobi masters (every component steps from the same snapshot of
outputs), so the reference is quadcosim's Jacobi mode. Per controller (IDA-PBC, backstepping;
paper scenario, noise off, 20 s at 1 ms) every plant state x .. psi, x_dot .. psi_dot is
compared after every step. The engines' own conventions, where they differ from ours:

- libcosim's CLOCK: time is integer nanoseconds; the t_k it passes to fmi2DoStep is
  k 1e6 / 1e9 and its step is t_{k+1} - t_k, which differs from 0.001 by up to one ulp of t
  (2.3e-15 s within 20 s). Otherwise the same semantics, including the first step, which sees the
  outputs as initialization left them.
- fmpy.ssp's ZERO START: every connector starts at 0.0, so in the first step every input is 0
  (the plant gets no thrust, the controller a state and reference of zeros, hence a wrong
  command in the second step as well); ours (and libcosim) start from the outputs after
  initialization.
- fmpy.ssp's RUNNING-SUM CLOCK: t_{k+1} = t_k + h, up to 3.4e-12 s off k h within 20 s.

The replicas in tests/interop/cosim.py are our Jacobi master with one engine's conventions, so
each difference is measured on its own. Figures measured here (max |difference| over 20 s):
libcosim 1.3e-13 (clock; with libcosim's clock, 0); fmpy.ssp 0.17 rad/s in the angular rates
right after the start, decaying to 1e-8 .. 4e-4 in the last 5 s (zero start; with its
conventions, 0; the running-sum clock alone 1.4e-12). docs/importing.md quotes them
(`python -m tests.interop.measure` prints them).
"""

import numpy as np
import pytest

from quadcosim.controllers.pulses import TIME_TOLERANCE
from quadcosim.plant.parameters import PlantParameters
from quadcosim.plant.signals import STATE
from tests.interop.cosim import (
    CONTROLLERS,
    GAUSS_SEIDEL_VS_JACOBI,
    GROUPS,
    REPLICA_STEPS,
    STEPS,
    H,
    group_max,
    libcosim_times,
    run_all,
    running_sum_times,
    window,
)

pytestmark = [pytest.mark.interop, pytest.mark.slow]
SAME = 1e-9  # agreement where the semantics are the same


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("cross_tool")


@pytest.fixture(scope="module")
def runs(fmu_dir, folder):
    """Every engine on both loops, once, in two worker processes (about 45 s of CPU); their
    temporary files (fmpy's and our master's unzipped FMUs, libcosim's extracted SSP) under
    folder/tmp."""
    return run_all(fmu_dir, folder)


def worst(a: np.ndarray, b: np.ndarray, rows: slice = slice(None)) -> float:
    return max(group_max(a, b, rows).values())


def first_difference(a: np.ndarray, b: np.ndarray) -> str:
    """Where two runs first part, for failure messages."""
    n = min(len(a), len(b))
    rows, cols = np.nonzero(a[:n] != b[:n])
    if not len(rows):
        return "identical"
    k, i = rows[0], cols[0]
    return f"first at t = {(k + 1) * H:.3f} s in {STATE[i]}: {a[k, i]!r} vs {b[k, i]!r}"


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_every_run_covers_the_20_s(runs, controller):
    for (c, engine), states in runs.items():
        if c == controller:
            expected = REPLICA_STEPS if engine in ("libcosim-clock", "fmpy-conventions") else STEPS
            assert states.shape == (expected, len(STATE)), engine
            assert np.all(np.isfinite(states)), engine


def test_the_engines_leave_no_temporary_files(runs, folder):
    """fmpy.ssp, libcosim and our master each unpacked FMUs or the SSP under folder/tmp (TMPDIR
    in the workers) and removed them."""
    assert sorted(p.name for p in folder.iterdir()) == [
        "paper_backstepping.ssp", "paper_idapbc.ssp", "tmp"]
    assert list((folder / "tmp").iterdir()) == []


# --- libcosim --------------------------------------------------------------------------------


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_libcosim_agrees_with_our_jacobi_master(runs, controller):
    """Same semantics; the residual is libcosim's clock (its h_k up to an ulp of t off h), which
    moves the states by 1e-13 at most (measured: 1.3e-13 IDA-PBC, 3.5e-14 backstepping)."""
    theirs, ours = runs[controller, "libcosim"], runs[controller, "jacobi"]
    assert group_max(theirs, ours) == pytest.approx(dict.fromkeys(GROUPS, 0.0), abs=SAME)


def test_libcosim_clock_is_a_few_ulp_off():
    """The named difference, bounded: t_k = k 1e6 / 1e9 is within half an ulp of k ms, so
    h_k = t_{k+1} - t_k is within one ulp of t (3.6e-15 s at 20 s) of h; measured: up to
    2.3e-15 s. Not zero, so the replica below really exercises it."""
    times = libcosim_times()
    ulp = np.spacing(20.0)
    assert 0 < np.max(np.abs(np.diff(times) - H)) <= ulp
    assert np.max(np.abs(times - np.arange(STEPS + 1) * H)) <= ulp


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_libcosim_is_our_jacobi_master_with_its_clock(runs, controller):
    """With libcosim's t_k and h_k passed to fmi2DoStep, our Jacobi master reproduces libcosim
    bit for bit (over the first 5 s, which include the first force pulse): the clock is the
    whole difference."""
    theirs, replica = runs[controller, "libcosim"], runs[controller, "libcosim-clock"]
    n = len(replica)
    assert np.array_equal(theirs[:n], replica), first_difference(theirs, replica)


# --- fmpy.ssp --------------------------------------------------------------------------------


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_fmpy_ssp_is_our_jacobi_master_with_its_conventions(runs, controller):
    """With fmpy.ssp's zero start and running-sum clock, our Jacobi master reproduces fmpy.ssp
    bit for bit (first 5 s): those two conventions are the whole difference."""
    theirs, replica = runs[controller, "fmpy.ssp"], runs[controller, "fmpy-conventions"]
    n = len(replica)
    assert np.array_equal(theirs[:n], replica), first_difference(theirs, replica)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_fmpy_ssp_running_sum_clock_changes_nothing_that_matters(runs, controller):
    """The running sum drifts from k h by up to 3.4e-12 s in 20 s: far inside the pulses'
    1e-9 s switching tolerance (so they switch at the same step as ours), and it moves the
    states by 1.4e-12 at most (measured, both controllers): our master with only the zero start
    agrees with fmpy.ssp to 1e-9."""
    drift = np.max(np.abs(running_sum_times() - np.arange(STEPS + 1) * H))
    assert drift < 1e-2 * TIME_TOLERANCE
    theirs, zero_start = runs[controller, "fmpy.ssp"], runs[controller, "zero-start"]
    assert worst(theirs, zero_start) <= SAME


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_fmpy_ssp_zero_start_is_a_transient_that_decays(runs, controller):
    """fmpy.ssp vs our Jacobi master: the zero start replaces the commands of the first two
    steps only (no thrust, then the command for a state and reference of zeros).

    Bounded at the source: after those two steps the velocities differ by at most what the
    actuators can do in 2 h, 4 b Omega2_max / m each step (0.085 m/s here; measured 0.010).
    Then the closed loop, exponentially stable, damps it: in every state group the largest
    difference falls from the first second to 5-10 s to the last 5 s, by at least 10x overall
    (measured: 21x (IDA-PBC attitude, its slow yaw) to 1e7x), and over the last 5 s it is below
    1e-3 in SI units (measured at most 3.7e-4 rad/s, IDA-PBC; 1e-8, backstepping).
    """
    theirs, ours = runs[controller, "fmpy.ssp"], runs[controller, "jacobi"]
    p = PlantParameters()
    authority = 4 * p.b * p.Omega2_max / p.m * H  # m/s per step at full thrust
    velocities = [STATE.index(n) for n in GROUPS["velocity"]]
    assert np.max(np.abs(theirs[1, velocities] - ours[1, velocities])) <= 2 * authority
    early, middle, late = (group_max(theirs, ours, window(a, b))
                           for a, b in ((0.0, 1.0), (5.0, 10.0), (15.0, 20.0)))
    for group in GROUPS:
        assert early[group] > middle[group] > late[group], group
        assert late[group] <= 0.1 * early[group], group
        assert late[group] <= 1e-3, group


# --- the one-step delay ------------------------------------------------------------------------


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_gauss_seidel_differs_from_jacobi_by_the_one_step_delay(runs, controller):
    """The default Gauss-Seidel master feeds the controller's command for the state at t_k into
    the plant's step from t_k; Jacobi (libcosim, fmpy.ssp) feeds the command for the state at
    t_{k-1}. The difference is a property of the loop, not a transient: it persists along the
    helix and after each force pulse. The figures are the ones docs/importing.md gives."""
    gs, jacobi = runs[controller, "gauss-seidel"], runs[controller, "jacobi"]
    measured = group_max(gs, jacobi)
    assert measured == pytest.approx(GAUSS_SEIDEL_VS_JACOBI[controller], rel=0.05)
    # Both start from the same outputs after initialization: the first step is identical in
    # both (the plant sees the command for the initial state either way).
    assert np.array_equal(gs[0], jacobi[0])
