"""A non-Python host: tests/interop/host.c, built here with the system C compiler, loads the
FMUs' shared libraries through the FMI 2.0 C API (dlopen/dlsym, no FMI headers, no fmpy) with
libpython preloaded as docs/importing.md says, and must reproduce fmpy's results for the same
calls, then unload cleanly."""

import math
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from quadcosim.controllers.reference import Reference, ReferenceParameters
from quadcosim.controllers.signals import REFERENCE_SIGNALS
from quadcosim.plant.signals import STATE
from tests.fmi_slave import Slave

pytestmark = pytest.mark.interop
HOST_SOURCE = Path(__file__).with_name("host.c")
H = 1e-3


def libpython() -> Path | None:
    """The running interpreter's shared libpython (what LD_PRELOAD must name), or None for a
    static build."""
    libdir, library = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")
    if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not libdir or not library:
        return None
    path = Path(libdir) / library
    return path if path.is_file() and ".so" in path.name else None


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    if not sys.platform.startswith("linux"):
        pytest.skip("the C host loads binaries/linux64 (Linux only)")
    compiler = next((c for c in (os.environ.get("CC"), "cc", "gcc", "clang")
                     if c and shutil.which(c)), None)
    if compiler is None:
        pytest.skip("no C compiler (cc, gcc or clang) on PATH")
    if libpython() is None:
        pytest.skip(f"{sys.executable} is a static build (no shared libpython to preload), "
                    "so no non-Python host can load these FMUs with it")
    binary = tmp_path_factory.mktemp("c_host") / "fmi2host"
    build = subprocess.run([compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-o", str(binary),
                            str(HOST_SOURCE), "-ldl"], capture_output=True, text=True)
    assert build.returncode == 0, f"{compiler} failed:\n{build.stderr}"
    assert not build.stderr.strip(), f"compiler warnings:\n{build.stderr}"
    return binary


@pytest.fixture(scope="module")
def unzipped(fmu_dir, tmp_path_factory):
    """name -> the FMU unzipped into a folder of its own, once per module."""
    root = tmp_path_factory.mktemp("unzipped")
    folders = {}

    def get(name: str) -> Path:
        if name not in folders:
            folders[name] = root / name
            with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as archive:
                archive.extractall(folders[name])
        return folders[name]

    return get


