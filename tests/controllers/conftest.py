"""Shared fixtures: the four control-side FMUs built once per session into a temporary folder,
and the closed-loop runs of the paper scenario, each computed once per session."""

from pathlib import Path

import pytest

from quadcosim.fmu_wrappers.build import build
from quadcosim.fmu_wrappers.catalog import spec_named
from tests.controllers.loop_harness import SCENARIOS, Outcome, simulate

CONTROL_FMUS = ("IdaPbcController", "BacksteppingController", "ReferenceTrajectory",
                "ForcePulses")


@pytest.fixture(scope="session")
def fmu_paths(tmp_path_factory) -> dict[str, Path]:
    """name -> path of a freshly built FMU (never the possibly stale files in fmus/)."""
    out = tmp_path_factory.mktemp("control_fmus")
    return {name: build(spec_named(name), out) for name in CONTROL_FMUS}


@pytest.fixture(scope="session")
def closed_loop():
    """closed_loop(key) -> Outcome of the scenario loop_harness.SCENARIOS[key], run once."""
    cache: dict[str, Outcome] = {}

    def run(key: str) -> Outcome:
        if key not in cache:
            cache[key] = simulate(SCENARIOS[key][1]())
        return cache[key]

    return run
