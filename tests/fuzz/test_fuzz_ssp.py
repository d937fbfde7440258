"""Damaged SSP archives through everything `info`, `validate` and `run` do with them before
the first step: reading (with and without unpacking), the static checks, the notes, the listing
and `validate` itself (each FMU initialized). Only success or a project error naming the file,
within the wall-time bound, with nothing written outside the example's temp folder and an
extraction cache that holds no partial copy and stays within its cap."""

import contextlib
import io
import os
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from unittest import mock

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from quadcosim.errors import QuadcosimError
from quadcosim.orchestrator.cli.commands import build_parser, cmd_validate, print_system
from quadcosim.orchestrator.engine import ssp
from quadcosim.orchestrator.engine.checks import check_system, system_notes
from quadcosim.orchestrator.engine.inputs import is_double
from quadcosim.orchestrator.engine.schedule import ALGORITHMS
from quadcosim.orchestrator.engine.ssp import read_ssp_contents
from tests.fuzz.conftest import Blob, bounded, examples, sandboxed
from tests.fuzz.mutations import (
    NUMBERS,
    PYTHON_ONLY,
    entries,
    mutated_archive,
    mutated_bytes,
    pack,
)
from tests.fuzz.seeds import SSV_ENTRY, c_loop_ssp, paper_ssp


class Seeds(dict):
    """The seed archives by name (shown by name only when an example fails)."""

    def __repr__(self) -> str:
        return f"<seed archives {', '.join(self)}>"


@pytest.fixture(scope="module")
def seeds(c_fmus, fmu_dir, tmp_path_factory) -> Seeds:
    out = tmp_path_factory.mktemp("seeds")
    return Seeds(c_loop=Blob(c_loop_ssp(c_fmus, out)), paper=Blob(paper_ssp(fmu_dir, out)))


def _cache(folder: Path) -> Path:
    return next(folder.glob("quadcosim-ssp-*"), folder / "none")


def _archive_bytes(archive: Path) -> int:
    try:
        with zipfile.ZipFile(archive) as z:
            return sum(info.file_size for info in z.infolist())
    except Exception:  # not a readable archive: nothing in it could be unpacked
        return 0


def read_as_the_commands_do(path: Path) -> None:
    """What info, then validate and run do with the file before stepping; any project error
    must name the file."""
    try:
        contents = read_ssp_contents(path, unpack=False)  # info
        with contextlib.redirect_stdout(io.StringIO()):
            print_system(contents.system, contents.algorithm)
        contents = read_ssp_contents(path)  # validate, run
        algorithm = contents.algorithm if contents.algorithm in ALGORITHMS else "gauss-seidel"
        problems = check_system(contents.system, algorithm)
        assert all(isinstance(p, str) for p in problems)
        assert all(isinstance(n, str) for n in system_notes(contents.system))
        event("read" if not problems else "read, problems found")
    except QuadcosimError as error:
        event(f"refused: {type(error).__name__}")
        assert error.exit_code == 2, error
        assert str(path) in str(error) or path.name in str(error), error


def validate(path: Path) -> int:
    """`quadcosim validate PATH` as the command runs it (0 clean, 1 problems), or the exit
    code of the project error it raises."""
    args = build_parser().parse_args(["validate", str(path)])
    try:
        with contextlib.redirect_stdout(io.StringIO()) as out:
            code = cmd_validate(args)
    except QuadcosimError as error:
        return error.exit_code
    assert code == 0 or "problem(s)" in out.getvalue()
    return code


def _check_cache(folder: Path, archive: Path) -> None:
    cache = _cache(folder)
    if not cache.exists():
        return
    names = os.listdir(cache)
    assert not [n for n in names if n.startswith(".")], f"partial extractions left: {names}"
    assert len(names) <= 1, names  # one archive read, one folder at most
    held = sum(f.stat().st_size for f in cache.rglob("*") if f.is_file())
    assert held <= _archive_bytes(archive), "the cache holds more than the archive unpacks to"


@settings(max_examples=examples(60))
@given(data=st.data(), seed=st.sampled_from(["c_loop", "c_loop", "paper"]))
def test_a_mutated_archive_is_read_or_refused_naming_it(seeds, fuzz_root, data, seed):
    archive = data.draw(mutated_archive(seeds[seed]).map(Blob), label="archive")
    with sandboxed(fuzz_root) as folder:
        path = folder / "mutated.ssp"
        path.write_bytes(archive)
        with bounded():
            read_as_the_commands_do(path)
        _check_cache(folder, path)


@settings(max_examples=examples(25))
@given(data=st.data())
def test_flipped_inserted_deleted_or_cut_bytes_are_read_or_refused(seeds, fuzz_root, data):
    archive = data.draw(mutated_bytes(seeds["c_loop"]).map(Blob), label="archive")
    with sandboxed(fuzz_root) as folder:
        path = folder / "bytes.ssp"
        path.write_bytes(archive)
        with bounded():
            read_as_the_commands_do(path)
        _check_cache(folder, path)


