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
    """Rewrite `fmu` in place with another GUID (FMI 3.0: instantiation token), as an FMU
    built from other sources has."""
    with zipfile.ZipFile(fmu) as src:
        entries = {info.filename: src.read(info) for info in src.infolist()}
    xml = entries["modelDescription.xml"].decode()
    entries["modelDescription.xml"] = re.sub(r'\b(guid|instantiationToken)="[^"]*"',
                                             rf'\1="{guid}"', xml, count=1).encode()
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


OTHER_TOKEN = "{00000000-0000-0000-0000-000000000000}"
LEE = REPO / "examples" / "lee_geometric" / "lee_geometric.py"


@pytest.fixture
def project_fmi3(tmp_path, fmi3_dir, monkeypatch) -> Path:
    """As project_fmus, for the FMI 3.0 set: fmus/fmi3/ of a temp project folder whose FMI 2.0
    set is current, the FMI 3.0 plant's token from other sources."""
    folder = tmp_path / "fmus"
    shutil.copytree(fmi3_dir, folder / "fmi3", ignore=shutil.ignore_patterns("arrays"))
    _with_guid(folder / "fmi3" / "QuadrotorPlant.fmu", OTHER_TOKEN)
    for fmu in (folder / "fmi3").glob("*.fmu"):
        os.utime(fmu, (LONG_AGO, LONG_AGO))
    monkeypatch.setattr(freshness, "project_fmu_dir", lambda: folder)
    return folder


@pytest.mark.parametrize("command", [
    ["run", "--stop-time", "0.1"],
    ["validate"],
    ["sweep", "--vary", "plant.noise_seed=1,2", "--stop-time", "0.1", "--output", "{tmp}/sw"],
])
def test_a_stale_fmu_of_the_fmi3_set_is_refused(command, project_fmi3, tmp_path, capsys,
                                                monkeypatch):
    monkeypatch.chdir(REPO)
    args = [a.replace("{tmp}", str(tmp_path)) for a in command]
    code = run_command([*args, "--fmu-dir", str(project_fmi3), "--fmi", "3"])
    err = capsys.readouterr().err
    assert code == 2
    assert f"{project_fmi3 / 'fmi3' / 'QuadrotorPlant.fmu'}: built from older sources" in err
    assert "run `make fmus`" in err and "IdaPbcController" not in err
    assert not (tmp_path / "sw").exists()


def test_the_fmi3_set_is_judged_by_its_own_tokens(project_fmi3, fmu_dir, fmi3_arrays_dir):
    plant = project_fmi3 / "fmi3" / "QuadrotorPlant.fmu"
    assert freshness.stale_files((project_fmi3 / "fmi3").glob("*.fmu")) == {
        plant: ["QuadrotorPlant"]}
    # An FMI 2.0 GUID is not an FMI 3.0 token: the FMI 2.0 plant's GUID in the FMI 3.0 file
    # is stale; the array variant, built from the same sources, is current.
    _with_guid(plant, _guid_of(fmu_dir / "QuadrotorPlant.fmu"))
    os.utime(plant, (LONG_AGO, LONG_AGO))
    assert freshness.stale_models([plant]) == {plant: ["QuadrotorPlant"]}
    arrays = project_fmi3 / "fmi3" / "arrays"
    shutil.copytree(fmi3_arrays_dir, arrays)
    for fmu in arrays.glob("*.fmu"):
        os.utime(fmu, (LONG_AGO, LONG_AGO))
    assert freshness.stale_files(arrays.glob("*.fmu")) == {}


def _guid_of(fmu: Path) -> str:
    from fmpy import read_model_description

    return read_model_description(str(fmu)).guid


@pytest.fixture(scope="module")
def lee_fmus(tmp_path_factory) -> dict[str, Path]:
    """The example law built as FMI 2.0 and FMI 3.0, as `make fmus` builds it."""
    from quadcosim.fmu_wrappers import build_fmi3
    from quadcosim.fmu_wrappers.catalog import spec_for_file

    out = tmp_path_factory.mktemp("lee")
    return {"2": build.build(spec_for_file(LEE), out),
            "3": build_fmi3.build(spec_for_file(LEE), out / "fmi3")}


