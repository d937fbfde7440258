"""TrackingMetrics on rows built by hand, where every figure is known in closed form."""

import math

import pytest

from quadcosim.orchestrator.studies.metrics import (
    POSE,
    REFERENCE,
    TrackingMetrics,
    hover_omega2,
    plant_parameters,
)
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario

COLUMNS = ([f"plant.{n}" for n in POSE] + [f"reference.{n}" for n in REFERENCE]
           + [f"plant.Omega2_applied_{i}" for i in range(1, 5)] + ["plant.saturated_steps"])


def row(t: float, error: tuple[float, float, float], psi: float, psi_ref: float,
        omega2: float = 1.0, saturated: int = 0, tilt: tuple[float, float] = (0.1, -0.2)
        ) -> list[float]:
    ref = (2.0, -1.0, 3.0)
    pose = [r + e for r, e in zip(ref, error)] + [*tilt, psi]
    return [t, *pose, *ref, psi_ref, *[omega2] * 4, saturated]


def metrics_of(rows: list[list[float]], hover: float | None = None) -> dict:
    m = TrackingMetrics(settled_after=1.0, settled_for=0.5, hover_omega2=hover)
    m.start(None, ["time", *COLUMNS])
    for r in rows:
        m.record(r)
    return m.summary()


def test_errors_split_at_the_settling_time_and_yaw_wraps():
    early = [row(0.5 * k, (0.3, 0.4, 0.0), 0.0, 0.0) for k in range(2)]  # 0.5 m, t < 1 s
    # From t = 1 s on (the row at 1.0 included): 5 cm, then 3 cm, each its own axes.
    late = [row(1.0, (0.0, 0.03, 0.04), 3.1, -3.1, omega2=2.0, saturated=2),
            row(1.5, (0.0, 0.0, 0.03), 3.1, -3.1, omega2=2.0, saturated=3, tilt=(-0.3, 0.25))]
    m = metrics_of(early + late)
    rel = 1e-12  # every figure is a closed form of a few exact terms
    assert m["position_error_rms_m"] == pytest.approx(
        math.sqrt((2 * 0.25 + 0.0025 + 0.0009) / 4), rel=rel)
    assert m["position_error_max_m"] == pytest.approx(0.5, rel=rel)
    assert m["position_error_rms_after_1s_m"] == pytest.approx(
        math.sqrt((0.0025 + 0.0009) / 2), rel=rel)
    assert m["position_error_max_after_1s_m"] == pytest.approx(0.05, rel=rel)
    assert m["x_error_rms_after_1s_m"] == 0.0
    assert m["y_error_rms_after_1s_m"] == pytest.approx(0.03 / math.sqrt(2), rel=rel)
    assert m["z_error_rms_after_1s_m"] == pytest.approx(math.sqrt((0.0016 + 0.0009) / 2), rel=rel)
    wrapped = 2 * math.pi - 6.2  # not 6.2
    assert m["yaw_error_rms_after_1s_rad"] == pytest.approx(wrapped, rel=rel)
    assert m["yaw_error_rms_rad"] == pytest.approx(math.sqrt(2 * wrapped**2 / 4), rel=rel)
    assert m["max_abs_phi_deg"] == pytest.approx(math.degrees(0.3), rel=rel)  # of -0.3
    assert m["max_abs_theta_deg"] == pytest.approx(math.degrees(0.25), rel=rel)
    # The Omega^2 a row gives was applied in the step ending at its time: each interval is
    # counted at its right end, 4 rotors x (1 x 0.5 s + 2 x 1 s).
    assert m["control_effort_rad2_per_s"] == pytest.approx(4.0 * 2.5, rel=rel)
    assert m["saturated_steps"] == 3  # the plant's count at the last row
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


def test_the_settled_window_starts_after_the_first_row_and_needs_settled_for():
    # A run from t = 5 s: its settled rows are those from t = 6 s, not every row past t = 1 s.
    rows = [row(5.0 + 0.5 * k, (0.1 * (k < 2), 0.0, 0.02), 0.0, 0.0) for k in range(4)]
    m = metrics_of(rows)
    assert m["position_error_initial_m"] == pytest.approx(math.hypot(0.1, 0.02), rel=1e-12)
    assert m["position_error_max_after_1s_m"] == pytest.approx(0.02, rel=1e-12)
    # Settled rows spanning less than settled_for (6 to 6.25 s): no statistic, not one of 2 rows.
    short = metrics_of([row(5.0 + 0.25 * k, (0.0, 0.0, 0.02), 0.0, 0.0) for k in range(6)])
    assert short["position_error_rms_after_1s_m"] is None
    assert short["position_error_max_after_1s_m"] is None
    assert short["yaw_error_rms_after_1s_rad"] is None


def test_the_effort_beyond_hover_counts_every_rotor_off_hover_either_way():
    # Rows at 0, 0.5, 1, 1.5 s with Omega^2 = 1, 1, 2, 2 on every rotor, hover at 1.5: each
    # interval at its right end, 4 rotors x 0.5 s x (|1 - 1.5| + |2 - 1.5| + |2 - 1.5|).
    rows = [row(0.5 * k, (0.0, 0.0, 0.0), 0.0, 0.0, omega2=1.0 + (k >= 2)) for k in range(4)]
    assert metrics_of(rows, hover=1.5)["control_effort_beyond_hover_rad2_per_s"] == \
        pytest.approx(4 * 0.5 * 1.5, rel=1e-12)
    assert metrics_of(rows)["control_effort_beyond_hover_rad2_per_s"] is None  # no plant known


def test_hover_is_m_g_over_4_b_of_the_plant_as_run(fmu_dir):
    system = closed_loop(load_scenario(), fmu_dir, "idapbc")
    table_1 = hover_omega2(plant_parameters(system, "plant"))  # the FMU's start values
    assert table_1 == pytest.approx(2.24 * 9.81 / (4 * 9.5e-6), rel=1e-12)
    heavier = system.with_parameters({"plant.m": 3.0, "plant.b": 1e-5})
    assert hover_omega2(plant_parameters(heavier, "plant")) == pytest.approx(
        3.0 * 9.81 / 4e-5, rel=1e-12)
    assert plant_parameters(system, "rotorcraft") == {}  # no such component
    assert hover_omega2(plant_parameters(system, "reference")) is None  # no m, g, b
    assert hover_omega2({"m": 2.0, "g": 9.81, "b": 0.0}) is None  # refused by the plant anyway
