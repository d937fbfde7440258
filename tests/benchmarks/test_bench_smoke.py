"""`python -m quadcosim.benchmarks --quick` end to end: every section runs, every column
computes the same run, the report names every target of issue 7 and can be rendered again from
results.json. Its timings are not checked (a smoke run on a shared machine), beyond loops that
take turns and so hold their ratio at any pace; `make bench` is where speed is measured."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from quadcosim.benchmarks.report import markdown
from quadcosim.benchmarks.results import Results, read_results
from quadcosim.benchmarks.serial import to_json

ISSUE_TARGETS = ("a <= 1.15 b", "d/a >= 3", "e/a >= 3", "IDA-PBC evaluation in-process",
                 "plant doStep (RK4, 1 substep)", "growth with stop time",
                 "growth with vehicles", "peak RSS of the 1000 s run")

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def quick_run(fmu_dir: Path, tmp_path_factory) -> tuple[Results, str, Path]:
    out = tmp_path_factory.mktemp("bench")
    (out / "results.partial.json").write_text("{}\n")  # a failed run's, which this one supersedes
    done = subprocess.run([sys.executable, "-m", "quadcosim.benchmarks", "--quick",
                           "--fmus", str(fmu_dir), "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert not (out / "results.partial.json").exists()
    return (read_results(out / "results.json"), (out / "results.md").read_text(encoding="utf-8"),
            out / "results.json")


@pytest.mark.parametrize("controller", ["idapbc", "backstepping"])
def test_every_column_runs_the_same_simulation(quick_run, controller: str) -> None:
    loop = quick_run[0].closed_loop.controllers[controller]
    checks, columns = loop.checks, loop.columns
    # quadcosim, the floor and the in-process blocks compute bit for bit the same run.
    assert checks.a_vs_b == 0.0 and checks.a_vs_c == 0.0
    # libcosim runs the exported .ssp with quadcosim's Jacobi order: rounding only.
    assert checks.e_vs_jacobi <= 1e-9
    # fmpy.ssp differs by its first step only (zero inputs for 1 ms), which the loop absorbs.
    assert checks.d_vs_jacobi <= 0.05
    steps = {k: c.steps for k, c in columns.items()}
    assert steps["a"] == steps["b"] == steps["c"] == steps["e"] == 2000
    assert steps["d"] in (2000, 2001)  # it accumulates time by addition
    # (a) and (b) took turns in one run: a ratio per 10 ms turn, its median per repetition.
    assert loop.ratios["a/b per turn"].n == 1
    assert 0.0 < loop.ratios["a/b per turn"].median < math.inf


def test_breakdown_measures_every_variant_beside_the_floor(quick_run) -> None:
    rows = quick_run[0].breakdown.rows
    assert len(rows) == 5
    floor = next(v for k, v in rows.items() if k.startswith("b  "))
    assert floor.over_floor.median == 1.0
    assert floor.minus_floor_us_per_step.median == 0.0
    for row in rows.values():
        assert row.loop_us_per_step.median > 0.0


def test_growth_is_measured_against_floors_that_ran_the_same_loop(quick_run) -> None:
    growth = quick_run[0].growth
    st, vh = growth.stop_time, growth.vehicles
    # the quick run's stop times are 1, 2, 4 s; the floor lives as long as the shortest run
    assert st.segment_s == 1.0 and list(st.rows) == [1.0, 2.0, 4.0]
    for stop, row in st.rows.items():
        assert len(row.a_over_b_whole_per_segment) == round(stop)
        assert 0.0 < row.a_over_b_whole.median < math.inf
    assert st.growth == max(st.spreads["whole"].stop_times, st.spreads["whole"].segments)
    # the floors, renewed or not, end where quadcosim does, bit for bit
    assert st.a_vs_floor_state == 0.0 and vh.a_vs_floor_state == 0.0
    # n vehicles beside n one-vehicle floors: about n floors per step. Loose: one short
    # repetition, beside the other test worker; what it must tell apart is a cost per one
    # floor (n) from one per all n floors (1).
    assert list(vh.rows) == [1, 2, 4, 8]
    for n, row in vh.rows.items():
        assert row.fmus == 4 * n
        assert 0.6 * n < row.a_over_b_whole.median < 2.5 * n


def test_report_names_every_target_and_section(quick_run) -> None:
    results, text, _ = quick_run
    names = [t.target for t in results.targets]
    for target in ISSUE_TARGETS:
        assert any(target in name for name in names), target
    measured = [t for t in results.targets if "not run" not in t.target]
    assert all(t.value is not None for t in measured)
    assert all(t.reason for t in results.targets)
    assert len({t.name for t in results.targets}) == len(results.targets)
    assert all(results.fmus_current.values())
    for heading in ("## Targets", "## 1. ", "## 2. ", "## 3. ", "## 4. ", "## Profile"):
        assert heading in text
    assert "NOT benchmark figures" in text  # a smoke run is never mistaken for the benchmark
    # The CSV writer process is counted beside the run's own (a fresh interpreter: >= 5 MB).
    assert results.memory.runs["stream_100"].writer_peak_rss_kb > 5 * 1024
    assert not results.memory.long_runs.included  # --quick never runs the 1000 s ones


def test_costs_in_speed_probes_are_the_ratio_of_the_same_repetition(quick_run) -> None:
    blocks = quick_run[0].blocks
    probe = blocks.in_process[blocks.speed_probe]
    for name, cost in blocks.in_process.items():
        ratio = blocks.in_probes[name].median
        # one repetition: the ratio is exactly the cost over the probe of that repetition
        assert ratio == pytest.approx(cost.median / probe.median)


def test_results_md_is_rendered_again_from_results_json(quick_run) -> None:
    # results.json is the record: read back (keys turned to strings and back), it gives the
    # same report and the same JSON.
    results, text, path = quick_run
    assert markdown(results) == text
    assert json.loads(to_json(results)) == json.loads(path.read_text(encoding="utf-8"))


def test_the_fmi3_column_records_the_fmi2_loops_rows(quick_run) -> None:
    results, text, _ = quick_run
    if results.fmi3.controllers is None:  # a fresh FMI 2.0 build in a temporary folder
        assert "Not run" in text
        return
    for loop in results.fmi3.controllers.values():
        assert loop.identical
        assert set(loop.versions) == {"2.0", "3.0"}
        assert all(f.loop_us_per_step.median > 0 for f in loop.versions.values())
    assert "## The paper closed loop as FMI 3.0 FMUs" in text
