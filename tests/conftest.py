"""Session fixtures: the FMUs, built by the same code path as `make fmus`."""

import signal
from pathlib import Path

import pytest

from quadcosim.fmu_wrappers import build_fmi3
from quadcosim.fmu_wrappers.build import build_all, is_current
from quadcosim.fmu_wrappers.catalog import CATALOG
from quadcosim.orchestrator.engine.fmu import end_process

REPO = Path(__file__).resolve().parents[1]
EXIT_STATUS = pytest.StashKey[int]()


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


@pytest.fixture(scope="session")
def fmi3_dir(tmp_path_factory) -> Path:
    """fmus/fmi3/ (the FMI 3.0 set) when every FMU there is current, else a fresh build."""
    built = REPO / "fmus" / "fmi3"
    if all(build_fmi3.is_current(spec, built / f"{spec.name}.fmu") for spec in CATALOG):
        return built
    out = tmp_path_factory.mktemp("fmus") / "fmi3"  # as `--fmi 3` finds it, under its parent
    report = build_fmi3.build_all(out)
    assert all(not problems for problems in report.values()), report
    return out


@pytest.fixture(scope="session")
def fmi3_arrays_dir(tmp_path_factory) -> Path:
    """fmus/fmi3/arrays/ (the FMI 3.0 array variant) when current, else a fresh build."""
    built = REPO / "fmus" / "fmi3" / "arrays"
    specs = [s for s in CATALOG if s.name in build_fmi3.ARRAY_VARIANTS]
    if all(build_fmi3.is_current(s, built / f"{s.name}.fmu", arrays=True) for s in specs):
        return built
    out = tmp_path_factory.mktemp("fmus_arrays")
    report = build_fmi3.build_all(out, arrays=True)
    assert all(not problems for problems in report.values()), report
    return out


@pytest.fixture
def default_sigint():
    """SIGINT raising KeyboardInterrupt, whatever this process inherited: a process started in
    the background of a shell without job control (`cmd &`, nohup) has SIGINT ignored, and
    Python keeps it so. That is right for the master, which then passes a press on to nothing."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Slow tests first (stable otherwise): with `make test`'s workers, a minute-long module
    started last would keep one worker busy while the other idles."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def pytest_sessionfinish(session, exitstatus) -> None:
    session.config.stash[EXIT_STATUS] = int(exitstatus)


def pytest_unconfigure(config) -> None:
    """The suite's verdict is printed: end the process as the CLI does once FMUs were loaded
    (orchestrator.engine.fmu.end_process), so a teardown abort cannot turn a pass into a failure."""
    if EXIT_STATUS in config.stash:
        end_process(config.stash[EXIT_STATUS])
