"""`--fmi 3` on the command line: the paper loop's FMI 3.0 set for run, export-ssp and validate;
info on an FMI 3.0 FMU."""

from tests.cli_runner import quadcosim


def test_run_fmi3_writes_the_fmi2_runs_results_byte_for_byte(fmu_dir, fmi3_dir, tmp_path):
    runs = {}
    for version, options in (("2", ["--fmu-dir", fmu_dir]),
                             ("3", ["--fmu-dir", fmi3_dir.parent, "--fmi", "3"])):
        out = tmp_path / f"fmi{version}"
        done = quadcosim("run", *options, "--stop-time", "0.5", "--output", out, "--quiet")
        assert done.returncode == 0, done.stderr
        runs[version] = (out / "results.csv").read_bytes()
    assert runs["3"] == runs["2"]
    assert runs["3"].count(b"\n") == 52  # the header and the rows at 0, 0.01, ..., 0.5


def test_export_ssp_fmi3_holds_the_fmi3_fmus_and_runs(fmi3_dir, tmp_path):
    ssp = tmp_path / "loop3.ssp"
    done = quadcosim("export-ssp", "--fmu-dir", fmi3_dir.parent, "--fmi", "3", "-o", ssp)
    assert done.returncode == 0, done.stderr
    assert "note: FMI 3.0 FMUs (reference, controller, plant, disturbance): libcosim" in done.stdout
    info = quadcosim("info", ssp)
    assert info.returncode == 0 and "4 components, 31 connections" in info.stdout
    run = quadcosim("run", ssp, "--stop-time", "0.1", "--output", tmp_path / "run", "--quiet")
    assert run.returncode == 0, run.stderr


def test_fmi3_with_a_system_file_is_refused_by_name(tmp_path):
    done = quadcosim("run", tmp_path / "loop.ssp", "--fmi", "3")
    assert done.returncode == 2
    assert "--fmi chooses for the paper loop" in done.stderr
    assert "Traceback" not in done.stderr


def test_info_names_the_fmi_version_and_the_token(fmi3_dir):
    done = quadcosim("info", fmi3_dir / "ForcePulses.fmu")
    assert done.returncode == 0, done.stderr
    first = done.stdout.splitlines()[0]
    assert first.startswith("ForcePulses  FMI 3.0, token {")
    assert "F_x" in done.stdout and "amplitude" in done.stdout


def test_build_fmi3_makes_an_fmi3_fmu_of_a_users_slave_script(tmp_path):
    from fmpy import read_model_description

    from tests.cli_runner import REPO

    script = REPO / "examples" / "lee_geometric" / "lee_geometric.py"
    done = quadcosim("build", "--fmi", "3", script, "-o", tmp_path)
    assert done.returncode == 0, done.stderr
    assert "LeeGeometric.fmu: built, fmpy validate: no problems" in done.stdout
    md = read_model_description(str(tmp_path / "LeeGeometric.fmu"))
    assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == "LeeGeometric"
