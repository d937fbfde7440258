"""Session fixtures: the FMUs, built by the same code path as `make fmus`."""

from pathlib import Path

import pytest

from fmu_wrappers.build import build_all, is_current
from fmu_wrappers.catalog import CATALOG

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """fmus/ when every FMU there is current (make test builds it first), else a fresh build."""
    built = REPO / "fmus"
    if all(is_current(spec, built / f"{spec.name}.fmu") for spec in CATALOG):
        return built
    out = tmp_path_factory.mktemp("fmus")
    report = build_all(out)
    assert all(not problems for problems in report.values()), report
    return out
