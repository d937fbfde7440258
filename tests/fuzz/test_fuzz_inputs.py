"""Damaged scenario files and random `--set` values through what `run` does before the first
step: the scenario read, the paper loop built from it, the values applied, the static checks.
Only success or a project error (exit 2; a scenario's names its file), within the bound, with
nothing written outside the example's temp folder."""

import json

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from quadcosim.errors import QuadcosimError, SetupError
from quadcosim.orchestrator.cli.commands import parse_assignments
from quadcosim.orchestrator.engine.checks import check_system
from quadcosim.orchestrator.engine.schedule import ALGORITHMS
from quadcosim.orchestrator.studies.scenarios import (
    ScenarioError,
    closed_loop,
    load_scenario,
)
from tests.fuzz.conftest import Blob, bounded, examples, sandboxed
from tests.fuzz.mutations import NUMBERS, TEXT, mutated_bytes
from tests.fuzz.seeds import paper_scenario

JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70)
    | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=8) | NUMBERS,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner,
                                                               max_size=3),
    max_leaves=6)
BLOCKS = ["plant", "controller", "reference", "disturbance", "thing"]
PARAMETERS = ["m", "noise_seed", "n_substeps", "kp_3", "c_1", "path", "amplitude", "t_x",
              "x0", "noise_std_lin", "nothing"]


@st.composite
def mutated_scenario(draw, text: bytes) -> bytes:
    """The scenario with values replaced, keys added or removed at any depth, serialized as
    JSON (or with raw spellings JSON's writer would never produce)."""
    data = json.loads(text)
    for _ in range(draw(st.integers(1, 4))):
        target, key = _path(draw, data)
        operation = draw(st.sampled_from(["replace", "add", "remove", "parameter",
                                          "parameter"]))
        if operation == "replace" and key is not None:
            target[key] = draw(JSON_VALUES)
        elif operation == "add":
            known = ["experiment", "stop", "step", "output_interval", "algorithm", "controller"]
            target[draw(st.sampled_from(known) | st.text(max_size=10))] = draw(JSON_VALUES)
        elif operation == "remove" and key is not None:
            del target[key]
        elif operation == "parameter" and isinstance(data.get("parameters"), dict):
            block = data["parameters"].setdefault(draw(st.sampled_from(BLOCKS)), {})
            if isinstance(block, dict):
                block[draw(st.sampled_from(PARAMETERS))] = draw(JSON_VALUES)
    out = json.dumps(data)
    if draw(st.integers(0, 4)) == 0:  # a raw number spelling in place of one value
        out = out.replace("0.001", draw(st.sampled_from(
            ["1e99999", "NaN", "-Infinity", "0_1", "1" * 5000, "[" * 5000])), 1)
    return out.encode()


def _path(draw, data: dict) -> tuple[dict, str | None]:
    """A dict somewhere in `data` and one of its keys (None: it has none)."""
    target = data
    while True:
        keys = sorted(target) if isinstance(target, dict) else []
        if not keys:
            return target, None
        key = draw(st.sampled_from(keys))
        if not isinstance(target[key], dict) or draw(st.booleans()):
            return target, key
        target = target[key]


def load_as_run_does(path, fmu_dir) -> None:
    try:
        scenario = load_scenario(path)
    except ScenarioError as error:
        assert str(path) in str(error), error
        event("scenario refused")
        return
    try:
        system = closed_loop(scenario, fmu_dir)
    except QuadcosimError as error:
        assert error.exit_code == 2, error
        event("loop refused")
        return
    algorithm = scenario.algorithm if scenario.algorithm in ALGORITHMS else "gauss-seidel"
    problems = check_system(system, algorithm)
    assert all(isinstance(p, str) for p in problems)
    event("checked: problems" if problems else "checked: clean")


@settings(max_examples=examples(40))
@given(data=st.data())
def test_a_mutated_scenario_is_loaded_or_refused_naming_it(fmu_dir, fuzz_root, data):
    seed = Blob(paper_scenario())
    damaged = mutated_scenario(seed) | mutated_scenario(seed) | mutated_bytes(seed)
    text = data.draw(damaged.map(Blob), label="scenario")
    with sandboxed(fuzz_root) as folder:
        path = folder / "scenario.json"
        path.write_bytes(text)
        with bounded():
            load_as_run_does(path, fmu_dir)


ASSIGNMENTS = st.one_of(
    st.text(max_size=30),
    st.builds(lambda block, name, value: f"{block}.{name}={value}", st.sampled_from(BLOCKS),
              st.sampled_from(PARAMETERS), TEXT),
    st.builds(lambda key, value: f"{key}={value}", st.text(alphabet="ab.= ", max_size=8),
              NUMBERS))


@pytest.fixture(scope="module")
def paper_loop(fmu_dir):
    return closed_loop(load_scenario(), fmu_dir)


@settings(max_examples=examples(60))
@given(items=st.lists(ASSIGNMENTS, min_size=1, max_size=3))
def test_random_set_values_are_applied_and_checked_or_refused(paper_loop, fuzz_root, items):
    with sandboxed(fuzz_root), bounded():
        try:
            system = paper_loop.with_parameters(parse_assignments(items))
        except SetupError as error:
            assert error.exit_code == 2
            event("refused")
            return
        problems = check_system(system)
        assert all(isinstance(p, str) for p in problems)
        event("checked: problems" if problems else "checked: clean")
