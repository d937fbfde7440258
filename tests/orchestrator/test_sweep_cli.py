"""`quadcosim sweep` on the command line: every refusal is one message and exit 2, before
any cluster starts or any file is written."""

import json

import pytest

from quadcosim.orchestrator.cli.commands import run_command


def sweep(*args: str) -> int:
    return run_command(["sweep", *args])


def test_bad_varies_and_options_are_listed_together(tmp_path, capsys):
    out = tmp_path / "out"
    code = sweep("--vary", "plant.mass=1,2", "--vary", "plant.m=-1", "--vary", "plant.x0=0:1:0",
                 "--workers", "0", "--timeout", "-1", "--output", str(out))
    error = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in error and error.startswith("error: the sweep cannot run")
    for expected in ("--workers 0", "--timeout -1", "plant.mass is not a parameter",
                     "plant.m = -1 is below the minimum", "plant.x0 is an empty dimension"):
        assert expected in error, expected
    assert not out.exists()


def test_malformed_vary_and_unknown_controller_gain(tmp_path, capsys):
    with pytest.raises(SystemExit) as refused:  # by argparse, as the option is read
        sweep("--vary", "m=1", "--output", str(tmp_path / "a"))
    assert refused.value.code == 2
    assert "argument --vary: 'm=1': write instance.parameter=value" in capsys.readouterr().err
    assert sweep("--controller", "idapbc", "--vary", "controller.c_7=1,2", "--output",
                 str(tmp_path / "b")) == 2
    assert "it is backstepping's" in capsys.readouterr().err


def test_too_many_runs_need_yes_large(tmp_path, capsys):
    code = sweep("--vary", "plant.x0=0:1:400", "--vary", "plant.y0=0:1:400", "--output",
                 str(tmp_path / "big"))
    assert code == 2 and "320,000 runs, more than the limit of 100,000" in capsys.readouterr().err


def test_spec_file_problems_and_an_earlier_sweep(tmp_path, capsys):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"grid": {"plant.m": [2.0]}, "random": [{"samples": 2}]}))
    assert sweep(str(spec), "--vary", "plant.m=2.5", "--output", str(tmp_path / "o")) == 2
    error = capsys.readouterr().err
    assert "plant.m is in the spec file's grid and given by --vary" in error
    out = tmp_path / "earlier"
    out.mkdir()
    (out / "runs.csv").write_text("run_id\n")
    assert sweep("--controller", "idapbc", "--vary", "plant.m=2", "--output", str(out)) == 2
    assert "holds a sweep already" in capsys.readouterr().err


def test_an_output_folder_that_cannot_be_made(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code = sweep("--controller", "idapbc", "--vary", "plant.m=2", "--output",
                 str(blocker / "sub"))
    assert code == 2 and "cannot make the output folder" in capsys.readouterr().err


def test_resume_of_a_folder_holding_no_sweep_is_refused(tmp_path, capsys):
    """A mistyped --output with --resume alone would start a default sweep there."""
    assert sweep("--resume", "--output", str(tmp_path / "typo")) == 2
    assert "holds no sweep to resume (no sweep.json)" in capsys.readouterr().err
    assert not (tmp_path / "typo").exists()


def test_ranges_and_numbers_are_read_strictly(tmp_path, capsys):
    assert sweep("--vary", "plant.m=2:3", "--vary", "plant.z0=1_0,2", "--vary",
                 "plant.mass=1", "--output", str(tmp_path / "o")) == 2
    error = capsys.readouterr().err
    assert "a range is start:stop:count, three fields; '2:3' has 2" in error
    assert "'1_0' is not a number as JSON or XML write it" in error
    assert sweep("--vary", "plant.kq=1", "--output", str(tmp_path / "o")) == 2
    assert "plant.kq is not a parameter of QuadrotorPlant.fmu; valid: Ixx, " in (
        capsys.readouterr().err)
