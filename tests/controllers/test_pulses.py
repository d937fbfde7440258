"""Force pulses: the paper's instants, on for t in [t_i, t_i + width), parameters."""

import math
from dataclasses import replace

import pytest

from quadcosim.controllers.pulses import TIME_TOLERANCE, PulseParameters, Pulses

P = PulseParameters()


@pytest.mark.parametrize(("axis", "start"), [(0, 4.0), (1, 48.0), (2, 80.0)])
def test_each_pulse_is_on_exactly_on_its_half_open_interval(axis, start):
    pulses = Pulses(P)
    end = start + 0.1
    on = [0.0, 0.0, 0.0]
    on[axis] = 10.0
    tol = TIME_TOLERANCE
    assert pulses.force(start - 2 * tol) == (0.0, 0.0, 0.0)
    assert pulses.force(math.nextafter(start, -math.inf)) == tuple(on)  # an ulp early is "at"
    assert pulses.force(start) == tuple(on)
    assert pulses.force(end - 2 * tol) == tuple(on)
    assert pulses.force(math.nextafter(end, -math.inf)) == (0.0, 0.0, 0.0)
    assert pulses.force(end) == (0.0, 0.0, 0.0)


def test_every_way_of_counting_time_switches_at_the_same_step():
    """k h, a running sum (fmpy.ssp), integer nanoseconds (libcosim), (k-1) h + h (an FMU)."""
    pulses = Pulses(P)
    running, ways = 0.0, []
    for k in range(90_000):
        ways.append((k * 1e-3, running, (k * 1_000_000) / 1e9, (k - 1) * 1e-3 + 1e-3))
        running += 1e-3
    for instants in zip(*ways):
        pattern = [pulses.force(t) for t in instants]
        assert pattern == [pulses.force(k * 1e-3) for k in range(90_000)]


@pytest.mark.parametrize(("width", "amplitude", "steps"), [(0.1, 10.0, 100), (0.05, -7.5, 50)])
def test_a_1khz_loop_applies_each_pulse_for_width_over_h_steps_at_the_papers_instants(
        width, amplitude, steps):
    pulses = Pulses(replace(P, width=width, amplitude=amplitude))
    forces = [(k * 1e-3, pulses.force(k * 1e-3)) for k in range(100_000)]
    for axis, start in enumerate((4.0, 48.0, 80.0)):
        times = [t for t, f in forces if f[axis] != 0.0]
        assert len(times) == steps
        assert all(f[axis] == amplitude for t, f in forces if f[axis] != 0.0)  # sign kept
        assert times[0] == pytest.approx(start, abs=1e-12)
    assert all(sum(1 for v in f if v) <= 1 for _, f in forces)


@pytest.mark.parametrize(("change", "name"), [
    (dict(width=0.0), "width = 0.0"), (dict(width=-0.1), "width = -0.1"),
    (dict(t_y=math.nan), "t_y = nan"), (dict(amplitude=math.inf), "amplitude = inf"),
])
def test_bad_parameters_are_named(change, name):
    problems = replace(P, **change).problems()
    assert len(problems) == 1 and name in problems[0]
    with pytest.raises(ValueError, match=name.split()[0]):
        Pulses(replace(P, **change))