@pytest.fixture
def current_project(tmp_path, fmu_dir, monkeypatch) -> Path:
    """As project_fmus, every FMU current."""
    folder = tmp_path / "fmus"
    shutil.copytree(fmu_dir, folder, ignore=shutil.ignore_patterns("*.ssp", "fmi3"))
    for fmu in folder.glob("*.fmu"):
        os.utime(fmu, (LONG_AGO, LONG_AGO))
    monkeypatch.setattr(freshness, "project_fmu_dir", lambda: folder)
    return folder


@pytest.mark.parametrize("version", ["2", "3"])
def test_a_stale_lee_fmu_is_reported_and_refused(version, lee_fmus, current_project, tmp_path,
                                                 capsys, monkeypatch):
    monkeypatch.chdir(REPO)
    project_fmus = current_project
    lee = project_fmus / ("fmi3" if version == "3" else "") / "LeeGeometric.fmu"
    lee.parent.mkdir(exist_ok=True)
    shutil.copy(lee_fmus[version], lee)
    os.utime(lee, (LONG_AGO, LONG_AGO))
    assert freshness.stale_files([lee]) == {}  # old, but built from the current sources
    read_text = Path.read_text  # an edit of the law's source makes its FMU stale
    monkeypatch.setattr(Path, "read_text", lambda self, *args, **kwargs: read_text(
        self, *args, **kwargs) + ("# edited\n" if self == LEE else ""))
    assert freshness.stale_files([lee]) == {lee: ["LeeGeometric"]}
    code = run_command(["run", "--controller", str(lee), "--stop-time", "0.1", "--output",
                        str(tmp_path / "run"), "--fmu-dir", str(project_fmus)])
    err = capsys.readouterr().err
    assert code == 2
    assert f"{lee}: built from older sources than" in err
    assert "examples/lee_geometric/lee_geometric.py now hold: run `make fmus`" in err
    assert "QuadrotorPlant" not in err and not (tmp_path / "run").exists()


def test_a_study_rebuilds_a_stale_lee_fmu_as_the_fmi_version_it_has(lee_fmus,
                                                                   current_project, fmi3_dir):
    from quadcosim.orchestrator.studies.study import ensure_fmus

    lee = current_project / "fmi3" / "LeeGeometric.fmu"
    lee.parent.mkdir()
    shutil.copy(lee_fmus["3"], lee)
    _with_guid(lee, OTHER_TOKEN)
    os.utime(lee, (LONG_AGO, LONG_AGO))
    said = []
    ensure_fmus(fmi3_dir, said.append, "3", given=[lee])
    assert said == [f"building {lee} ..."]
    assert lee.read_bytes() == lee_fmus["3"].read_bytes()  # as make fmus builds it
    assert freshness.stale_files([lee]) == {}


def test_the_study_rebuilds_the_fmi3_set_with_fmi_3_not_the_fmi2_set(project_fmi3, fmi3_dir):
    from quadcosim.orchestrator.studies.study import ensure_fmus

    said = []
    ensure_fmus(project_fmi3 / "fmi3", said.append, "3")
    plant = project_fmi3 / "fmi3" / "QuadrotorPlant.fmu"
    assert said == [f"building {plant} ..."]  # the one stale block, nothing of FMI 2.0
    assert plant.read_bytes() == (fmi3_dir / "QuadrotorPlant.fmu").read_bytes()
    assert not list(project_fmi3.glob("*.fmu"))


def test_the_benchmark_records_fmus_current_by_the_same_check(project_fmi3, fmu_dir):
    from quadcosim.benchmarks.machine import fmus_current

    for fmu in fmu_dir.glob("*.fmu"):
        shutil.copy(fmu, project_fmi3)
    (project_fmi3 / "ForcePulses.fmu").unlink()
    current = fmus_current(project_fmi3)
    assert {name for name, ok in current.items() if not ok} == {"fmi3/QuadrotorPlant",
                                                               "ForcePulses"}
    assert "fmi3/IdaPbcController" in current and "IdaPbcController" in current


def test_the_makefile_builds_what_the_check_knows():
    from quadcosim.orchestrator.studies.scenarios import FMI3_FOLDER

    makefile = (REPO / "Makefile").read_text()
    listed = re.search(r"^EXAMPLE_CONTROLLERS := (.*)$", makefile, re.M).group(1).split()
    assert tuple(listed) == freshness.EXAMPLE_SCRIPTS
    outs = set(re.findall(r"--out (fmus\S*)", makefile))
    assert outs == {f"fmus/{sub}".rstrip("/") for sub in freshness.BUILD_FOLDERS}
    assert FMI3_FOLDER in freshness.BUILD_FOLDERS
