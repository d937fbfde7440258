"""The examples/ controllers pass their own tests, as a user who copies one would run them."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.mark.slow
@pytest.mark.parametrize("test", sorted(EXAMPLES.glob("*/test_*.py")), ids=lambda p: p.parent.name)
def test_example_passes_its_own_tests(test):
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          test.name], cwd=test.parent, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert " passed" in run.stdout and "failed" not in run.stdout


def test_every_example_has_tests():
    folders = [p for p in EXAMPLES.iterdir() if p.is_dir() and not p.name.startswith((".", "_"))]
    assert folders
    for folder in folders:
        assert list(folder.glob("test_*.py")), f"{folder.name} has no tests"
