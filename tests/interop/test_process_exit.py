"""A Python process that ran a quadcosim FMU ends without touching freed memory.

pythonfmu 0.7's export library frees its interpreter state in the C++ static destructors and
then decrements a count inside the freed block from its ELF destructor, whenever the process
exits with the library loaded (fmu_wrappers.pythonfmu_exit). Before the FMUs released that state
from Python's atexit, valgrind reported the access on every such exit and glibc aborted now and
then ("corrupted double-linked list", exit -6, after the docs' fmpy.ssp example in CI)."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from quadcosim.fmu_wrappers import pythonfmu_exit

pytestmark = pytest.mark.interop
BARE_HOST = Path(__file__).resolve().parents[1] / "bare_host.py"


def test_valgrind_sees_no_invalid_access_in_an_fmu_library_at_exit(fmu_dir, tmp_path):
    if not sys.platform.startswith("linux"):
        pytest.skip("the FMUs carry binaries/linux64 only")
    if shutil.which("valgrind") is None:
        pytest.skip("valgrind is not installed")
    # The standard-library host keeps the library loaded to the end, as fmpy does with the first
    # FMU library of a process; it imports no numpy, which keeps valgrind's run short (~15 s).
    job = {"fmu": str(fmu_dir / "ReferenceTrajectory.fmu"), "parameters": {}, "inputs": {},
           "steps": 3, "step": 1e-3, "outputs": ["x_ref"]}
    (tmp_path / "job.json").write_text(json.dumps(job))
    env = {**os.environ, "PYTHONMALLOC": "malloc", "TMPDIR": str(tmp_path)}
    run = subprocess.run(["valgrind", "--error-limit=no", sys.executable, str(BARE_HOST),
                          str(tmp_path / "job.json")],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    assert len(json.loads(run.stdout)["rows"]) == 3
    # One valgrind record per blank-line-separated block of its "==pid==" lines.
    records = re.split(r"\n==\d+== \n", run.stderr)
    in_fmu = [r for r in records if re.search(r"Invalid (read|write|free)", r)
              and "binaries/linux64" in r]
    assert not in_fmu, in_fmu[0]


@pytest.fixture
def registered(monkeypatch):
    """What release_state_at_exit hands to atexit, with a fresh registry."""
    calls: list[str] = []
    monkeypatch.setattr(pythonfmu_exit, "_registered", set())
    monkeypatch.setattr(pythonfmu_exit.atexit, "register",
                        lambda _release, library: calls.append(library))
    monkeypatch.setattr(pythonfmu_exit.sys, "platform", "linux")
    return calls


def test_the_release_is_registered_once_per_library(registered, monkeypatch):
    monkeypatch.setattr(pythonfmu_exit.sys, "orig_argv", ["python", "run.py"], raising=False)
    for _ in range(3):
        pythonfmu_exit.release_state_at_exit("/tmp/x/resources", "QuadrotorPlant")
    pythonfmu_exit.release_state_at_exit("/tmp/y/resources", "QuadrotorPlant")
    assert registered == ["/tmp/x/binaries/linux64/QuadrotorPlant.so",
                          "/tmp/y/binaries/linux64/QuadrotorPlant.so"]


def test_no_release_where_pythonfmu_started_the_interpreter(registered, monkeypatch):
    # An embedding C host (tests/interop/host.c): Py_Initialize leaves orig_argv empty, and
    # Python's atexit would run inside pythonfmu's own release of the state.
    monkeypatch.setattr(pythonfmu_exit.sys, "orig_argv", [], raising=False)
    pythonfmu_exit.release_state_at_exit("/tmp/x/resources", "QuadrotorPlant")
    assert registered == []


def test_no_release_without_a_resources_folder(registered, monkeypatch):
    monkeypatch.setattr(pythonfmu_exit.sys, "orig_argv", ["python"], raising=False)
    pythonfmu_exit.release_state_at_exit(None, "QuadrotorPlant")
    assert registered == []


def test_the_release_skips_a_library_the_host_unloaded(tmp_path):
    pythonfmu_exit._release(str(tmp_path / "binaries" / "linux64" / "Gone.so"))  # no error
