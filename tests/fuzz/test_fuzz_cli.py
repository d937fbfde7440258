"""The same damage through the `quadcosim` command as a user meets it, a few examples each (a
child process per example): exit 0 or 2 (validate: 1 for problems found, run: 1 for a run that
failed, saying so), never a traceback nor the generic "unexpected failure" line, within the
bound, and the temp folder (TMPDIR) the example's own."""

import os
import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.cli_runner import REPO, quadcosim
from tests.fuzz.conftest import EXAMPLE_SECONDS, Blob, examples, sandboxed
from tests.fuzz.mutations import NUMBERS, mutated_archive
from tests.fuzz.seeds import c_loop_ssp
from tests.fuzz.test_fuzz_inputs import ASSIGNMENTS

CLI_SECONDS = 30 + EXAMPLE_SECONDS  # a child's interpreter start and imports, then one example
UNEXPECTED = "(run with --verbose for the trace)"  # the CLI's line for a non-project exception


@pytest.fixture(scope="module")
def c_loop(c_fmus, tmp_path_factory) -> Blob:
    return Blob(c_loop_ssp(c_fmus, tmp_path_factory.mktemp("cli_seed")))


def _untracked() -> set[str]:
    """The files git sees as new in the repository (edits to tracked files are someone's work
    going on beside the tests, not the command's)."""
    status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"],
                            cwd=REPO, capture_output=True, text=True, check=False)
    return {line for line in status.stdout.splitlines() if line.startswith("??")}


def command(folder, *args) -> subprocess.CompletedProcess:
    env = {**os.environ, "TMPDIR": str(folder)}
    before = _untracked()
    result = quadcosim(*args, cwd=folder, env=env, timeout=CLI_SECONDS)
    assert "Traceback" not in result.stderr and UNEXPECTED not in result.stderr, result.stderr
    assert _untracked() == before, "the command left files in the repository"
    return result


@settings(max_examples=examples(3))
@given(data=st.data(), verb=st.sampled_from(["info", "validate"]))
def test_info_and_validate_on_a_mutated_archive(c_loop, fuzz_root, data, verb):
    archive = data.draw(mutated_archive(c_loop).map(Blob), label="archive")
    with sandboxed(fuzz_root) as folder:
        path = folder / "mutated.ssp"
        path.write_bytes(archive)
        result = command(folder, verb, path)
        allowed = (0, 1, 2) if verb == "validate" else (0, 2)
        assert result.returncode in allowed, result
        if result.returncode == 1:
            assert "problem(s)" in result.stdout, result
        if result.returncode == 2:
            assert str(path) in result.stderr or path.name in result.stderr, result.stderr


@settings(max_examples=examples(3))
@given(items=st.lists((ASSIGNMENTS | st.builds("count.increment={}".format, NUMBERS))
                      .filter(lambda item: "\0" not in item),  # no argv holds a NUL
                      min_size=1, max_size=2))
def test_run_with_random_set_values(c_loop, fuzz_root, items):
    with sandboxed(fuzz_root) as folder:
        path = folder / "loop.ssp"
        path.write_bytes(c_loop)
        sets = [arg for item in items for arg in ("--set", item)]
        result = command(folder, "run", path, "--stop-time", "0.02", "--quiet", "--output",
                         folder / "out", *sets)
        assert result.returncode in (0, 1, 2), result
        if result.returncode == 1:
            assert "error: run failed" in result.stderr, result.stderr
