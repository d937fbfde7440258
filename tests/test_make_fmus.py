"""`make fmus` skips the build while nothing it depends on changed: the Makefile's stamp,
checked with `make -q` on a copy of the Makefile in a tree of stand-in files (nothing runs)."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from quadcosim.fmu_wrappers.build_fmi3 import ARRAY_VARIANTS
from quadcosim.fmu_wrappers.catalog import CATALOG

REPO = Path(__file__).resolve().parents[1]
SOURCES = ("quadcosim/errors.py", "plant/dynamics.py", "controllers/idapbc.py",
           "fmu_wrappers/build.py", "fmu_wrappers/fmi2_guard.c",
           "examples/lee_geometric/lee_geometric.py")
BLOCKS = [spec.name for spec in CATALOG] + ["LeeGeometric"]
FMUS = ([f"fmus/{name}.fmu" for name in BLOCKS] + [f"fmus/fmi3/{name}.fmu" for name in BLOCKS]
        + [f"fmus/fmi3/arrays/{name}.fmu" for name in ARRAY_VARIANTS])
pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="no make")


def at(path: Path, seconds: float) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.touch()
    os.utime(path, (seconds, seconds))


@pytest.fixture
def tree(tmp_path) -> Path:
    """A tree as after `make fmus`: the sources, the venv's stamp, the FMUs, then fmus/.built."""
    shutil.copy2(REPO / "Makefile", tmp_path / "Makefile")
    os.utime(tmp_path / "Makefile", (1000, 1000))
    for name in ("pyproject.toml", *SOURCES):
        at(tmp_path / name, 1000)
    at(tmp_path / ".venv/.installed", 1100)
    for name in FMUS:
        at(tmp_path / name, 1200)
    at(tmp_path / "fmus/.built", 1300)
    return tmp_path


def up_to_date(tree: Path) -> bool:
    """make -q: exit 0 when fmus/.built needs no remaking, 1 when the build would run."""
    done = subprocess.run(["make", "-q", "fmus/.built"], cwd=tree, capture_output=True,
                          text=True)
    assert done.returncode in (0, 1), done.stderr
    return done.returncode == 0


def test_nothing_changed_nothing_to_do(tree):
    assert up_to_date(tree)


@pytest.mark.parametrize("source", SOURCES)
def test_a_changed_source_or_build_script_runs_the_build(tree, source):
    at(tree / source, 1400)
    assert not up_to_date(tree)


def test_a_missing_fmu_runs_the_build_as_after_make_clean(tree):
    for name in FMUS:
        (tree / name).unlink()
        assert not up_to_date(tree), name
        at(tree / name, 1200)
    assert up_to_date(tree)


def test_a_new_venv_or_makefile_runs_the_build(tree):
    at(tree / ".venv/.installed", 1400)
    assert not up_to_date(tree)
    at(tree / ".venv/.installed", 1100)
    at(tree / "Makefile", 1400)
    assert not up_to_date(tree)
