"""What a run records (results.json) and the sections that fill it, in run order.

Adding a section: write its module under sections/ (its result dataclass, its `run` and its
`SECTION`), list the SECTION in SECTIONS below and give Results a field of its result type,
named as the SECTION; its table goes into report.py and its targets, if any, into targets.py.
"""

import json
from dataclasses import dataclass
from pathlib import Path

from quadcosim.benchmarks.machine import Machine
from quadcosim.benchmarks.section import Section
from quadcosim.benchmarks.sections import (
    breakdown,
    closed_loop,
    growth,
    memory,
    per_block,
    profile,
    sweep,
)
from quadcosim.benchmarks.sections import fmi3 as fmi3_section
from quadcosim.benchmarks.sections.breakdown import Breakdown
from quadcosim.benchmarks.sections.closed_loop import ClosedLoop
from quadcosim.benchmarks.sections.fmi3 import Fmi3Columns
from quadcosim.benchmarks.sections.growth import Growth
from quadcosim.benchmarks.sections.memory import Memory
from quadcosim.benchmarks.sections.per_block import BlockCosts
from quadcosim.benchmarks.sections.profile import Profile
from quadcosim.benchmarks.sections.sweep import Sweep
from quadcosim.benchmarks.serial import from_dict

SECTIONS: tuple[Section, ...] = (closed_loop.SECTION, breakdown.SECTION, per_block.SECTION,
                                 growth.SECTION, profile.SECTION, memory.SECTION,
                                 fmi3_section.SECTION, sweep.SECTION)


@dataclass
class Settings:
    """The options the run was made with (after --quick); `fmus` as the results show it."""

    fmus: str
    stop: float
    reps: int
    peer_reps: int
    breakdown_stop: float
    block_reps: int
    block_steps: int
    growth_reps: int
    stop_growth_reps: int
    vehicle_stop: float
    profile_stop: float
    long: str
    quick: bool
    budget: float
    sweep_runs: int = 16
    sweep_stop: float = 20.0
    sweep_memory_runs: int = 500


@dataclass
class Verdict:
    """One row of the targets table: a target judged on this run's figures.

    Parameters
    ----------
    name : str
        The target's name (targets.py).
    target : str
        What is judged, as the table says it.
    value : float or None
        The figure (None: not run).
    limit : str
        The bound, e.g. '<= 1.15'.
    unit : str
        Of value and limit.
    passed : bool
        Within the bound.
    informational : bool
        Shown, not counted as a target of the benchmark.
    reason : str
        Why the target is there.
    """

    name: str
    target: str
    value: float | None
    limit: str
    unit: str
    passed: bool
    informational: bool
    reason: str


@dataclass
class RunEnd:
    """The machine and the sources at the end of the run, and how long it took."""

    load_average: list[float]
    commit: str
    fmus_current: dict[str, bool]
    fmu_sha256: dict[str, str]
    elapsed_s: float


@dataclass
class Stopped:
    """Why a run ended early: the section it was in, the error, its traceback."""

    section: str
    error: str
    traceback: list[str]


@dataclass
class Results:
    """One run of the benchmark: its context, a field per section (None until it has run),
    the targets judged on them and how the run ended."""

    date: str
    machine: Machine
    settings: Settings
    columns: dict[str, str]
    fmus_current: dict[str, bool]
    fmu_sha256: dict[str, str]
    closed_loop: ClosedLoop | None = None
    breakdown: Breakdown | None = None
    blocks: BlockCosts | None = None
    growth: Growth | None = None
    profile: Profile | None = None
    memory: Memory | None = None
    sweep: Sweep | None = None
    fmi3: Fmi3Columns | None = None
    targets: list[Verdict] | None = None
    end: RunEnd | None = None
    stopped: Stopped | None = None


def read_results(path: Path) -> Results:
    """A results.json written by this package, read back.

    Parameters
    ----------
    path : Path
        The file.

    Returns
    -------
    Results

    Raises
    ------
    ValueError
        It is not a results file of this version.
    """
    return from_dict(Results, json.loads(Path(path).read_text(encoding="utf-8")))
