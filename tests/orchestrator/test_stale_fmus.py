"""FMUs of the project's build folder older than their sources are refused, with the command that
rebuilds them (issue 28), by every command that runs or checks them; FMUs anywhere else are what
they are. The project's folder is a temp copy here: the repo's fmus/ is never touched."""

import os
import re
import shutil
import zipfile
from pathlib import Path

import pytest

from quadcosim.fmu_wrappers import build, freshness
from quadcosim.orchestrator.cli.commands import run_command

REPO = Path(__file__).resolve().parents[2]
LONG_AGO = 1_000_000_000.0  # 2001: older than any source of this tree


def _with_guid(fmu: Path, guid: str) -> None:
    """Rewrite `fmu` in place with another GUID, as an FMU built from other sources has."""
    with zipfile.ZipFile(fmu) as src:
        entries = {info.filename: src.read(info) for info in src.infolist()}
    xml = entries["modelDescription.xml"].decode()
    entries["modelDescription.xml"] = re.sub(r'guid="[^"]*"', f'guid="{guid}"', xml,
                                             count=1).encode()
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as dst:
        for name, data in entries.items():
            dst.writestr(name, data)


def _with_nested_guid(ssp: Path, fmu_name: str, guid: str, scratch: Path) -> None:
    """Rewrite the FMU `fmu_name` that the SSP holds with another GUID."""
    with zipfile.ZipFile(ssp) as src:
        entries = {info.filename: src.read(info) for info in src.infolist()}
    inner = next(name for name in entries if name.endswith(fmu_name))
    (scratch / fmu_name).write_bytes(entries[inner])
    _with_guid(scratch / fmu_name, guid)
    entries[inner] = (scratch / fmu_name).read_bytes()
    with zipfile.ZipFile(ssp, "w", zipfile.ZIP_DEFLATED) as dst:
        for name, data in entries.items():
            dst.writestr(name, data)


@pytest.fixture
def project_fmus(tmp_path, fmu_dir, monkeypatch) -> Path:
    """A copy of the built FMUs that freshness takes for the project's build folder, dated
    before every source, the plant's built from other sources."""
    folder = tmp_path / "fmus"
    shutil.copytree(fmu_dir, folder, ignore=shutil.ignore_patterns("*.ssp"))
    _with_guid(folder / "QuadrotorPlant.fmu", "{00000000-0000-0000-0000-000000000000}")
    for fmu in folder.glob("*.fmu"):
        os.utime(fmu, (LONG_AGO, LONG_AGO))
    monkeypatch.setattr(freshness, "project_fmu_dir", lambda: folder)
    return folder


@pytest.mark.parametrize("command", [
    ["run", "--stop-time", "0.1"],
    ["export-ssp", "-o", "{tmp}/loop.ssp"],
    ["validate"],
    ["sweep", "--vary", "plant.noise_seed=1,2", "--stop-time", "0.1", "--output", "{tmp}/sw"],
])
def test_a_stale_fmu_of_the_project_is_refused_with_the_command_that_rebuilds(
        command, project_fmus, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(REPO)  # where `make fmus` is the advice
    args = [a.replace("{tmp}", str(tmp_path)) for a in command]
    code = run_command([*args, "--fmu-dir", str(project_fmus)])
    err = capsys.readouterr().err
    assert code == 2
    assert f"{project_fmus / 'QuadrotorPlant.fmu'}: built from older sources" in err
    assert "run `make fmus`" in err
    assert "IdaPbcController" not in err  # the current ones, old as their dates are, pass
    assert not (tmp_path / "loop.ssp").exists() and not (tmp_path / "sw").exists()


def test_a_stale_ssp_of_the_project_names_what_it_holds(project_fmus, fmu_dir, tmp_path,
                                                        capsys, monkeypatch):
    monkeypatch.chdir(REPO)
    ssp = project_fmus / "loop.ssp"
    assert run_command(["export-ssp", "--fmu-dir", str(fmu_dir), "-o", str(ssp)]) == 0
    os.utime(ssp, (LONG_AGO, LONG_AGO))
    assert freshness.stale_files([ssp]) == {}  # old, but the FMUs it holds are current
    _with_nested_guid(ssp, "QuadrotorPlant.fmu", "{00000000-0000-0000-0000-000000000000}",
                      tmp_path)
    os.utime(ssp, (LONG_AGO, LONG_AGO))
    capsys.readouterr()
    assert run_command(["run", str(ssp)]) == 2
    err = capsys.readouterr().err
    assert f"{ssp} (holds QuadrotorPlant): built from older sources" in err
    assert "run `make ssp`" in err


def test_fmus_elsewhere_are_not_checked(project_fmus, tmp_path):
    elsewhere = tmp_path / "mine"
    shutil.copytree(project_fmus, elsewhere)
    assert freshness.stale_files(elsewhere.glob("*.fmu")) == {}
    assert list(freshness.stale_files(project_fmus.glob("*.fmu"))) == [
        project_fmus / "QuadrotorPlant.fmu"]


def test_fmus_newer_than_every_source_cost_no_digest(project_fmus, monkeypatch):
    for fmu in project_fmus.glob("*.fmu"):
        fmu.touch()
    monkeypatch.setattr(build, "expected_guid", lambda spec: pytest.fail("digest computed"))
    assert freshness.stale_files(project_fmus.glob("*.fmu")) == {}
