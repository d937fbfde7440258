"""`make fmus` (python -m quadcosim.fmu_wrappers build) leaves an FMU built from the same
sources as it is, and builds it again when a source it bundles changes or it is gone."""

import shutil
from pathlib import Path

from fmpy import read_model_description

from quadcosim.fmu_wrappers import bundle
from quadcosim.fmu_wrappers.__main__ import main

REPO = Path(__file__).resolve().parents[2]
EDITED = "quadcosim.fmu_wrappers.reference"  # a module ReferenceTrajectory bundles


def guid(path) -> str:
    return read_model_description(str(path)).guid


def build(out, capsys, *args) -> str:
    assert main(["build", "--out", str(out), *args]) == 0
    return capsys.readouterr().out


def test_an_fmu_of_the_same_sources_is_left_and_a_changed_source_rebuilds_it(
        fmu_dir, tmp_path, capsys, monkeypatch):
    fmu = tmp_path / "ReferenceTrajectory.fmu"
    shutil.copy2(fmu_dir / fmu.name, fmu)
    before, built_guid = fmu.stat().st_mtime_ns, guid(fmu)
    said = build(tmp_path, capsys, "ReferenceTrajectory")
    assert f"{fmu}: up to date, fmpy validate: no problems" in said
    assert fmu.stat().st_mtime_ns == before  # not rewritten

    source = bundle._source
    monkeypatch.setattr(bundle, "_source", lambda module: source(module) + (
        "\n# an edit\n" if module == EDITED else ""))
    said = build(tmp_path, capsys, "ReferenceTrajectory")
    assert f"{fmu}: built, fmpy validate: no problems" in said
    assert guid(fmu) != built_guid  # the edit is in the archive's digest

    monkeypatch.undo()
    fmu.unlink()  # as after `make clean`
    said = build(tmp_path, capsys, "ReferenceTrajectory")
    assert f"{fmu}: built, fmpy validate: no problems" in said
    assert guid(fmu) == built_guid  # the same sources again: the same GUID


def test_a_slave_script_is_rebuilt_when_it_changes_and_force_builds_anyway(tmp_path, capsys):
    script = tmp_path / "lee_geometric.py"
    shutil.copy2(REPO / "examples" / "lee_geometric" / "lee_geometric.py", script)
    out = tmp_path / "out"
    assert ": built," in build(out, capsys, str(script))
    fmu = out / "LeeGeometric.fmu"
    first = guid(fmu)
    assert ": up to date," in build(out, capsys, str(script))
    assert ": built," in build(out, capsys, "--force", str(script))
    assert guid(fmu) == first
    script.write_text(script.read_text() + "\n# an edit\n")
    assert ": built," in build(out, capsys, str(script))
    assert guid(fmu) != first
