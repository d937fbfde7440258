"""The SSP reader on hostile or damaged archives (issue 27): it unpacks only what the SSD
references, within stated limits, keeps a bounded cache it checks on use, and refuses bad
input with a message naming the file and the entry."""

import base64
import os
import re
import stat
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from quadcosim.orchestrator.engine import ssp
from quadcosim.orchestrator.engine.ssp import SSD_NAME, SspError, read_ssp, read_ssp_contents
from tests.orchestrator.test_ssp import PLANT, SSD, SSV, bare


@pytest.fixture(autouse=True)
def own_temp(tmp_path, monkeypatch) -> Path:
    """A private temp folder: each test sees only its own extraction cache."""
    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    return temp


@pytest.fixture(scope="module")
def plant_bytes(fmu_dir: Path) -> bytes:
    return (fmu_dir / PLANT).read_bytes()


def archive_of(path: Path, entries: list[tuple[str, bytes | str]] | dict, *,
               link: str | None = None) -> Path:
    """A hand-made archive; `link` names an entry stored as a symbolic link."""
    items = entries.items() if isinstance(entries, dict) else entries
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in items:
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            if name == link:
                info.external_attr = (stat.S_IFLNK | 0o777) << 16
            z.writestr(info, data)
    return path


def good_entries(plant_bytes: bytes) -> dict[str, bytes | str]:
    return {SSD_NAME: SSD, f"resources/{PLANT}": plant_bytes, "resources/plant.ssv": SSV}


def cache(temp: Path) -> Path:
    return next(temp.glob("quadcosim-ssp-*"))


# --- only what the SSD references, bounded ---------------------------------------------------


def test_only_the_referenced_fmus_are_unpacked(tmp_path, own_temp, plant_bytes):
    entries = {**good_entries(plant_bytes), "docs/huge.bin": os.urandom(200_000),
               **{f"junk/{i}": b"" for i in range(200)}}
    system = read_ssp(archive_of(tmp_path / "a.ssp", entries))
    files = [f for f in cache(own_temp).rglob("*") if f.is_file()]
    assert [f.relative_to(f.parents[1]) for f in files] == [Path("resources", PLANT)]
    assert system.components[0].fmu == files[0]
    assert system.component("plant").parameters["m"] == 2.75  # the .ssv read from the archive


def test_too_many_entries_are_refused(tmp_path, own_temp, plant_bytes, monkeypatch):
    monkeypatch.setattr(ssp, "MAX_ENTRIES", 50)  # the check is the same at 10,000: faster
    entries = {**good_entries(plant_bytes),
               **{f"e/{i}": b"" for i in range(ssp.MAX_ENTRIES + 1)}}
    with pytest.raises(SspError, match=rf"{ssp.MAX_ENTRIES + 4} entries, over the limit .*"
                                       rf"MAX_ENTRIES = {ssp.MAX_ENTRIES}"):
        read_ssp(archive_of(tmp_path / "many.ssp", entries))
    assert not [f for f in own_temp.rglob("*") if f.is_file()]


def test_an_ssd_over_the_size_limit_is_refused_before_parsing(tmp_path, monkeypatch):
    parsed = []
    monkeypatch.setattr(ET, "fromstring", lambda *a: parsed.append(a) or ET.XML(*a))
    on_disk = tmp_path / "big.ssd"
    with open(on_disk, "w") as f:
        f.truncate(ssp.MAX_XML_BYTES + 1)  # sparse: no time spent writing it
    with pytest.raises(SspError, match="over the limit for an SSP document"):
        read_ssp(on_disk)
    monkeypatch.setattr(ssp, "MAX_XML_BYTES", 1 << 16)  # the same check, a smaller archive
    comment = base64.b64encode(os.urandom(ssp.MAX_XML_BYTES)).decode()  # does not compress
    big = SSD.replace("<System ", f"<!-- {comment} --><System ")
    path = archive_of(tmp_path / "big.ssp", {SSD_NAME: big})
    with pytest.raises(SspError, match=re.escape(f"{path}: {len(big)} bytes, over the limit "
                                                 f"for an SSP document (MAX_XML_BYTES = ")):
        read_ssp(path)
    assert parsed == []


def test_a_compression_bomb_is_refused(tmp_path, plant_bytes):
    entries = {**good_entries(plant_bytes), f"resources/{PLANT}": bytes(4 << 20)}
    with pytest.raises(SspError, match=re.escape(f"entry 'resources/{PLANT}' expands")) as e:
        read_ssp(archive_of(tmp_path / "bomb.ssp", entries))
    assert f"MAX_RATIO = {ssp.MAX_RATIO}" in str(e.value)


