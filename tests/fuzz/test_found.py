"""What the fuzz suite found, each pinned by a plain test that failed before its fix."""

import tempfile
from pathlib import Path

import pytest

from quadcosim.orchestrator.engine.ssp import read_ssp, write_ssp
from quadcosim.orchestrator.engine.system import Experiment, System


@pytest.fixture
def private_temp(tmp_path, monkeypatch) -> Path:
    """The temp folder (and so the SSP cache) inside this test's folder."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    return tmp_path


def test_an_archive_whose_ssd_references_none_of_its_fmus_reads_and_unpacks_nothing(
        private_temp):
    """Was FileNotFoundError (exit 1, a traceback) from os.utime on a cache folder that
    nothing had made."""
    empty = write_ssp(System([], [], Experiment(0.0, 0.1, 0.01), "empty"),
                      private_temp / "empty.ssp")
    assert read_ssp(empty).components == []
    cache = next(private_temp.glob("quadcosim-ssp-*"))
    assert list(cache.iterdir()) == []
