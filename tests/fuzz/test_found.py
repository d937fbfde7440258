"""What the fuzz suite found, each pinned by a plain test that failed before its fix."""

import tempfile
import zipfile
from pathlib import Path

import pytest

from quadcosim.orchestrator.engine.ssp import SSD_NAME, SspError, read_ssp, write_ssp
from quadcosim.orchestrator.engine.system import (
    Component,
    Connection,
    Endpoint,
    Experiment,
    LinearTransformation,
    System,
)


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


def _edited(archive: Path, old: bytes, new: bytes) -> Path:
    """A copy of the archive with one text of its SSD replaced."""
    edited = archive.with_name(f"edited_{archive.name}")
    with zipfile.ZipFile(archive) as source, zipfile.ZipFile(edited, "w") as target:
        for info in source.infolist():
            data = source.read(info)
            if info.filename == SSD_NAME:
                assert old in data, old
                data = data.replace(old, new, 1)
            target.writestr(info, data)
    return edited


@pytest.fixture
def scaled_loop(c_fmus, private_temp) -> Path:
    system = System([Component("a", c_fmus["Integrator"]), Component("b", c_fmus["Integrator"])],
                    [Connection(Endpoint("a", "x"), Endpoint("b", "u"),
                                LinearTransformation(2.0, 0.5))],
                    Experiment(0.0, 0.5, 0.01), "scaled")
    return write_ssp(system, private_temp / "scaled.ssp")


def test_a_source_that_is_no_uri_is_refused_naming_it(scaled_loop):
    """Was ValueError: Invalid IPv6 URL (exit 1, the generic error line)."""
    for source in (b"file://[x/Integrator.fmu", b"http://[::1"):
        edited = _edited(scaled_loop, b'source="resources/Integrator.fmu"',
                         b'source="' + source + b'"')
        with pytest.raises(SspError, match=r"component 'a': source .* is not a URI"):
            read_ssp(edited)


@pytest.mark.parametrize(("old", "new"), [
    (b'startTime="0.0"', b'startTime="0_0"'),
    (b'stopTime="0.5"', "stopTime=\"\u0661\"".encode()),  # an Arabic-Indic 1: read as 1 s
    (b'communicationStepSize="0.01"', b'communicationStepSize="1_0e-2"'),
    (b'factor="2.0"', b'factor="2_0"'),
    (b'offset="0.5"', b'offset="infinity"'),
])
def test_numbers_of_the_ssd_are_read_as_xs_double_only(scaled_loop, old, new):
    """Were read with float(): "0_0" as 0.0, an Arabic-Indic digit as 1.0, "2_0" as 20."""
    edited = _edited(scaled_loop, old, new)
    with pytest.raises(SspError, match=r"is not a number \(XML Schema's xs:double\)"):
        read_ssp(edited, unpack=False)
