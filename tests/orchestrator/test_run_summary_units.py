"""`quadcosim run` prints its summary in the units of the study's table (table.md, README)."""

import json
import re

import pytest

from quadcosim.orchestrator.studies.report import DEG_PER_RAD
from tests.cli_runner import quadcosim


def test_the_yaw_error_is_printed_in_degrees_as_the_table_gives_it(fmu_dir, tmp_path):
    result = quadcosim("run", "--controller", "idapbc", "--stop-time", "11.5",
                       "--fmu-dir", fmu_dir, "--output", tmp_path / "r")
    assert result.returncode == 0, result.stderr
    printed = re.search(r"yaw error RMS after 10 s +([0-9.]+) (\w+)", result.stdout)
    assert printed and printed.group(2) == "deg", result.stdout
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    in_rad = summary["metrics"]["yaw_error_rms_after_10s_rad"]
    assert float(printed.group(1)) == pytest.approx(DEG_PER_RAD * in_rad, abs=6e-4)
    assert float(printed.group(1)) > 0.01  # a real error, not a rounded-off zero
