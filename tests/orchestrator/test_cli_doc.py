"""docs/cli.md states the limits and the stop timings the code has (issue 27)."""

import re
from pathlib import Path

import pytest

from quadcosim.orchestrator.engine import inputs, interrupts, ssp
from quadcosim.orchestrator.studies import scenarios
from quadcosim.plant import parameters

DOC = (Path(__file__).resolve().parents[2] / "docs" / "cli.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("module, name", [
    (ssp, "MAX_ENTRIES"), (ssp, "MAX_XML_BYTES"), (ssp, "MAX_UNPACKED_BYTES"),
    (ssp, "MAX_RATIO"), (ssp, "RATIO_FLOOR_BYTES"), (ssp, "CACHE_MAX_BYTES"),
    (scenarios, "MAX_SCENARIO_BYTES"), (inputs, "MAX_INTEGER_DIGITS"),
])
def test_every_input_limit_is_stated_with_its_value(module, name):
    row = next((line for line in DOC.splitlines() if f"`{name}`" in line), "")
    assert re.search(rf"\b{getattr(module, name)}\b", row), f"docs/cli.md: {name}"


def test_the_stop_timings_and_the_step_cost_bound_are_stated():
    assert f"`STOP_SECONDS` = {interrupts.STOP_SECONDS:g} s" in DOC
    assert f"`HARD_STOP_SECONDS` = {interrupts.HARD_STOP_SECONDS:g} s" in DOC
    assert f"at most {parameters.MAX_SUBSTEPS} (`MAX_SUBSTEPS`)" in DOC
    for signal_name in interrupts.SIGNAL_NAMES.values():
        assert f"interrupted by {signal_name}" in DOC
