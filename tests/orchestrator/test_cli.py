"""The quadcosim command line, through a subprocess as a user runs it."""

import json
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadcosim.orchestrator.cli.commands import UsageError, parse_assignments, parse_value
from quadcosim.orchestrator.engine.interface import read_interface
from quadcosim.orchestrator.engine.recorder import read_results
from quadcosim.orchestrator.engine.ssp import SSD_NAME, read_ssp, write_ssp
from quadcosim.orchestrator.engine.system import Component, Experiment, System
from quadcosim.orchestrator.studies.scenarios import PAPER
from tests.cli_runner import quadcosim

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("command", ["", "run", "export-ssp", "validate", "info", "study",
                                     "plot"])
def test_help_on_every_command_with_examples(command):
    result = quadcosim(*([command] if command else []), "--help")
    assert result.returncode == 0
    assert "usage: quadcosim" in result.stdout
    if command:
        assert "examples:" in result.stdout


def test_run_writes_results_and_prints_the_metrics_table(fmu_dir, tmp_path):
    result = quadcosim("run", "--controller", "backstepping", "--stop-time", "12",
                       "--fmu-dir", fmu_dir, "--output", tmp_path / "bs")
    assert result.returncode == 0, result.stderr
    assert "paper_backstepping: completed, 12 s simulated" in result.stdout
    assert "position error RMS after 10 s" in result.stdout
    summary = json.loads((tmp_path / "bs" / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == 12_000
    assert summary["settings"]["algorithm"] == "gauss-seidel"
    assert set(summary["components"]) == {"reference", "controller", "plant", "disturbance"}
    assert all(len(c["sha256"]) == 64 and c["guid"] for c in summary["components"].values())
    assert summary["metrics"]["position_error_rms_after_10s_m"] < 0.03
    assert {"python", "fmpy", "pythonfmu", "numpy"} <= set(summary["versions"])
    header = (tmp_path / "bs" / "results.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "plant.x" in header and "controller.Omega2_1" in header


def test_a_run_records_its_settings_as_given(fmu_dir, tmp_path):
    result = quadcosim("run", "--stop-time", "1", "--output-interval", "0.05", "--set",
                       "plant.noise_seed=7", "--fmu-dir", fmu_dir, "--output", tmp_path / "r")
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["settings"] == {"algorithm": "gauss-seidel", "start_time": 0.0,
                                   "stop_time": 1.0, "step": 0.001, "output_interval": 0.05}
    seed = summary["components"]["plant"]["parameters"]["noise_seed"]
    assert seed == 7 and type(seed) is int
    # Every parameter as run too: the given ones, the FMU's start values for the rest.
    for name, component in summary["components"].items():
        face = read_interface(fmu_dir / component["fmu"])
        assert component["parameters_as_run"] == {
            v.name: component["parameters"].get(v.name, v.start_value)
            for v in face.of_causality("parameter")}, name
    plant = summary["components"]["plant"]["parameters_as_run"]
    assert (plant["noise_seed"], plant["Omega2_max"], plant["noise_std_lin"]) == (7, 2.5e6, 0.2)
    data = read_results(tmp_path / "r" / "results.csv")
    np.testing.assert_allclose(data["time"], np.arange(21) * 0.05, rtol=0, atol=1e-12)


def test_export_ssp_then_run_reproduces_the_built_in_loop_exactly(fmu_dir, tmp_path):
    ssp = tmp_path / "loop.ssp"
    exported = quadcosim("export-ssp", "--controller", "idapbc", "--set", "plant.noise_seed=7",
                         "--fmu-dir", fmu_dir, "-o", ssp)
    assert exported.returncode == 0, exported.stderr
    assert read_ssp(ssp).component("plant").parameters["noise_seed"] == 7
    direct = quadcosim("run", "--controller", "idapbc", "--set", "plant.noise_seed=7",
                       "--stop-time", "3", "--fmu-dir", fmu_dir, "--output", tmp_path / "a",
                       "--quiet")
    via_ssp = quadcosim("run", ssp, "--stop-time", "3", "--output", tmp_path / "b", "--quiet")
    assert direct.returncode == 0 and via_ssp.returncode == 0, via_ssp.stderr
    a, b = read_results(tmp_path / "a" / "results.csv"), read_results(
        tmp_path / "b" / "results.csv")
    assert a.dtype.names == b.dtype.names and np.array_equal(a.tolist(), b.tolist())


def test_an_exported_algorithm_is_the_default_of_a_run_of_the_ssp(fmu_dir, tmp_path):
    ssp = tmp_path / "jacobi.ssp"
    exported = quadcosim("export-ssp", "--controller", "backstepping", "--algorithm", "jacobi",
                         "--fmu-dir", fmu_dir, "-o", ssp)
    assert exported.returncode == 0, exported.stderr
    shown = quadcosim("info", ssp)  # what a run of it takes by default
    assert shown.stdout.splitlines()[0].endswith("in steps of 0.001 s, jacobi master")
    for extra, algorithm in ([], "jacobi"), (["--algorithm", "gauss-seidel"], "gauss-seidel"):
        out = tmp_path / algorithm
        run = quadcosim("run", ssp, "--stop-time", "0.1", "--output", out, "--quiet", *extra)
        assert run.returncode == 0, run.stderr
        summary = json.loads((out / "summary.json").read_text())
        assert summary["settings"]["algorithm"] == algorithm


def test_info_of_a_system_prints_its_components_and_connection_table(fmu_dir, tmp_path):
    ssp = tmp_path / "loop.ssp"
    assert quadcosim("export-ssp", "--controller", "idapbc", "--set", "plant.noise_seed=3",
                     "--fmu-dir", fmu_dir, "-o", ssp).returncode == 0
    result = quadcosim("info", ssp)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("paper_idapbc: 4 components, 31 connections, 0 to 100 s")
    assert any(line.split()[:2] == ["plant", "QuadrotorPlant.fmu"] and "noise_seed=3" in line
               for line in lines)
    wiring = [line.split(" -> ") for line in lines if " -> " in line]
    assert len(wiring) == 31
    assert ["plant.theta", "controller.theta"] in [[a.strip(), b] for a, b in wiring]
    assert ["controller.Omega2_1", "plant.Omega2_1"] in [[a.strip(), b] for a, b in wiring]


def test_validate_checks_fmus_and_the_paper_loops(fmu_dir):
    result = quadcosim("validate", "--fmu-dir", fmu_dir)
    assert result.returncode == 0, result.stdout
    fmus = len(list(Path(fmu_dir).glob("*.fmu")))  # the project's, and an example's if built
    assert result.stdout.count("no problems found") == fmus + 2  # every FMU, the two loops


def test_validate_reports_a_corrupt_fmu_first_then_the_loops_made_of_it(fmu_dir, tmp_path):
    for fmu in fmu_dir.glob("*.fmu"):
        (tmp_path / fmu.name).write_bytes(fmu.read_bytes()[:1000 if "Plant" in fmu.name
                                                            else None])
    out = quadcosim("validate", "--fmu-dir", tmp_path).stdout
    assert out.count("QuadrotorPlant.fmu is not a readable FMU") == 3, out
    assert out.index("ReferenceTrajectory.fmu: no problems found") \
        < out.index("paper loop (idapbc): 1 problem(s)") \
        < out.index("paper loop (backstepping): 1 problem(s)")


def test_validate_names_an_fmu_it_cannot_unpack_and_goes_on(fmu_dir, tmp_path):
    source = fmu_dir / "ForcePulses.fmu"
    data = bytearray(source.read_bytes())
    with zipfile.ZipFile(source) as archive:  # one byte of one compressed member flipped
        info = archive.getinfo("resources/pythonfmu/__init__.py")
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    data[start + info.compress_size // 2] ^= 0xFF
    damaged = tmp_path / "ForcePulses.fmu"
    damaged.write_bytes(data)
    result = quadcosim("validate", damaged, source)
    assert result.returncode == 1 and "Traceback" not in result.stdout + result.stderr
    assert f"{damaged}: 1 problem(s)\n  - ForcePulses: cannot unpack ForcePulses.fmu: " \
        in result.stdout
    assert f"{source}: no problems found" in result.stdout


def test_validate_instantiates_an_fmu_given_alone(fmu_dir, tmp_path):
    # fmpy's validation reads the XML only: a slave script that does not compile passed it.
    broken = tmp_path / "QuadrotorPlant.fmu"
    with zipfile.ZipFile(fmu_dir / "QuadrotorPlant.fmu") as src, \
            zipfile.ZipFile(broken, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename.endswith("_plant_dynamics.py"):
                data += b"\ndef broken(:\n"
            dst.writestr(info, data)
    result = quadcosim("validate", broken)
    assert result.returncode == 1 and "Traceback" not in result.stdout + result.stderr
    assert result.stdout.startswith(f"{broken}: 1 problem(s)\n  - QuadrotorPlant: "
                                    "fmi2Instantiate failed: SyntaxError(")


def test_a_temp_folder_a_pythonfmu_would_crash_in_is_refused_by_run_and_validate(fmu_dir,
                                                                                  tmp_path):
    folder = tmp_path / "caf\u00e9"
    folder.mkdir()
    env = {**os.environ, "TMPDIR": str(folder)}
    run = subprocess.run([sys.executable, "-m", "quadcosim", "run", "--stop-time", "0.01",
                          "--output", str(tmp_path / "out")], cwd=REPO, capture_output=True,
                         text=True, timeout=300, env=env)
    assert run.returncode == 2, run.stderr
    assert f"FMUs are unpacked under {folder}, whose path has '\u00e9'" in run.stderr
    assert "Traceback" not in run.stderr
    validate = subprocess.run([sys.executable, "-m", "quadcosim", "validate",
                               str(fmu_dir / "QuadrotorPlant.fmu")], cwd=REPO,
                              capture_output=True, text=True, timeout=300, env=env)
    assert validate.returncode == 1
    assert "QuadrotorPlant.fmu: FMUs are unpacked under" in validate.stdout


def hand_edited_ssd(fmu_dir: Path, folder: Path, controller: str,
                    edits: list[tuple[str, str]]) -> Path:
    """The paper loop exported and unpacked into `folder`, its SystemStructure.ssd edited by
    replacing the first occurrence of each `old` with `new` (each must occur)."""
    ssp = folder / "loop.ssp"
    assert quadcosim("export-ssp", "--controller", controller, "--fmu-dir", fmu_dir, "-o",
                     ssp).returncode == 0
    with zipfile.ZipFile(ssp) as archive:
        archive.extractall(folder / "unzipped")
    ssd = folder / "unzipped" / "SystemStructure.ssd"
    text = ssd.read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    ssd.write_text(text)
    return ssd


def test_validate_reports_every_problem_of_a_hand_edited_system(fmu_dir, tmp_path):
    ssd = hand_edited_ssd(fmu_dir, tmp_path, "idapbc", [
        ('endConnector="z_dot"', 'endConnector="zdot"'),
        ('<ssv:Parameter name="noise_seed">', '<ssv:Parameter name="seed">')])
    result = quadcosim("validate", ssd)
    assert result.returncode == 1
    assert "2 problem(s)" in result.stdout
    assert "controller.zdot: no such variable (did you mean z_dot" in result.stdout
    assert "plant.seed: no such variable" in result.stdout


def test_export_refuses_values_the_fmus_refuse_at_initialization(fmu_dir, tmp_path):
    """An inertia that is not positive definite lies within every declared range, so only the
    plant refuses it: export-ssp takes each FMU through initialization and names the refusal."""
    ssp = tmp_path / "loop.ssp"
    result = quadcosim("export-ssp", "--controller", "idapbc", "--set", "plant.Ixx=-1",
                       "--fmu-dir", fmu_dir, "-o", ssp)
    assert result.returncode == 2, result.stderr
    assert "plant: fmi2ExitInitializationMode returned Error" in result.stderr
    assert "is not positive definite" in result.stderr
    assert "Traceback" not in result.stderr and not ssp.exists()


def test_validate_reports_a_value_an_fmu_refuses_at_initialization(fmu_dir, tmp_path):
    ssd = hand_edited_ssd(fmu_dir, tmp_path, "backstepping", [
        ('<ssv:Parameter name="noise_seed">', '<ssv:Parameter name="Ixx">\n'
         '              <ssv:Real value="-1.0" />\n            </ssv:Parameter>\n'
         '            <ssv:Parameter name="noise_seed">')])
    result = quadcosim("validate", ssd)
    assert result.returncode == 1, result.stdout
    assert "1 problem(s)" in result.stdout
    assert "plant: fmi2ExitInitializationMode returned Error at t = 0 s" in result.stdout
    assert "is not positive definite" in result.stdout


def test_an_excluded_end_is_refused_statically_by_run_export_and_validate(fmu_dir, tmp_path):
    """m = 0 and m_d = 0 are the excluded ends of open ranges, which the FMUs declare: refused
    before any FMU is loaded, nothing written (issue 28: a run failed with one NaN row)."""
    run = quadcosim("run", "--set", "plant.m=0", "--output", tmp_path / "run", fmu_dir=fmu_dir)
    assert run.returncode == 2, run.stderr
    assert "plant.m = 0 is the minimum 0.0 kg, which the FMU excludes (valid: > 0 kg)" in run.stderr
    assert not (tmp_path / "run").exists()
    export = quadcosim("export-ssp", "--set", "controller.m_d=0", "--fmu-dir", fmu_dir,
                       "-o", tmp_path / "loop.ssp")
    assert export.returncode == 2
    assert "controller.m_d = 0 is the minimum 0.0 kg, which the FMU excludes" in export.stderr
    ssd = hand_edited_ssd(fmu_dir, tmp_path, "backstepping", [
        ('<ssv:Parameter name="noise_seed">', '<ssv:Parameter name="m">\n'
         '              <ssv:Real value="0.0" />\n            </ssv:Parameter>\n'
         '            <ssv:Parameter name="noise_seed">')])
    result = quadcosim("validate", ssd)
    assert result.returncode == 1, result.stdout
    assert "1 problem(s)" in result.stdout
    assert "plant.m = 0.0 is the minimum 0.0 kg, which the FMU excludes" in result.stdout


def test_info_prints_the_interface_table(fmu_dir):
    result = quadcosim("info", fmu_dir / "IdaPbcController.fmu")
    assert result.returncode == 0
    assert "IdaPbcController" in result.stdout and "kv_6" in result.stdout
    assert "direct feedthrough: outputs depend on inputs at the same instant" in result.stdout


@pytest.mark.parametrize("args, message", [
    (["run", "--set", "plant.mass=3", "--stop-time", "1"], "plant.mass: no such variable"),
    (["run", "--stop-time", "1", "--step", "0.0015"], "not a whole number"),
    (["run", "--stop-time", "inf"], "experiment needs finite start, stop and step"),
    (["run", "--stop-time", "1", "--output-interval", "0"], "output interval 0.0 s must be"),
    (["run", "--stop-time", "1", "--output-interval", "nan"], "output interval nan s must be"),
    (["run", "--stop-time", "1", "--step", "0.004"], "output interval 0.01 s must be a positive "
     "multiple of the step 0.004 s (nearest: 0.008 or 0.012 s); it is the scenario's "
     "output_interval: choose one with --output-interval"),
    (["run", "--fmu-dir", "nowhere"], "build them there with `python -m quadcosim.fmu_wrappers "
     "build --out nowhere` (`make fmus` builds the default folder, fmus/), or name the folder"),
    (["run", "--scenario", "missing.json"], "scenario file missing.json does not exist"),
    (["info", "nowhere.fmu"], "nowhere.fmu does not exist"),
    (["plot", "nowhere"], "holds no results.csv"),
    (["info", "README.md"], "README.md: info reads an .fmu, .ssp or .ssd file"),
    (["run", "fmus/paper_idapbc.ssp", "--controller", "backstepping"],
     "--controller chooses for the paper loop; fmus/paper_idapbc.ssp runs the components it "
     "holds"),
    (["run", "fmus/paper_idapbc.ssp", "--fmu-dir", "elsewhere"],
     "--fmu-dir chooses for the paper loop; fmus/paper_idapbc.ssp runs the components it holds"),
    (["study", "--set", "controller.dampin=1", "--stop-time", "1"],
     "\n  - backstepping loop: controller.dampin: no such variable"),
    (["study", "--fmu-dir", "README.md"], "--fmu-dir README.md is a file"),
    (["validate", "a.fmu", "README.md", "b.ssp"], "a.fmu, b.ssp: no such file"),
    (["plot", "results/x", "results/x/"], "results/x given more than once"),
])
def test_bad_usage_is_one_clear_line_and_exit_code_2(fmu_dir, args, message):
    if "--fmu-dir" not in args and args[0] in ("run", "study", "export-ssp"):
        args = [*args, "--fmu-dir", str(fmu_dir)]
    result = quadcosim(*args)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr
    assert result.stderr.startswith("error: ")


@pytest.mark.parametrize("args", [["run", "--set", "plantm=3"],
                                  ["run", "--set", "plant.m", "2.0"],  # not a system '2.0'
                                  ["study", "--set", "plant.m"]])
def test_an_assignment_without_its_equals_sign_is_refused_as_the_option_is_read(args):
    result = quadcosim(*args)
    name = args[2]
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert (f"error: argument --set: '{name}': write instance.parameter=value, with '=' and no "
            "spaces around it" in result.stderr)


@pytest.mark.parametrize("content, message", [
    ("time,plant.x\n0,1\n0.01\n", "is not a results.csv of quadcosim run (the number of "
                                    "columns changed"),
    ("time,plant.x\n0,1\n", "lacks the columns plant.y, plant.z,"),
    ("time,a\n", "lacks the columns plant.x,"),
    ("time,plant.x,plant.y,plant.z\n0,1,2\n0.01,1,2\n", "3 values per row under a header of 4 "
                                                         "columns"),
])
def test_plot_names_a_results_file_it_cannot_draw(tmp_path, content, message):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "results.csv").write_text(content)
    result = quadcosim("plot", tmp_path / "run")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith(f"error: {tmp_path / 'run' / 'results.csv'}")
    assert message in result.stderr


@pytest.mark.parametrize("args, message", [
    (["run", "--output", "{file}", "--stop-time", "0.1"], "--output {file} is a file; give a "
                                                         "folder"),
    (["export-ssp", "-o", "{file}/x.ssp"], "-o {file}/x.ssp: give the .ssp file to write, in a "
                                           "folder that exists"),
    (["export-ssp", "-o", "{folder}"], "-o {folder}: give the .ssp file to write"),
    (["export-ssp", "-o", "{folder}/loop.txt"], "-o {folder}/loop.txt: name the archive "
                                                "<name>.ssp"),
    (["export-ssp", "-o", "{folder}/.ssp"], "-o {folder}/.ssp: name the archive <name>.ssp"),
])
def test_an_output_path_that_cannot_be_written_is_named(fmu_dir, tmp_path, args, message):
    names = {"file": tmp_path / "a_file", "folder": tmp_path}
    names["file"].write_text("")
    result = quadcosim(*(a.format(**names) for a in args), "--fmu-dir", fmu_dir)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith(f"error: {message.format(**names)}")


@pytest.mark.parametrize("args", [
    ["run", "--stop-time", "-1"],
    ["run", "--stop-time", "1", "--output-interval", "0.0015"],
    ["run", "--set", "plant.mass=3"],
    ["study", "--stop-time", "1.0005"],
])
def test_a_refused_run_or_study_leaves_no_output_folder(fmu_dir, tmp_path, args):
    result = quadcosim(*args, "--fmu-dir", fmu_dir, "--output", tmp_path / "out" / "deep")
    assert result.returncode == 2 and result.stderr.startswith("error: "), result.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def unwritable(tmp_path) -> Path:
    """A folder no file can be made in: read-only for a user, sysfs' for root (who ignores
    permissions)."""
    if os.geteuid() != 0:
        folder = tmp_path / "read_only"
        folder.mkdir(mode=0o500)
        return folder
    folder = Path("/sys/kernel")
    with open("/proc/mounts") as mounts:
        if not folder.is_dir() or " /sys sysfs " not in mounts.read():
            pytest.skip("no sysfs to stand for a folder root cannot write in")
    return folder


@pytest.mark.parametrize("args, message", [
    (["run", "--stop-time", "0.1", "--output", "{folder}"],
     "cannot write in the output folder {folder}: "),
    (["export-ssp", "-o", "{folder}/x.ssp"], "cannot write -o {folder}/x.ssp: "),
    (["plot", "results/paper/idapbc", "--output", "{folder}"],
     "cannot write in the output folder {folder}: "),
])
def test_a_folder_that_takes_no_file_is_refused_before_anything_runs(fmu_dir, tmp_path,
                                                                     unwritable, args, message):
    if args[0] == "plot":  # a run to draw
        (tmp_path / "run").mkdir()
        (tmp_path / "run" / "results.csv").write_text("time,plant.x\n0,1\n")
        args = ["plot", str(tmp_path / "run"), *args[2:]]
    result = quadcosim(*(a.format(folder=unwritable) for a in args),
                       *([] if args[0] == "plot" else ["--fmu-dir", fmu_dir]))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith(f"error: {message.format(folder=unwritable)}")


def test_a_study_that_cannot_build_its_fmus_names_the_folder(tmp_path, unwritable):
    result = quadcosim("study", "--fmu-dir", unwritable / "fmus", "--stop-time", "0.5",
                       "--output", tmp_path / "out")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert f"error: --fmu-dir {unwritable / 'fmus'}: cannot build the FMUs there: " \
        in result.stderr


@pytest.mark.parametrize("argv, verbose", [
    (["run"], False), (["--verbose", "run"], True), (["run", "--verbose"], True),
    (["--verbose", "info", "x.fmu", "--verbose"], True),
])
def test_verbose_before_or_after_the_command(argv, verbose):
    # After it is where "(run with --verbose for the trace)" sends users.
    from quadcosim.orchestrator.cli.commands import build_parser

    assert build_parser().parse_args(argv).verbose is verbose


def test_a_system_name_gives_one_folder_inside_results():
    from quadcosim.orchestrator.cli.commands import folder_name

    for name in ("../../elsewhere", "a/b", "my loop", ".hidden", ""):
        folder = Path("results") / folder_name(name)
        assert folder.parent == Path("results") and not folder.name.startswith(".")
    assert folder_name("paper_idapbc") == "paper_idapbc"


def test_validate_reports_an_unreadable_system_and_goes_on(fmu_dir, tmp_path):
    broken = tmp_path / "broken.ssp"
    broken.write_text("<not xml")
    result = quadcosim("validate", broken, fmu_dir / "ForcePulses.fmu")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert f"{broken}: 1 problem(s)\n  - {broken}: not an SSP file" in result.stdout
    assert "ForcePulses.fmu: no problems found" in result.stdout


def test_info_columns_never_run_together(fmu_dir):
    result = quadcosim("info", fmu_dir / "IdaPbcController.fmu")
    alpha = next(line for line in result.stdout.splitlines() if line.split()[:1] == ["alpha_d"])
    # the longest start, the declared range, the description
    assert "0.06981317007977318  (-1.5708, 1.5708)  Rotor tilt of the design model" in alpha


def test_an_unknown_controller_is_refused_by_argparse():
    result = quadcosim("run", "--controller", "pid")
    assert result.returncode == 2
    assert "'pid' is neither a built-in controller (backstepping, idapbc) nor an .fmu path" in (
        result.stderr)


def test_a_scenario_of_ones_own_runs_into_its_own_folder_not_the_papers(fmu_dir, tmp_path):
    scenario = json.loads(PAPER.read_text())
    (tmp_path / "mine.json").write_text(json.dumps({**scenario, "name": "mine"}))
    (tmp_path / "copy.json").write_text(json.dumps(scenario))  # still named "paper"
    for args in ([], ["--scenario", "mine.json"], ["--scenario", "copy.json"]):
        result = subprocess.run([sys.executable, "-m", "quadcosim", "run", *args,
                                 "--stop-time", "0.1", "--fmu-dir", str(fmu_dir), "--quiet"],
                                cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == [
        "idapbc", "mine_idapbc", "paper_idapbc"]  # a copy never overwrites the paper's run


@pytest.mark.parametrize("text, value", [
    ("7", 7), ("-3", -3), ("0.5", 0.5), ("1e-3", 1e-3), ("inf", float("inf")),
    ("true", True), ("False", False), (" TRUE ", True), ("x", "x"), ("", ""),
])
def test_a_set_value_is_typed_as_the_fmu_variable_would_take_it(text, value):
    # An Integer parameter (noise_seed, n_substeps) must arrive as int, a Boolean as bool.
    parsed = parse_value(text)
    assert parsed == value and type(parsed) is type(value)


@pytest.mark.parametrize("text", ["0_2", "2_5", "1_000", "\u0663", "\uff11", "infinity",
                                  "1e1_0"])
def test_a_set_value_in_python_only_number_syntax_is_refused(text):
    # float() reads "0_2" as 2.0, "2_5" as 25 and "\u0663" (Arabic-Indic 3) as 3.0.
    with pytest.raises(UsageError, match=re.escape(f"{text!r} is not a number as JSON or XML "
                                                   "write it")):
        parse_value(text)
    with pytest.raises(UsageError, match=re.escape(f"--set 'plant.m={text}'")):
        parse_assignments([f"plant.m={text}"])


def test_set_values_out_of_the_strict_grammar_exit_2(fmu_dir):
    result = quadcosim("run", "--set", "plant.m=0_2", "--stop-time", "0.01", "--fmu-dir",
                       fmu_dir)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith("error: --set 'plant.m=0_2': '0_2' is not a number")


@pytest.fixture(scope="module")
def small_ssp(fmu_dir, tmp_path_factory) -> Path:
    system = System([Component("plant", fmu_dir / "QuadrotorPlant.fmu", {"m": 2.5})], [],
                    Experiment(stop=0.05), name="small")
    return write_ssp(system, tmp_path_factory.mktemp("small") / "small.ssp")


def with_ssd(ssp: Path, path: Path, change) -> Path:
    """A copy of `ssp` whose SystemStructure.ssd is change(text)."""
    with zipfile.ZipFile(ssp) as source, zipfile.ZipFile(path, "w") as target:
        for info in source.infolist():
            data = source.read(info)
            target.writestr(info, change(data.decode()) if info.filename == SSD_NAME else data)
    return path


def test_info_of_an_archive_leaves_no_copy_of_its_fmus(small_ssp, tmp_path):
    temp = tmp_path / "temp"
    temp.mkdir()
    result = subprocess.run([sys.executable, "-m", "quadcosim", "info", str(small_ssp)],
                            cwd=REPO, capture_output=True, text=True, timeout=120,
                            env={**os.environ, "TMPDIR": str(temp)})
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("small: 1 components") and "m=2.5" in result.stdout
    assert not [f for f in temp.rglob("*") if f.is_file()]


def test_validate_refuses_an_unknown_algorithm_as_run_does(small_ssp, tmp_path):
    ssp = with_ssd(small_ssp, tmp_path / "newton.ssp",
                   lambda text: text.replace('algorithm="gauss-seidel"', 'algorithm="newton"'))
    validate = quadcosim("validate", ssp)
    assert validate.returncode == 1
    assert (f"{ssp}: 1 problem(s)\n  - it records the algorithm 'newton', which `quadcosim run` "
            "refuses; valid: gauss-seidel, jacobi") in validate.stdout
    run = quadcosim("run", ssp, "--output", tmp_path / "out", "--quiet")
    assert run.returncode == 2 and "records the algorithm 'newton'" in run.stderr


def test_validate_names_a_damaged_member_and_goes_on(small_ssp, fmu_dir, tmp_path):
    data = bytearray(small_ssp.read_bytes())
    with zipfile.ZipFile(small_ssp) as z:
        info = z.getinfo("resources/QuadrotorPlant.fmu")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    data[start + 500:start + 600] = bytes(100)
    damaged = tmp_path / "damaged.ssp"
    damaged.write_bytes(bytes(data))
    result = quadcosim("validate", damaged, fmu_dir / "ForcePulses.fmu")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert f"  - {damaged}: entry 'resources/QuadrotorPlant.fmu' is damaged (" in result.stdout
    assert "ForcePulses.fmu: no problems found" in result.stdout
    run = quadcosim("run", damaged, "--output", tmp_path / "out", "--quiet")
    assert run.returncode == 2
    assert run.stderr.startswith(f"error: {damaged}: entry 'resources/QuadrotorPlant.fmu' is "
                                 "damaged (")


@pytest.mark.parametrize("make, message", [
    (os.mkfifo, "a FIFO (named pipe), not a regular file"),
    (lambda path: path.with_name("x" * 300 + ".ssp"),
     "the name is too long for the file system (at most 255 bytes per name)"),
])
def test_a_system_file_that_is_no_file_is_named(tmp_path, make, message):
    path = tmp_path / "pipe.ssp"
    path = make(path) or path
    result = quadcosim("run", path, "--quiet")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr == f"error: SSP file {path}: {message}\n"


def test_an_over_long_output_folder_is_named(fmu_dir, tmp_path):
    out = tmp_path / ("o" * 300)
    result = quadcosim("run", "--stop-time", "0.01", "--fmu-dir", fmu_dir, "--output", out)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr == (f"error: cannot create the output folder {out}: the name is too "
                             "long for the file system (at most 255 bytes per name)\n")


def test_a_fifo_given_as_an_fmu_is_named_not_read(fmu_dir, tmp_path):
    # Reading a FIFO blocks until someone writes to it: `info` and `validate` would hang.
    fifo = tmp_path / "Plant.fmu"
    os.mkfifo(fifo)
    info = quadcosim("info", fifo)
    assert info.returncode == 2 and info.stderr == (f"error: {fifo}: a FIFO (named pipe), not "
                                                    "a regular file\n")
    validate = quadcosim("validate", fifo, fmu_dir / "ForcePulses.fmu")
    assert validate.returncode == 1
    assert f"{fifo}: 1 problem(s)\n  - {fifo}: a FIFO (named pipe), not a regular file" in \
        validate.stdout
    assert "ForcePulses.fmu: no problems found" in validate.stdout
