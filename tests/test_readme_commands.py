"""Every command of the README runs as written (issue 28): its shell blocks line by line, in
order, in one fresh folder outside the tree (the results of one command are the input of the
next, as for a reader who follows the page). A command left out is listed below with the
reason, and the list is held to the README, so none is left out silently. The README's Python
block runs in tests/orchestrator/test_docs.py.
"""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
ACTIVATE = "source .venv/bin/activate"  # what it does, PATH first, is done for every command
EXEMPT = {
    "make test": "it is the test suite itself",
    "make demo": "`make fmus` rebuilds fmus/ in place while the other tests read it; its two "
                 "steps, `quadcosim study` and `quadcosim animate`, are README commands run "
                 "here",
    "quadcosim sweep --vary plant.noise_seed=1:8:8 --stop-time 20 --output results/seeds-20s":
        "16 runs of 20 s, too long for the suite; tests/orchestrator/test_sweep_cli.py "
        "runs sweeps with short stop times",
}


def blocks(language: str) -> list[str]:
    """The README's fenced code blocks in `language`, in order."""
    return re.findall(rf"^```{language}\n(.*?)^```", README.read_text(encoding="utf-8"),
                      flags=re.S | re.M)


def shell_commands() -> list[str]:
    """Each command of the shell blocks, its comment removed."""
    commands = []
    for block in blocks("sh"):
        for line in block.splitlines():
            words = shlex.split(line, comments=True)
            if words:
                commands.append(shlex.join(words))
    return commands


def test_every_exemption_is_a_command_of_the_readme():
    commands = shell_commands()
    assert ACTIVATE in commands
    assert set(EXEMPT) <= set(commands), set(EXEMPT) - set(commands)


@pytest.mark.slow
def test_every_readme_command_runs_as_written(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "QUADCOSIM_FMU_DIR"}  # the default
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    ran = []
    for command in shell_commands():
        if command == ACTIVATE or command in EXEMPT:
            continue
        run = subprocess.run(["bash", "-c", command], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=600)
        assert run.returncode == 0, f"{command}\n{run.stdout[-2000:]}\n{run.stderr[-2000:]}"
        ran.append(command)
    assert any(c.startswith("quadcosim study") for c in ran) and len(ran) >= 10
