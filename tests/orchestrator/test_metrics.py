"""TrackingMetrics on rows built by hand, where every figure is known in closed form."""

import math

import pytest

from orchestrator.metrics import POSE, REFERENCE, TrackingMetrics

COLUMNS = ([f"plant.{n}" for n in POSE] + [f"reference.{n}" for n in REFERENCE]
           + [f"plant.Omega2_applied_{i}" for i in range(1, 5)] + ["plant.saturated_steps"])


def row(t: float, error: tuple[float, float, float], psi: float, psi_ref: float,
        omega2: float = 1.0, saturated: int = 0) -> list[float]:
    ref = (2.0, -1.0, 3.0)
    pose = [r + e for r, e in zip(ref, error)] + [0.1, -0.2, psi]
    return [t, *pose, *ref, psi_ref, *[omega2] * 4, saturated]


def metrics_of(rows: list[list[float]]) -> dict:
    m = TrackingMetrics(settled_after=1.0)
    m.start(None, ["time", *COLUMNS])
    for r in rows:
        m.record(r)
    return m.summary()


def test_errors_split_at_the_settling_time_and_yaw_wraps():
    early = [row(0.5 * k, (0.3, 0.4, 0.0), 0.0, 0.0) for k in range(2)]  # 0.5 m, t < 1 s
    late = [row(1.0 + 0.5 * k, (0.0, 0.03, 0.04), 3.1, -3.1) for k in range(2)]  # 5 cm
    m = metrics_of(early + late)
    assert m["position_error_rms_m"] == pytest.approx(math.sqrt((2 * 0.25 + 2 * 0.0025) / 4))
    assert m["position_error_max_m"] == pytest.approx(0.5)
    assert m["position_error_rms_after_1s_m"] == pytest.approx(0.05)
    assert m["position_error_max_after_1s_m"] == pytest.approx(0.05)
    assert m["y_error_rms_after_1s_m"] == pytest.approx(0.03)
    assert m["yaw_error_rms_after_1s_rad"] == pytest.approx(2 * math.pi - 6.2)  # not 6.2
    assert m["max_abs_phi_deg"] == pytest.approx(math.degrees(0.1))
    assert m["max_abs_theta_deg"] == pytest.approx(math.degrees(0.2))
    assert m["control_effort_rad2_per_s"] == pytest.approx(4.0 * 1.5)  # 4 rotors x 1.5 s
    assert m["samples"] == 4


def test_the_row_after_a_failure_leaves_the_figures_of_the_rows_before():
    rows = [row(0.5 * k, (0.0, 0.03, 0.04), 0.0, 0.0, saturated=k) for k in range(4)]
    broken = [1.5, *[math.nan] * len(COLUMNS)]  # the plant returned Error: nothing read
    assert metrics_of(rows + [broken]) == metrics_of(rows)


def test_no_row_after_the_settling_time_gives_none_not_zero():
    m = metrics_of([row(0.0, (0.1, 0.0, 0.0), 0.0, 0.0)])
    assert m["position_error_rms_after_1s_m"] is None
    assert m["position_error_max_after_1s_m"] is None
    assert m["position_error_rms_m"] == pytest.approx(0.1)
