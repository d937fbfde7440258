"""Reference paths: the paper helix as the issue defines it, exact derivatives, parameters."""

import math
from dataclasses import replace

import numpy as np
import pytest

from quadcosim.controllers.reference import Reference, ReferenceParameters, smoothstep
from tests.controllers.named_problems import assert_one_named_problem

P = ReferenceParameters()
PATHS = (0, 1, 2)
TIMES = (0.0, 0.7, 2.5, 4.9, 5.0, 6.3, 7.99, 12.0, 31.4, 77.7)
# Away from the fade-in edges t = 0, 5, 8 s, where the third derivative jumps and a central
# difference is only first-order accurate (continuity there is tested separately).
SMOOTH_TIMES = (0.3, 0.7, 2.5, 4.9, 5.2, 6.3, 7.99, 8.4, 12.0, 31.4, 77.7)
H = 1e-5


def s(tau: float) -> float:
    tau = min(max(tau, 0.0), 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


@pytest.mark.parametrize("t", TIMES)
def test_paper_path_is_the_issues_helix(t):
    w = 2 * math.pi / 25
    expected = (2 * s(t / 5) * math.sin(w * t), 2 * s(t / 5) * (1 - math.cos(w * t)),
                2 * s(t / 8) + 0.5 * (1 - math.cos(math.pi * t / 100)),
                0.5 * s(t / 5) * math.sin(2 * math.pi * t / 50))
    assert Reference(P).at(t)[:4] == pytest.approx(expected, rel=1e-13, abs=1e-15)


def test_paper_path_starts_at_rest_at_the_origin():
    r = Reference(P).at(0.0)
    assert r[:8] == (0.0,) * 8


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("t", SMOOTH_TIMES)
def test_derivatives_match_central_differences(path, t):
    reference = Reference(replace(P, path=path))
    before, now, after = (np.array(reference.at(t + d)) for d in (-H, 0.0, H))
    np.testing.assert_allclose(now[4:8], (after[:4] - before[:4]) / (2 * H), atol=1e-8)
    np.testing.assert_allclose(now[8:], (after[4:8] - before[4:8]) / (2 * H), atol=1e-7)


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("edge", (0.0, 5.0, 8.0))
def test_reference_is_c2_across_the_fade_in_edges(path, edge):
    reference = Reference(replace(P, path=path))
    below, above = reference.at(edge - 1e-9), reference.at(edge + 1e-9)
    np.testing.assert_allclose(below, above, atol=1e-7)


def test_smoothstep_values_and_derivatives_at_the_ends():
    assert smoothstep(0.0, 5.0) == (0.0, 0.0, 0.0) and smoothstep(5.0, 5.0) == (1.0, 0.0, 0.0)
    assert smoothstep(2.5, 5.0) == pytest.approx((0.5, 30 / 16 / 5, 0.0), abs=1e-15)


def test_hover_is_constant():
    p = replace(P, path=1, x_hover=2.0, y_hover=-1.0, z_hover=3.0, psi_hover=0.4)
    assert Reference(p).at(17.0) == (2.0, -1.0, 3.0, 0.4) + (0.0,) * 8


def test_lemniscate_is_a_figure_eight_of_the_given_size_height_and_period():
    p = replace(P, path=2, lemniscate_size=3.0, lemniscate_period=10.0, lemniscate_height=1.5)
    reference = Reference(p)
    points = np.array([reference.at(t)[:3] for t in np.linspace(20.0, 30.0, 401)])
    assert points[:, 0].max() == pytest.approx(3.0, rel=1e-4)
    assert points[:, 1].max() == pytest.approx(1.5, rel=1e-4)
    np.testing.assert_allclose(points[:, 2], 1.5)
    np.testing.assert_allclose(reference.at(21.3), reference.at(31.3), atol=1e-12)
    assert reference.at(0.0)[:8] == (0.0,) * 8
    # A figure eight, not a line: x = a sin(w t), y = a sin(w t) cos(w t) lie on the
    # lemniscate of Gerono y^2 = x^2 (1 - x^2 / a^2), crossing itself at the origin.
    x, y = points[:, 0], points[:, 1]
    np.testing.assert_allclose(y**2, x**2 * (1.0 - x**2 / 9.0), atol=1e-12)
    assert reference.at(25.0)[:2] == pytest.approx((0.0, 0.0), abs=1e-12)


@pytest.mark.parametrize("ramp_time", [3.0, 7.0])
def test_the_figure_eight_fades_in_over_ramp_time(ramp_time):
    p = replace(P, path=2, lemniscate_size=2.0, lemniscate_period=20.0, ramp_time=ramp_time)
    reference = Reference(p)
    w = 2.0 * math.pi / 20.0
    for t in (0.25 * ramp_time, 0.5 * ramp_time, 0.9 * ramp_time, ramp_time + 0.5):
        x, _, z = reference.at(t)[:3]
        assert x == pytest.approx(2.0 * s(t / ramp_time) * math.sin(w * t), rel=1e-12)
        assert z == pytest.approx(1.0 * s(t / ramp_time), rel=1e-12)


@pytest.mark.parametrize(("change", "names"), [
    (dict(path=3), ("path = 3", "0 (paper helix)", "1 (hover at a point)", "2 (lemniscate")),
    (dict(path=-1), ("path = -1",)),
    (dict(lemniscate_period=0.0), ("lemniscate_period",)),
    (dict(ramp_time=-1.0), ("ramp_time = -1.0",)),
    (dict(z_hover=math.inf), ("z_hover = inf",)),
])
def test_bad_parameters_are_named(change, names):
    assert_one_named_problem(Reference, P, change, names)