def test_unpacked_size_is_limited(tmp_path, monkeypatch, plant_bytes):
    monkeypatch.setattr(ssp, "MAX_UNPACKED_BYTES", len(plant_bytes) - 1)
    with pytest.raises(SspError, match=f"its FMUs unpack to {len(plant_bytes)} bytes, over the "
                                       "limit"):
        read_ssp(archive_of(tmp_path / "a.ssp", good_entries(plant_bytes)))


def test_the_ssd_is_parsed_once(tmp_path, monkeypatch, plant_bytes):
    parsed = []
    monkeypatch.setattr(ET, "fromstring", lambda data: parsed.append(data[:200]) or ET.XML(data))
    contents = read_ssp_contents(archive_of(tmp_path / "a.ssp", good_entries(plant_bytes)))
    assert contents.algorithm is None
    assert len(parsed) == 2  # the SSD and the one .ssv
    assert b"SystemStructureDescription" in parsed[0] and b"ParameterSet" in parsed[1]


def test_reading_without_unpacking_writes_no_fmu(tmp_path, own_temp, plant_bytes):
    system = read_ssp(archive_of(tmp_path / "a.ssp", good_entries(plant_bytes)), unpack=False)
    assert [c.fmu.name for c in system.components] == [PLANT, PLANT]
    assert not [f for f in own_temp.rglob("*") if f.is_file()]


# --- the cache --------------------------------------------------------------------------------


def test_a_changed_copy_is_unpacked_again(tmp_path, plant_bytes):
    path = archive_of(tmp_path / "a.ssp", good_entries(plant_bytes))
    fmu = read_ssp(path).components[0].fmu
    damaged = bytearray(fmu.read_bytes())
    damaged[len(damaged) // 2] ^= 0xFF  # same size: a size check alone would trust it
    fmu.write_bytes(bytes(damaged))
    assert read_ssp(path).components[0].fmu.read_bytes() == plant_bytes


def test_the_cache_is_keyed_on_content(tmp_path, plant_bytes):
    first = archive_of(tmp_path / "a.ssp", good_entries(plant_bytes))
    same = archive_of(tmp_path / "b.ssp", good_entries(plant_bytes))
    other = archive_of(tmp_path / "c.ssp", {**good_entries(plant_bytes),
                                            "readme.txt": "another archive"})
    folders = {read_ssp(p).components[0].fmu.parents[1] for p in (first, same, other)}
    assert len(folders) == 2


def test_partial_and_orphan_folders_are_cleaned(tmp_path, own_temp, plant_bytes):
    path = archive_of(tmp_path / "a.ssp", good_entries(plant_bytes))
    read_ssp(path)
    root = cache(own_temp)
    dead = root / ".0123456789ab.999999999.x1"  # a killed extraction: no such process
    (dead / "resources").mkdir(parents=True)
    (dead / "resources" / "half.fmu").write_bytes(b"PK")
    stray = root / "stray.txt"
    stray.write_text("not a cache folder")
    old = root / ("f" * 64)
    old.mkdir()
    os.utime(old, (0, 0))  # unused for decades
    live = root / f".abcdefabcdef.{os.getpid()}.x2"  # an extraction going on now
    live.mkdir()
    read_ssp(path)
    assert sorted(p.name for p in root.iterdir()) == sorted(
        [live.name, read_ssp(path).components[0].fmu.parents[1].name])


def test_the_cache_is_capped(tmp_path, own_temp, plant_bytes, monkeypatch):
    monkeypatch.setattr(ssp, "CACHE_MAX_BYTES", len(plant_bytes) + 1)
    monkeypatch.setattr(ssp, "CACHE_KEEP_S", 0)
    first = read_ssp(archive_of(tmp_path / "a.ssp", good_entries(plant_bytes)))
    os.utime(first.components[0].fmu.parents[1], (1, 1))  # used long ago
    second = read_ssp(archive_of(tmp_path / "b.ssp", {**good_entries(plant_bytes),
                                                      "readme.txt": "another"}))
    assert not first.components[0].fmu.exists()
    assert second.components[0].fmu.read_bytes() == plant_bytes


# --- malformed archives: exit 2 with a message naming the file and entry ----------------------


def test_a_symbolic_link_entry_is_refused(tmp_path, plant_bytes):
    entries = {**good_entries(plant_bytes), f"resources/{PLANT}": "/etc/passwd"}
    path = archive_of(tmp_path / "link.ssp", entries, link=f"resources/{PLANT}")
    with pytest.raises(SspError, match=re.escape(
            f"{path}: entry 'resources/{PLANT}' is a symbolic link")):
        read_ssp(path)


def test_a_damaged_member_is_named(tmp_path, plant_bytes):
    path = archive_of(tmp_path / "damaged.ssp", good_entries(plant_bytes))
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(f"resources/{PLANT}")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    data[start + 1000:start + 1100] = bytes(100)  # deflate data garbled
    path.write_bytes(bytes(data))
    with pytest.raises(SspError, match=re.escape(
            f"{path}: entry 'resources/{PLANT}' is damaged (")):
        read_ssp(path)


def test_two_ssd_entries_are_refused(tmp_path, plant_bytes):
    entries = [*good_entries(plant_bytes).items(), (SSD_NAME, SSD.replace("2.75", "9.0"))]
    with pytest.warns(UserWarning, match="Duplicate name"):
        path = archive_of(tmp_path / "two.ssp", entries)
    with pytest.raises(SspError, match=re.escape(f"{path}: 2 entries named '{SSD_NAME}'")):
        read_ssp(path)


def test_a_nul_in_a_source_is_refused(tmp_path, plant_bytes):
    entries = {**good_entries(plant_bytes),
               SSD_NAME: SSD.replace('"resources/QuadrotorPlant.fmu"', '"resources/Q%00.fmu"')}
    path = archive_of(tmp_path / "nul.ssp", entries)
    with pytest.raises(SspError, match=re.escape(
            f"{path}: component 'plant': source 'resources/Q%00.fmu' holds a NUL character")):
        read_ssp(path)


def test_an_over_long_source_name_is_named(tmp_path, fmu_dir):
    long = "x" * 300 + ".fmu"
    ssd = bare(tmp_path, fmu_dir / PLANT, SSD.replace("resources/QuadrotorPlant.fmu", long, 1))
    with pytest.raises(SspError, match=f"source '{long}': the name is too long"):
        read_ssp(ssd)


def test_a_fifo_is_not_a_missing_file(tmp_path):
    fifo = tmp_path / "pipe.ssp"
    os.mkfifo(fifo)
    with pytest.raises(SspError, match=re.escape(f"{fifo}: a FIFO (named pipe), not a regular "
                                                 "file")):
        read_ssp(fifo)
    with pytest.raises(SspError, match=re.escape("/dev/null: a character device")):
        read_ssp(Path("/dev/null"))


# --- strict values ----------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["0_2", "2_5", "\u0663", "1e", ".", "inf", "Infinity",
                                  "0x10", "1.5j", "+-1"])
