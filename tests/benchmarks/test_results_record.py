"""The committed benchmark record: benchmarks/results.json reads back as a Results of this
version, and the present targets judge its figures as it records (a bound changed without a
new run would show here)."""

import dataclasses

import pytest

from quadcosim.benchmarks.common import PACKAGE_DIR
from quadcosim.benchmarks.results import Results, read_results
from quadcosim.benchmarks.serial import from_dict
from quadcosim.benchmarks.stats import Summary
from quadcosim.benchmarks.targets import TARGETS, judge


def test_the_committed_results_are_judged_by_the_present_targets() -> None:
    results = read_results(PACKAGE_DIR / "results.json")
    assert results.stopped is None and results.end is not None
    assert [dataclasses.asdict(v) for v in judge(results)] == \
        [dataclasses.asdict(v) for v in results.targets]
    assert {v.name for v in results.targets} <= {t.name for t in TARGETS}


def test_a_record_of_another_shape_is_refused_with_what_is_missing() -> None:
    with pytest.raises(ValueError, match="Results: missing date, machine"):
        from_dict(Results, {"closed_loop": {}})
    with pytest.raises(ValueError, match="'fast' is not a float"):
        from_dict(Summary, {"median": "fast", "min": 1.0, "max": 2.0, "n": 3})
