"""What a section of the benchmark is: the Results field it fills, its title, how it runs."""

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from quadcosim.orchestrator.studies.scenarios import Scenario

if TYPE_CHECKING:  # results.py imports every section's result types, which import this
    from quadcosim.benchmarks.results import Results, Settings


@dataclass
class Context:
    """What a section runs with.

    Parameters
    ----------
    settings : Settings
        The run's options.
    scenario : Scenario
        The paper scenario.
    fmu_dir : Path
        The FMUs (and the SSP files of `make ssp`), resolved.
    scratch : Path
        A temporary folder for files the sections write (SSP exports).
    results : Results
        What the sections before this one found.
    started : float
        time.perf_counter() at the start of the run.
    """

    settings: "Settings"
    scenario: Scenario
    fmu_dir: Path
    scratch: Path
    results: "Results"
    started: float


@dataclass(frozen=True)
class Section:
    """One section of the run, in the order of `quadcosim.benchmarks.results.SECTIONS`.

    Parameters
    ----------
    name : str
        The `Results` field its result goes into.
    title : callable
        Settings -> its heading in the progress log (and in a failed run's message).
    run : callable
        Context -> its result, a dataclass.
    """

    name: str
    title: Callable[["Settings"], str]
    run: Callable[[Context], object]