def test_a_real_in_python_only_syntax_is_refused(tmp_path, fmu_dir, text):
    ssd = bare(tmp_path, fmu_dir / PLANT, SSD.replace('value="2.75"', f'value="{text}"'))
    with pytest.raises(SspError, match=re.escape(f"ssv:Real value {text!r} does not parse "
                                                 "(XML Schema's xs:double)")):
        read_ssp(ssd)


@pytest.mark.parametrize("text, value", [(" 2.5 ", 2.5), ("-1E-3", -1e-3), ("+INF", float("inf")),
                                         ("5.", 5.0), (".5", 0.5)])
def test_xs_double_spellings_are_read(tmp_path, fmu_dir, text, value):
    ssd = bare(tmp_path, fmu_dir / PLANT, SSD.replace('value="2.75"', f'value="{text}"'))
    assert read_ssp(ssd).component("plant").parameters["m"] == value


@pytest.mark.parametrize("text", ["4_0", "\u0664", "1" * 21, "4.0"])
def test_an_integer_in_python_only_syntax_is_refused(tmp_path, fmu_dir, text):
    ssd = bare(tmp_path, fmu_dir / PLANT,
               SSD.replace('<v:Integer value="4"/>', f'<v:Integer value="{text}"/>'))
    with pytest.raises(SspError, match=re.escape(f"ssv:Integer value {text!r} does not parse")):
        read_ssp(ssd)


def test_a_string_for_a_real_is_refused(tmp_path, fmu_dir):
    ssd = bare(tmp_path, fmu_dir / PLANT,
               SSD.replace('<v:Real value="2.75"/>', '<v:String value="2.75"/>'))
    with pytest.raises(SspError, match=re.escape(
            "parameter 'm': ssv:String value '2.75' for a variable the FMU declares Real; "
            "write it as ssv:Real")):
        read_ssp(ssd)


def test_an_unknown_declared_encoding_is_an_xml_error(tmp_path, fmu_dir):
    ssd = bare(tmp_path, fmu_dir / PLANT, SSD.replace('encoding="UTF-8"', 'encoding="UTF-9"'))
    with pytest.raises(SspError, match=re.escape(f"{ssd}: not an SSP file (XML error: unknown "
                                                 "encoding")):
        read_ssp(ssd)


def test_an_archive_needing_an_unknown_zip_version_is_damaged(tmp_path, plant_bytes):
    path = archive_of(tmp_path / "v.ssp", good_entries(plant_bytes))
    data = bytearray(path.read_bytes())
    central = data.index(b"PK\x01\x02")
    data[central + 6:central + 8] = (66).to_bytes(2, "little")  # "needs zip version 6.6"
    path.write_bytes(bytes(data))
    with pytest.raises(SspError, match=re.escape(f"{path}: damaged archive (zip file version "
                                                 "6.6)")):
        read_ssp(path)
