"""Tests of LeeGeometric: run `python -m pytest test_lee_geometric.py` beside lee_geometric.py."""

import importlib.util
import math
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def load():
    spec = importlib.util.spec_from_file_location("lee_geometric", HERE / "lee_geometric.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_hover_at_the_reference_asks_for_the_weight():
    module = load()
    p = module.LeeGeometricParameters()
    law = module.LeeGeometricLaw(p)
    state = [0.0] * 12
    ref = [0.0] * 12
    hover = p.m * p.g / (4.0 * p.b)
    assert law.command(state, ref) == pytest.approx((hover,) * 4, rel=1e-12)


def test_an_offset_below_the_path_asks_for_more_thrust():
    module = load()
    law = module.LeeGeometricLaw(module.LeeGeometricParameters())
    below = law.command([0.0, 0.0, -0.1] + [0.0] * 9, [0.0] * 12)
    level = law.command([0.0] * 12, [0.0] * 12)
    assert all(b > h for b, h in zip(below, level))


def test_the_fmu_tracks_the_paper_path(tmp_path):
    from quadcosim import closed_loop, load_scenario, run_system
    from quadcosim.fmu_wrappers.build import build_file

    fmu, problems = build_file(HERE / "lee_geometric.py", tmp_path)
    assert not problems, problems
    system = closed_loop(load_scenario(), controller=fmu).with_experiment(stop=15.0)
    outcome = run_system(system, tmp_path / "run")
    assert outcome.result.status == "completed", outcome.result.message
    assert math.isfinite(outcome.metrics["position_error_rms_after_10s_m"])
    # the paper's own laws settle to 1.2-1.8 cm RMS on this path; this one to about 2 cm
    assert outcome.metrics["position_error_rms_after_10s_m"] < 0.03
