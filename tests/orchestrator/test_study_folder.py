"""A study folder is its table's runs: their order, and what an earlier study left there."""

import json
from pathlib import Path

from quadcosim.orchestrator.studies.plots import FIGURES
from quadcosim.orchestrator.studies.run_folder import study_leftovers, study_runs
from quadcosim.orchestrator.studies.study import run_study


def fake_run(folder: Path, *drawings: str) -> Path:
    folder.mkdir(parents=True)
    (folder / "results.csv").write_text("time\n0\n")
    (folder / "summary.json").write_text("{}")
    for name in drawings:
        (folder / name).write_bytes(b"drawn")
    return folder


def fake_study(folder: Path, runs: list[str]) -> None:
    for name in runs:
        fake_run(folder / name)
    (folder / "table.json").write_text(json.dumps({name: {} for name in runs}))


def test_a_study_folder_gives_its_tabled_runs_in_the_tables_order(tmp_path):
    fake_study(tmp_path, ["idapbc", "backstepping"])
    fake_run(tmp_path / "LeeGeometric")  # not in the table: another study's, or a stray run
    assert study_runs(tmp_path) == [tmp_path / "idapbc", tmp_path / "backstepping"]


def test_without_a_table_its_runs_go_in_name_order(tmp_path):
    for name in ("idapbc", "backstepping", "LeeGeometric"):
        fake_run(tmp_path / name)
    assert study_runs(tmp_path) == [tmp_path / n for n in ("LeeGeometric", "backstepping",
                                                           "idapbc")]
    (tmp_path / "table.json").write_text("not json")
    assert len(study_runs(tmp_path)) == 3


def test_a_table_naming_paths_outside_the_folder_is_not_followed(tmp_path):
    outside = fake_run(tmp_path / "elsewhere")
    study = tmp_path / "study"
    fake_run(study / "idapbc")
    (study / "table.json").write_text(json.dumps({"../elsewhere": {}, str(outside): {},
                                                  "idapbc": {}}))
    assert study_runs(study) == [study / "idapbc"]


def test_a_study_removes_what_an_earlier_study_left_that_it_does_not_make(fmu_dir, tmp_path,
                                                                          capsys):
    fake_study(tmp_path, ["idapbc", "backstepping", "LeeGeometric"])
    (tmp_path / "flight.gif").write_bytes(b"GIF89a")
    (tmp_path / "LeeGeometric" / "fig3_path.png").write_bytes(b"drawn")
    mine = fake_run(tmp_path / "mine")
    (mine / "notes.txt").write_text("a file no run wrote: the folder is left alone")
    (tmp_path / "README.txt").write_text("left alone")
    run_study(fmu_dir=fmu_dir, out_dir=tmp_path, stop=0.5, progress=False,
              echo=lambda _: None)
    err = capsys.readouterr().err
    assert (f"note: {tmp_path} holds an earlier study's LeeGeometric/, flight.gif, not "
            "part of this study: removed") in err
    assert not (tmp_path / "LeeGeometric").exists() and not (tmp_path / "flight.gif").exists()
    assert (mine / "notes.txt").is_file() and (tmp_path / "README.txt").is_file()
    assert list(json.loads((tmp_path / "table.json").read_text())) == ["idapbc", "backstepping"]
    assert study_runs(tmp_path) == [tmp_path / "idapbc", tmp_path / "backstepping"]


def test_a_study_over_its_own_earlier_runs_and_figures_leaves_nothing_over(tmp_path):
    fake_study(tmp_path, ["idapbc", "backstepping"])
    (tmp_path / "idapbc" / "flight.gif").write_bytes(b"drawn")  # in a run of this study
    for name in FIGURES:
        (tmp_path / name).write_bytes(b"drawn")  # redrawn by the study
    assert study_leftovers(tmp_path, ["idapbc", "backstepping"], FIGURES) == []
    assert study_leftovers(tmp_path / "missing", ["idapbc"], FIGURES) == []
