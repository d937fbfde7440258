"""No silent surprises on the command line (issue 28): what is given is used or refused."""

import pytest

from quadcosim import __version__, advice
from tests.cli_runner import REPO, quadcosim


def test_version_names_the_installed_package():
    run = quadcosim("--version")
    assert run.returncode == 0
    assert run.stdout.strip() == f"quadcosim {__version__}"


def test_a_scenario_with_an_ssp_is_refused_like_a_controller(tmp_path):
    (tmp_path / "mine.json").write_text('{"name": "mine"}')
    (tmp_path / "loop.ssp").write_bytes(b"")
    run = quadcosim("run", tmp_path / "loop.ssp", "--scenario", tmp_path / "mine.json")
    assert run.returncode == 2
    assert "--scenario chooses for the paper loop" in run.stderr
    assert "Traceback" not in run.stderr


def test_a_parameter_set_twice_is_refused_not_silently_the_last():
    run = quadcosim("run", "--stop-time", "1", "--set", "plant.m=2", "--set", "plant.m=3")
    assert run.returncode == 2
    assert "--set plant.m is given twice (2 and 3); give it once" in run.stderr


def test_verbose_shows_what_the_master_does(tmp_path, fmu_dir):
    args = ("run", "--stop-time", "0.05", "--quiet", "--output", tmp_path / "run")
    quiet = quadcosim(*args, fmu_dir=fmu_dir)
    verbose = quadcosim("--verbose", *args, fmu_dir=fmu_dir)
    assert quiet.returncode == verbose.returncode == 0
    assert quiet.stderr == ""
    log = verbose.stderr
    for name, fmu in (("plant", "QuadrotorPlant"), ("controller", "IdaPbcController")):
        assert f"loaded {name}: {(fmu_dir / fmu).resolve()}.fmu, FMI 2.0 co-simulation" in log
        assert f"model {fmu}, GUID {{" in log
    assert ("gauss-seidel master, 4 components, 31 connections, 0 to 0.05 s, step 0.001 s "
            "(50 steps), output interval 0.01 s (every 10 steps)") in log
    # Gauss-Seidel: the controller is set before it is read, the plant after it
    assert ("one exchange, in order: get reference (Real), get plant (Real), get disturbance "
            "(Real), set controller (Real), get controller (Real), set plant (Real)") in log


def test_the_advice_for_missing_fmus_fits_where_the_user_is(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    outside = quadcosim("run", "--stop-time", "0.1", cwd=tmp_path, fmu_dir=empty)
    assert outside.returncode == 2
    assert "give --fmu-dir DIR (or set QUADCOSIM_FMU_DIR=DIR) for a folder of built FMUs" in (
        outside.stderr)
    assert f"or run `make -C {REPO} fmus`" in outside.stderr  # this tree is an editable install
    assert "(run `make fmus`)" not in outside.stderr
    inside = quadcosim("run", "--stop-time", "0.1", cwd=REPO, fmu_dir=empty)
    assert inside.returncode == 2
    assert "do not exist (run `make fmus`)" in inside.stderr
    info = quadcosim("info", "loop.ssp", cwd=tmp_path)
    assert "`quadcosim export-ssp -o FILE.ssp` writes the paper loop's" in info.stderr


def test_an_installed_package_is_told_only_the_fmu_folder(monkeypatch):
    monkeypatch.setattr(advice, "source_tree", lambda: None)
    assert advice.fmu_build_advice() == advice.FMU_FOLDER_ADVICE
    assert "make" not in advice.FMU_FOLDER_ADVICE


def test_a_run_says_it_replaces_an_earlier_runs_results(tmp_path, fmu_dir):
    folder = tmp_path / "run"
    args = ("run", "--stop-time", "0.05", "--output", folder)
    first = quadcosim(*args, fmu_dir=fmu_dir)
    assert first.returncode == 0 and "replaces" not in first.stderr
    (folder / "fig3_path.png").write_bytes(b"")  # what `quadcosim plot` draws there: a run's
    again = quadcosim(*args, fmu_dir=fmu_dir)
    assert again.returncode == 0
    assert (f"note: {folder} holds an earlier run's results.csv and summary.json: this run "
            "replaces them") in again.stderr
    assert "replaces" not in quadcosim(*args, "--quiet", fmu_dir=fmu_dir).stderr


def test_a_folder_of_files_no_run_wrote_is_refused_and_left_alone(tmp_path, fmu_dir):
    folder = tmp_path / "thesis"
    (folder / "chapters").mkdir(parents=True)
    (folder / "notes.txt").write_text("mine")
    run = quadcosim("run", "--stop-time", "0.05", "--output", folder, fmu_dir=fmu_dir)
    assert run.returncode == 2
    assert run.stderr == (f"error: the output folder {folder} holds files no run wrote "
                          "(chapters/, notes.txt); give --output a new or empty folder, or one "
                          "an earlier run wrote (its results are replaced)\n")
    assert sorted(p.name for p in folder.iterdir()) == ["chapters", "notes.txt"]


@pytest.mark.slow
def test_plot_on_a_study_folder_plots_its_runs(tmp_path, fmu_dir):
    study = tmp_path / "study"
    for controller in ("idapbc", "backstepping"):
        run = quadcosim("run", "--controller", controller, "--stop-time", "0.5", "--quiet",
                        "--output", study / controller, fmu_dir=fmu_dir)
        assert run.returncode == 0, run.stderr
    plot = quadcosim("plot", study)
    assert plot.returncode == 0, plot.stderr
    assert f"wrote {study / 'fig3_path.png'}" in plot.stdout  # into the study's folder
    assert (study / "fig5_roll_pitch.png").stat().st_size > 0
    empty = quadcosim("plot", tmp_path / "study" / "idapbc" / "..", tmp_path)
    assert empty.returncode == 2
    assert f"{tmp_path} holds no results.csv, nor do its subfolders" in empty.stderr
