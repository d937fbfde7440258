"""The master on FMI 3.0 FMUs: the paper loop on the FMI 3.0 blocks, and loops mixing FMI 2.0
and FMI 3.0 blocks, give the FMI 2.0 loop's trajectories bit for bit."""

import dataclasses
import math

import pytest

from quadcosim.orchestrator.engine.master import Master, Observer
from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario

STOP = 3.0  # the pulse along X at 1 s, the climb of the helix begun
PULSE = {"disturbance.t_x": 1.0, "disturbance.amplitude": 5.0}


class Rows(Observer):
    """The recorded rows and columns, in memory."""

    def start(self, system, columns) -> None:
        self.columns, self.rows = columns, []

    def record(self, row) -> None:
        self.rows.append(row)

    def finish(self, result) -> None:
        self.result = result


def run(system, algorithm: str) -> Rows:
    rows = Rows()
    result = Master(system, algorithm, output_interval=0.01).run([rows])
    assert result.ok, result.message
    return rows


def loop(fmu_dir, controller: str, fmi3_dir=None, fmi3_blocks: tuple[str, ...] = ()):
    """The paper loop from `fmu_dir`, the components named in `fmi3_blocks` from `fmi3_dir`."""
    system = (closed_loop(load_scenario(), fmu_dir, controller).with_parameters(PULSE)
              .with_experiment(stop=STOP))
    components = [dataclasses.replace(c, fmu=fmi3_dir / c.fmu.name) if c.name in fmi3_blocks
                  else c for c in system.components]
    return dataclasses.replace(system, components=components)


@pytest.fixture(scope="module")
def fmi2_runs(fmu_dir):
    cache = {}

    def get(controller: str, algorithm: str) -> Rows:
        if (controller, algorithm) not in cache:
            cache[controller, algorithm] = run(loop(fmu_dir, controller), algorithm)
        return cache[controller, algorithm]

    return get


def assert_same(rows: Rows, reference: Rows) -> None:
    assert rows.columns == reference.columns
    assert len(rows.rows) == len(reference.rows) == round(STOP / 0.01) + 1
    for mine, theirs in zip(rows.rows, reference.rows):
        assert mine == theirs or all(a == b or (math.isnan(a) and math.isnan(b))
                                     for a, b in zip(mine, theirs)), mine[0]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("controller", ["idapbc", "backstepping"])
def test_the_fmi3_paper_loop_is_the_fmi2_loop_bit_for_bit(controller, algorithm, fmi2_runs,
                                                         fmi3_dir):
    rows = run(loop(fmi3_dir, controller), algorithm)
    reference = fmi2_runs(controller, algorithm)
    assert_same(rows, reference)
    z = rows.columns.index("plant.z") + 1
    assert abs(rows.rows[-1][z] - rows.rows[0][z]) > 0.01  # it flew: the helix climbs


MIXES = {
    "fmi2 plant, fmi3 control": ("controller", "reference", "disturbance"),
    "fmi3 plant, fmi2 control": ("plant",),
}


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("mix", list(MIXES))
def test_a_mixed_fmi2_fmi3_loop_is_the_fmi2_loop_bit_for_bit(mix, algorithm, fmu_dir, fmi3_dir,
                                                           fmi2_runs):
    system = loop(fmu_dir, "idapbc", fmi3_dir, MIXES[mix])
    versions = {c.name: c.fmu.parent == fmi3_dir for c in system.components}
    assert versions == {n: n in MIXES[mix] for n in versions}
    assert_same(run(system, algorithm), fmi2_runs("idapbc", algorithm))
