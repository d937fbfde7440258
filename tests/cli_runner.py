"""The `quadcosim` command run as a user runs it: a child process, its output captured."""

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def quadcosim(*args: object, cwd: Path = REPO, fmu_dir: Path | None = None,
              timeout: float = 600, **kwargs) -> subprocess.CompletedProcess:
    """`python -m quadcosim ARGS...` in `cwd`; `fmu_dir` becomes QUADCOSIM_FMU_DIR."""
    env = kwargs.pop("env", None) or dict(os.environ)
    if fmu_dir is not None:
        env["QUADCOSIM_FMU_DIR"] = str(fmu_dir)
    return subprocess.run([sys.executable, "-m", "quadcosim", *map(str, args)], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=timeout, **kwargs)
