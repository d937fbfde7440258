"""What every part of the benchmark shares: where it lives, what it runs, how it logs."""

import time
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent  # benchmarks/: the committed results files
REPO = PACKAGE_DIR.parent
CONTROLLERS = ("idapbc", "backstepping")
EQUAL = 1e-9  # the end states of runs of the same algorithm must agree to this
PARTIAL_RESULTS = "results.partial.json"  # what a failed or interrupted run measured

_STARTED = time.perf_counter()


def log(text: str) -> None:
    """A progress line, with the seconds since the benchmark started."""
    print(f"[{time.perf_counter() - _STARTED:4.0f} s] {text}", flush=True)


def shown(path: Path | str) -> str:
    """A path as the results files show it: relative to the repository (no machine paths).

    Parameters
    ----------
    path : Path or str
        Any path.

    Returns
    -------
    str
        Relative to the repository when inside it, else the file's name.
    """
    path = Path(path).resolve()
    return str(path.relative_to(REPO)) if path.is_relative_to(REPO) else path.name
