"""The profile of (a): cProfile of one run_system in a fresh process (profile_child.py), as a
user's first run."""

import json
import subprocess
import sys
from dataclasses import dataclass

from quadcosim.benchmarks.section import Context, Section
from quadcosim.benchmarks.serial import from_dict

TOP = 15  # functions reported


@dataclass
class ProfiledFunction:
    """One function's line of the profile (tottime: in the function itself)."""

    function: str
    ncalls: int
    tottime_s: float
    cumtime_s: float
    tottime_share: float
    tottime_us_per_step: float


@dataclass
class Profile:
    """The profile: the run it timed, the time under the profiler, the top functions by
    tottime, and the child's exit code."""

    stop_s: float
    controller: str
    steps: int
    status: str
    total_s_under_profiler: float
    top: list[ProfiledFunction]
    exit_code: int


def run(context: Context) -> Profile:
    """The profile of (a) over `settings.profile_stop`.

    Parameters
    ----------
    context : Context
        The run's settings and FMUs.

    Returns
    -------
    Profile

    Raises
    ------
    RuntimeError
        The child did not report, or its run did not complete.
    """
    done = subprocess.run([sys.executable, "-m", "quadcosim.benchmarks.profile_child",
                           "--fmus", str(context.fmu_dir),
                           "--stop", str(context.settings.profile_stop), "--top", str(TOP)],
                          capture_output=True, text=True)
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if not lines:
        raise RuntimeError(f"profile run failed ({done.returncode}): {done.stderr[-2000:]}")
    result = json.loads(lines[-1])
    if result["status"] != "completed":
        raise RuntimeError(f"profile run ended {result['status']}: {done.stderr[-2000:]}")
    return from_dict(Profile, {**result, "exit_code": done.returncode})


SECTION = Section("profile", lambda s: "profile of (a)", run)