@settings(max_examples=examples(15))
@given(data=st.data())
def test_validate_on_a_mutated_archive_reports_or_refuses(seeds, fuzz_root, data):
    archive = data.draw(mutated_archive(seeds["c_loop"]).map(Blob), label="archive")
    with sandboxed(fuzz_root) as folder:
        path = folder / "validated.ssp"
        path.write_bytes(archive)
        with bounded():
            assert validate(path) in (0, 1, 2)
        _check_cache(folder, path)


@settings(max_examples=examples(10))
@given(data=st.data())
def test_a_bare_ssd_beside_its_fmus_is_read_or_refused(seeds, c_fmus, fuzz_root, data):
    with zipfile.ZipFile(io.BytesIO(seeds["c_loop"])) as z:
        ssd, ssv = Blob(z.read(ssp.SSD_NAME)), z.read(SSV_ENTRY)
    document = data.draw((mutated_bytes(ssd) | st.just(ssd)).map(Blob), label="ssd")
    with sandboxed(fuzz_root) as folder:
        (folder / "resources").mkdir()
        for model in ("Counter", "Integrator", "Gear"):
            (folder / "resources" / f"{model}.fmu").write_bytes(c_fmus[model].read_bytes())
        (folder / SSV_ENTRY).write_bytes(ssv)
        path = folder / "SystemStructure.ssd"
        path.write_bytes(document)
        with bounded():
            read_as_the_commands_do(path)


class _Distinct:
    """Archives that differ in one comment byte each: distinct digests, same FMUs."""

    def __init__(self, seed: bytes) -> None:
        self.seed, self.n = seed, 0

    def next(self) -> bytes:
        self.n += 1
        out = io.BytesIO(self.seed)
        with zipfile.ZipFile(out, "a") as z:
            z.comment = f"archive {self.n}".encode()
        return out.getvalue()


def test_the_cache_stays_within_its_cap_over_many_archives(seeds, fuzz_root):
    """Many distinct archives read one after the other: the cache evicts the least recently
    used beyond CACHE_MAX_BYTES (here made small, and nothing kept for being recent)."""
    unpacked = _archive_bytes_of(seeds["c_loop"])
    distinct = _Distinct(seeds["c_loop"])
    with sandboxed(fuzz_root) as folder, \
            mock.patch.object(ssp, "CACHE_MAX_BYTES", 3 * unpacked), \
            mock.patch.object(ssp, "CACHE_KEEP_S", 0):
        for n in range(examples(8)):
            path = folder / f"archive{n}.ssp"
            path.write_bytes(distinct.next())
            with bounded():
                read_ssp_contents(path)
            path.unlink()
            cache = _cache(folder)
            held = sum(f.stat().st_size for f in cache.rglob("*") if f.is_file())
            assert held <= 3 * unpacked + unpacked, (n, held)
            assert len(os.listdir(cache)) <= 4


def _archive_bytes_of(archive: bytes) -> int:
    with zipfile.ZipFile(io.BytesIO(archive)) as z:
        return sum(i.file_size for i in z.infolist() if i.filename.endswith(".fmu"))


NUMERIC_ATTRIBUTES = {  # element path in the SSD -> its numeric attributes
    "ssd:DefaultExperiment": ("startTime", "stopTime"),
    "ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/qc:Master": ("communicationStepSize",),
    "ssd:System/ssd:Connections/ssd:Connection/ssc:LinearTransformation": ("factor", "offset"),
}


@settings(max_examples=examples(30))
@given(place=st.sampled_from([(path, name) for path, names in NUMERIC_ATTRIBUTES.items()
                              for name in names]), text=PYTHON_ONLY | NUMBERS)
def test_a_number_the_reader_takes_is_spelt_as_an_xs_double(seeds, fuzz_root, place, text):
    """Python's float() takes "0_2", "1_000" and non-ASCII digits: the reader must not."""
    items = entries(seeds["c_loop"])
    ssd = next(k for k, (info, _) in enumerate(items) if info.filename == ssp.SSD_NAME)
    root = ET.fromstring(items[ssd][1])
    path, name = place
    root.find(path, ssp.NAMESPACES).set(name, text)
    items[ssd] = (items[ssd][0], ET.tostring(root, encoding="UTF-8", xml_declaration=True))
    with sandboxed(fuzz_root) as folder:
        archive = folder / "numbers.ssp"
        archive.write_bytes(pack(items))
        with bounded():
            try:
                read_ssp_contents(archive, unpack=False)
            except QuadcosimError as error:
                assert error.exit_code == 2 and str(archive) in str(error)
                return
    assert is_double(text), f"{name}={text!r} was taken as a number"