def run_host(host: Path, fmu: Path, job: str, tmp_path: Path) -> subprocess.CompletedProcess:
    """The host on one job, in an environment with libpython preloaded and no PYTHONPATH (the
    embedded interpreter must find everything inside the FMU)."""
    job_file = tmp_path / "job.txt"
    job_file.write_text(job, encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["LD_PRELOAD"] = str(libpython())
    return subprocess.run([str(host), str(fmu), str(job_file)], capture_output=True, text=True,
                          env=env, timeout=120)


def rows(stdout: str) -> tuple[list[str], np.ndarray]:
    lines = stdout.strip().splitlines()
    assert lines[0].startswith("# time "), stdout[:200]
    return lines[0].split()[2:], np.array([[float(x) for x in line.split()] for line in lines[1:]])


def assert_clean_exit(result: subprocess.CompletedProcess) -> None:
    assert result.returncode == 0, (f"exit status {result.returncode} (negative: killed by "
                                    f"signal {-result.returncode})\n{result.stderr}")
    for sign in ("corrupted", "double free", "Segmentation", "Aborted", "Traceback"):
        assert sign not in result.stderr, result.stderr


def job_text(parameters: dict, inputs: dict, outputs: list[str], steps: int) -> str:
    lines = [f"# written by {Path(__file__).name}", f"step {H!r}", f"steps {steps}"]
    lines += [f"parameter {k} {v!r}" for k, v in parameters.items()]
    lines += [f"input {k} {v!r}" for k, v in inputs.items()]
    lines += [f"output {n}" for n in outputs]
    return "\n".join(lines) + "\n"


def fmpy_rows(fmu: Path, parameters: dict, inputs: dict, outputs: list[str],
              steps: int) -> np.ndarray:
    """The same calls through fmpy (tests/fmi_slave.Slave), same instants t_k = k h."""
    slave = Slave(fmu).start(**parameters)
    try:
        table = [[0.0, *slave.get(*outputs)]]
        for k in range(steps):
            slave.set(**inputs)
            slave.fmu.doStep(k * H, H)
            table.append([(k + 1) * H, *slave.get(*outputs)])
    finally:
        slave.close()
        shutil.rmtree(slave.unzip_dir, ignore_errors=True)
    return np.array(table)


def assert_same(c_rows: np.ndarray, fmpy: np.ndarray) -> None:
    """Bit for bit: the same binary and Python code on the same values (the host prints
    %.17g, which reads back exactly), so any difference is a difference in the calls."""
    assert c_rows.shape == fmpy.shape
    np.testing.assert_array_equal(c_rows, fmpy)


# --- the plant -------------------------------------------------------------------------------

PLANT_PARAMETERS = {"m": 2.5, "noise_std_lin": 0.2, "noise_std_ang": 0.2, "noise_seed": 7}
HOVER = 2.5 * 9.81 / (4 * 9.5e-6)  # Omega^2 per rotor that holds m = 2.5 kg up
PLANT_INPUTS = {"Omega2_1": 1.02 * HOVER, "Omega2_2": 1.0 * HOVER, "Omega2_3": 0.99 * HOVER,
                "Omega2_4": 1.01 * HOVER, "F_dist_x": 0.5, "F_dist_y": -0.25, "F_dist_z": 0.0}
PLANT_OUTPUTS = [*STATE, "E", "Omega2_applied_1", "saturated", "saturated_steps"]


def test_plant_trajectory_equals_fmpys(host, unzipped, fmu_dir, tmp_path):
    """1 s of QuadrotorPlant under constant, slightly unequal rotor commands, a disturbance and
    seeded noise: the C host's trajectory is fmpy's."""
    steps = 1000
    job = job_text(PLANT_PARAMETERS, PLANT_INPUTS, PLANT_OUTPUTS, steps)
    result = run_host(host, unzipped("QuadrotorPlant"), job, tmp_path)
    assert_clean_exit(result)
    names, c_rows = rows(result.stdout)
    assert names == PLANT_OUTPUTS
    expected = fmpy_rows(fmu_dir / "QuadrotorPlant.fmu", PLANT_PARAMETERS, PLANT_INPUTS,
                         PLANT_OUTPUTS, steps)
    assert_same(c_rows, expected)
    assert np.all(np.diff(c_rows[:, 0]) > 0) and c_rows[-1, 0] == pytest.approx(1.0)
    assert abs(c_rows[-1, 1 + STATE.index("phi")]) > 1e-3  # it did fly, and tilt


# --- a controller ----------------------------------------------------------------------------


def mid_flight_inputs() -> dict[str, float]:
    """The paper helix's reference at t = 10 s and a state near it (a few cm, cm/s, degrees and
    deg/s off), as the controller's 24 inputs."""
    ref = dict(zip(REFERENCE_SIGNALS, Reference(ReferenceParameters(path=0)).at(10.0),
                   strict=True))
    on_path = {"x": ref["x_ref"], "y": ref["y_ref"], "z": ref["z_ref"], "psi": ref["psi_ref"],
               "x_dot": ref["x_ref_dot"], "y_dot": ref["y_ref_dot"], "z_dot": ref["z_ref_dot"],
               "psi_dot": ref["psi_ref_dot"]}
    offsets = (0.03, -0.02, 0.05, math.radians(2), math.radians(-1.5), math.radians(3),
               0.02, -0.01, 0.03, math.radians(4), math.radians(-2), math.radians(1))
    state = {n: on_path.get(n, 0.0) + d for n, d in zip(STATE, offsets, strict=True)}
    return {**state, **ref}


CONTROLLER_OUTPUTS = ["Omega2_1", "Omega2_2", "Omega2_3", "Omega2_4", "H_d"]


def test_idapbc_commands_equal_fmpys(host, unzipped, fmu_dir, tmp_path):
    """IdaPbcController with its 24 inputs at a mid-flight state and reference and one gain
    changed (so parameters are seen to arrive): the C host's commands and H_d are fmpy's."""
    inputs = mid_flight_inputs()
    parameters = {"kp_3": 40.0, "damping": 1}
    job = job_text(parameters, inputs, CONTROLLER_OUTPUTS, 20)
    result = run_host(host, unzipped("IdaPbcController"), job, tmp_path)
    assert_clean_exit(result)
    names, c_rows = rows(result.stdout)
    assert names == CONTROLLER_OUTPUTS
    expected = fmpy_rows(fmu_dir / "IdaPbcController.fmu", parameters, inputs,
                         CONTROLLER_OUTPUTS, 20)
    # After initialization the inputs are still their start values (zeros); from the first
    # step on they are the mid-flight values, and the memoryless outputs stay constant.
    assert_same(c_rows, expected)
    assert np.all(c_rows[2:, 1:] == c_rows[1, 1:])
    assert c_rows[1, 1:5].min() > 1e5 and c_rows[1, 5] > 0  # near-hover commands, H_d > 0
    default = fmpy_rows(fmu_dir / "IdaPbcController.fmu", {}, inputs, CONTROLLER_OUTPUTS, 1)
    assert not np.array_equal(default[1, 1:], c_rows[1, 1:])  # the parameters mattered


# --- failures and the host's own checks ------------------------------------------------------


def test_an_fmu_error_reaches_the_logger_and_the_host_still_unloads(host, unzipped, tmp_path):
    """A bad parameter: fmi2ExitInitializationMode fails, the FMU's message arrives through the
    logger callback on stderr, the host frees the instance, unloads and exits 1 (no crash)."""
    job = job_text({"m": -1.0}, {}, ["x"], 5)
    result = run_host(host, unzipped("QuadrotorPlant"), job, tmp_path)
    assert result.returncode == 1, result.stderr
    assert "m = -1.0" in result.stderr and "[host] Error" in result.stderr, result.stderr
    assert "fmi2ExitInitializationMode returned" in result.stderr
    assert result.stdout == ""


def test_the_host_rejects_unknown_variables(host, unzipped, tmp_path):
    result = run_host(host, unzipped("ForcePulses"), "output F_w\n", tmp_path)
    assert result.returncode == 2
    assert "the FMU has no variable F_w" in result.stderr


def test_every_fmu_loads_steps_and_unloads_in_the_c_host(host, unzipped, fmu_dir, tmp_path):
    """All five, default parameters, 100 steps, every output: exit 0 and fmpy's numbers."""
    for fmu in sorted(fmu_dir.glob("*.fmu")):
        outputs = [v.name for v in read_model_description(str(fmu)).modelVariables
                   if v.causality == "output"]
        result = run_host(host, unzipped(fmu.stem), job_text({}, {}, outputs, 100), tmp_path)
        assert_clean_exit(result)
        assert_same(rows(result.stdout)[1], fmpy_rows(fmu, {}, {}, outputs, 100))


def test_the_job_of_the_importing_page_prints_what_the_page_says(host, unzipped, tmp_path):
    text = (Path(__file__).resolve().parents[2] / "docs" / "importing.md").read_text()
    job = re.search(r"cat > \$T/plant_job.txt <<'EOF'\n(.*?\n)EOF\n", text, re.S).group(1)
    starts = re.search(r"starts\n\n```\n(.*?)\n```", text, re.S).group(1).splitlines()
    ends = re.search(r"and ends `([^`]*)`", text).group(1)
    result = run_host(host, unzipped("QuadrotorPlant"), job, tmp_path)
    assert_clean_exit(result)
    lines = result.stdout.strip().splitlines()
    assert lines[:len(starts)] == starts and lines[-1] == ends  # digit for digit, as quoted
