"""Force pulses: the paper's instants, on for t in [t_i, t_i + width), parameters."""

import math
from dataclasses import replace

import pytest

from controllers.pulses import PulseParameters, Pulses

P = PulseParameters()


@pytest.mark.parametrize(("axis", "start"), [(0, 4.0), (1, 48.0), (2, 80.0)])
def test_each_pulse_is_on_exactly_on_its_half_open_interval(axis, start):
    pulses = Pulses(P)
    end = start + 0.1
    on = [0.0, 0.0, 0.0]
    on[axis] = 10.0
    assert pulses.force(math.nextafter(start, -math.inf)) == (0.0, 0.0, 0.0)
    assert pulses.force(start) == tuple(on)
    assert pulses.force(math.nextafter(end, -math.inf)) == tuple(on)
    assert pulses.force(end) == (0.0, 0.0, 0.0)


def test_a_1khz_loop_applies_each_pulse_for_100_steps_at_the_papers_instants():
    pulses = Pulses(P)
    forces = [(k * 1e-3, pulses.force(k * 1e-3)) for k in range(100_000)]
    for axis, start in enumerate((4.0, 48.0, 80.0)):
        times = [t for t, f in forces if f[axis] == 10.0]
        assert len(times) == 100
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
