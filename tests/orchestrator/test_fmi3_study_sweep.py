"""`quadcosim study` and `quadcosim sweep` with `--fmi 3`: the FMI 3.0 set gives the FMI 2.0
set's metrics exactly (the loop is the same bit for bit), sweep.json says which version ran,
and a resume with the other version is refused."""

import json
import shutil
from pathlib import Path

import pytest
from fmpy import read_model_description

from quadcosim.orchestrator.cli.commands import run_command
from quadcosim.orchestrator.studies.sweep.results import read_rows
from tests.cli_runner import quadcosim

VOLATILE = ("wall_time_s", "real_time_factor")  # the only entries that may differ run to run
STOP = "4.5"  # short, but past the first force pulse (at 4 s): its response is a metric too
SWEEP = ("--controller", "idapbc", "--vary", "plant.noise_seed=1,2", "--stop-time", STOP,
         "--workers", "1", "--no-report")


@pytest.fixture(scope="module")
def both_sets(fmu_dir, fmi3_dir, tmp_path_factory) -> Path:
    """One FMU folder holding the FMI 2.0 set and, in fmi3/, the FMI 3.0 set, as make fmus
    leaves them (the session's builds may live in two temp folders)."""
    if fmi3_dir == fmu_dir / "fmi3":
        return fmu_dir
    folder = tmp_path_factory.mktemp("both") / "fmus"
    shutil.copytree(fmu_dir, folder, ignore=shutil.ignore_patterns("fmi3", "*.ssp"))
    shutil.copytree(fmi3_dir, folder / "fmi3", ignore=shutil.ignore_patterns("arrays"))
    return folder


def without_volatile(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in VOLATILE}


@pytest.fixture(scope="module")
def studies(both_sets, tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("studies")
    for version in ("2", "3"):
        done = quadcosim("study", "--fmu-dir", both_sets, "--fmi", version, "--stop-time",
                         STOP, "--quiet", "--output", out / version)
        assert done.returncode == 0, done.stderr
        assert "building" not in done.stdout  # the sets are current: nothing rebuilt
    return {version: out / version for version in ("2", "3")}


@pytest.mark.slow
def test_study_fmi3_gives_the_fmi2_studys_metrics_exactly(studies, both_sets):
    tables = {v: json.loads((folder / "table.json").read_text())
              for v, folder in studies.items()}
    assert set(tables["3"]) == {"idapbc", "backstepping"}
    for law in ("idapbc", "backstepping"):
        assert without_volatile(tables["3"][law]) == without_volatile(tables["2"][law])
        assert tables["3"][law]["position_error_rms_m"] > 0  # a metric, not two empty cells
        assert [p["time_s"] for p in tables["3"][law]["pulses"]] == [4.0]
        summaries = {v: json.loads((folder / law / "summary.json").read_text())
                     for v, folder in studies.items()}
        assert summaries["3"]["metrics"] == summaries["2"]["metrics"]
        assert summaries["3"]["end_time"] == float(STOP)
        # The FMI 3.0 study ran the FMI 3.0 set: each component's token is its file's.
        for name, component in summaries["3"]["components"].items():
            fmu = read_model_description(str(both_sets / "fmi3" / component["fmu"]))
            assert fmu.fmiVersion == "3.0" and component["guid"] == fmu.guid, name
            assert component["guid"] != summaries["2"]["components"][name]["guid"], name


@pytest.fixture(scope="module")
def sweeps(both_sets, tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("sweeps")
    for version in ("2", "3"):
        done = quadcosim("sweep", *SWEEP, "--fmu-dir", both_sets, "--fmi", version,
                         "--output", out / version)
        assert done.returncode == 0, done.stderr
    return {version: out / version for version in ("2", "3")}


@pytest.mark.slow
def test_sweep_fmi3_writes_the_fmi2_sweeps_metric_columns_exactly(sweeps):
    (columns, rows2), (columns3, rows3) = (read_rows(sweeps[v] / "runs.csv") for v in "23")
    assert columns3 == columns and len(rows3) == len(rows2) == 2
    assert [r["status"] for r in rows3] == ["completed", "completed"]
    assert rows3 == rows2  # every cell, metrics included, as the FMI 2.0 sweep wrote it
    assert rows3[0]["position_error_rms_m"] != rows3[1][
        "position_error_rms_m"]  # two noise seeds: two runs, not one twice
    assert (sweeps["3"] / "runs.csv").read_bytes() == (sweeps["2"] / "runs.csv").read_bytes()


@pytest.mark.slow
def test_sweep_json_says_which_fmi_version_ran(sweeps, both_sets):
    records = {v: json.loads((sweeps[v] / "sweep.json").read_text()) for v in "23"}
    assert records["2"]["fmi_version"] == "2.0" and records["3"]["fmi_version"] == "3.0"
    assert records["3"]["fmu_dir"] == str((both_sets / "fmi3").resolve())
    assert records["3"]["fmu_sha256"] != records["2"]["fmu_sha256"]


@pytest.mark.slow
@pytest.mark.parametrize("started, resumed, advice", [
    ("2", "3", "it ran FMI 2.0 FMUs, these are FMI 3.0: resume without --fmi 3"),
    ("3", "2", "it ran FMI 3.0 FMUs, these are FMI 2.0: resume with --fmi 3"),
])
def test_a_resume_with_the_other_fmi_version_is_refused(sweeps, both_sets, started, resumed,
                                                        advice, capsys):
    before = (sweeps[started] / "runs.csv").read_bytes()
    record = (sweeps[started] / "sweep.json").read_bytes()
    for spec in ((), SWEEP):  # the spec recorded, and the same spec given again
        code = run_command(["sweep", *spec, "--resume", "--fmu-dir", str(both_sets), "--fmi",
                            resumed, "--output", str(sweeps[started])])
        error = capsys.readouterr().err
        assert code == 2 and "Traceback" not in error
        assert "differ from those" in error and advice in error
    assert (sweeps[started] / "runs.csv").read_bytes() == before  # nothing ran
    assert (sweeps[started] / "sweep.json").read_bytes() == record
