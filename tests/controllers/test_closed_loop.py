"""The paper scenario in-process (laws + plant.vehicle.Quadrotor, 1 kHz zero-order hold): the
paper plant (alpha = 0, CoM offset, products of inertia), start (1, 1, 0), pulses on, noise off.

Both default controllers must fly the 100 s with a position-error RMS after 10 s below 3 cm; the
literal damping readings and the q-order backstepping gains must diverge, at a time in a range
around the one measured here (docs/damping.md). Runs are deterministic (no noise)."""

import math

import pytest

from quadcosim.controllers.idapbc import IdaPbc, IdaPbcParameters
from tests.controllers.loop_harness import (
    DURATION,
    SCENARIOS,
    design_plant,
    hover_eigenvalues,
    kv_passive_sweep,
)

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("key", ["ida_damping_0", "backstepping_order_0"])
def test_default_controllers_track_the_paper_path(closed_loop, key):
    outcome = closed_loop(key)
    assert outcome.diverged_at is None, outcome.how
    assert outcome.rms_after_settling < 0.03
    assert outcome.max_error_after_settling < 0.25  # the pulses' transients stay bounded


@pytest.mark.parametrize(("key", "earliest", "latest"), [
    ("ida_damping_1", 5.0, 11.0),  # measured 7.77 s
    ("ida_damping_2", 9.0, 17.0),  # measured 13.09 s
    ("backstepping_order_1", 4.0, 10.0),  # measured 6.80 s; the issue says "about 10 s"
])
def test_literal_readings_and_q_order_gains_diverge(closed_loop, key, earliest, latest):
    outcome = closed_loop(key)
    assert outcome.diverged_at is not None, f"{key} flew {DURATION:g} s"
    assert earliest <= outcome.diverged_at <= latest
    assert math.isnan(outcome.rms_after_settling) and outcome.how != "stable"


@pytest.mark.parametrize(("key", "stable"), [
    ("ida_damping_0", True), ("ida_damping_1", False), ("ida_damping_2", False),
    ("backstepping_order_0", True), ("backstepping_order_1", False),
])
def test_hover_linearization_agrees_with_the_runs(key, stable):
    largest = hover_eigenvalues(SCENARIOS[key][1]())[0].real
    assert (largest < -0.1) if stable else (largest > 0.1)


def test_no_scalar_gain_on_the_passive_output_stabilizes_hover():
    """The literal reading fails structurally, not for want of tuning (docs/damping.md)."""
    assert all(real > 0.0 for real in kv_passive_sweep().values())


@pytest.mark.parametrize(("damping", "stable"), [(0, True), (1, False), (2, False)])
def test_on_its_own_design_model_only_the_non_passive_reading_is_stable(damping, stable):
    """The pseudo-inverse drops the matching constraints (20), (22), so passivity of u_aa
    does not make even the design model stable (docs/damping.md): measured at hover
    -0.187, +0.247 and +0.226 1/s."""
    p = IdaPbcParameters(damping=damping)
    largest = hover_eigenvalues(IdaPbc(p), design_plant(p))[0].real
    assert (largest < -0.1) if stable else (largest > 0.1)
