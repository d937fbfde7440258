"""The sweep spec: parsing, expansion, seeds, controller routing and every refusal."""

import json
import math

import pytest

from quadcosim.errors import SetupError
from quadcosim.orchestrator.studies.sweep.spec import (
    RUN_LIMIT,
    SweepSpecError,
    build_spec,
    derived_seed,
    load_spec_file,
    parse_values,
    parse_vary,
)

FMUS = "fmus"


def spec(**data):
    return build_spec(data, FMUS)


def problems_of(**data) -> list[str]:
    with pytest.raises(SweepSpecError) as caught:
        build_spec(data, FMUS)
    return caught.value.problems


def test_values_list_and_range():
    assert parse_values("1,2.5,true,abc") == [1, 2.5, True, "abc"]
    assert parse_values("-2:2:5") == [-2.0, -1.0, 0.0, 1.0, 2.0]
    assert parse_values("3:7:1") == [3.0]
    with pytest.raises(ValueError):
        parse_values("0:1:2.5")


def test_several_vary_make_a_full_grid_in_fixed_order():
    grid = parse_vary(["plant.m=2,2.5", "plant.x0=0:1:3"])
    sweep = spec(controller="idapbc", grid=grid)
    runs = list(sweep.runs())
    assert sweep.run_count() == len(runs) == 6
    assert [r.run_id for r in runs] == list(range(6))
    assert [(r.values["plant.m"], r.values["plant.x0"]) for r in runs] == [
        (2.0, 0.0), (2.0, 0.5), (2.0, 1.0), (2.5, 0.0), (2.5, 0.5), (2.5, 1.0)]
    assert all(r.seed == 1 for r in runs)  # the paper scenario's noise seed, not varied


def test_integer_parameter_from_a_range_is_an_integer():
    runs = list(spec(controller="idapbc", grid={"plant.noise_seed": "1:4:4"}).runs())
    assert [r.values["plant.noise_seed"] for r in runs] == [1, 2, 3, 4]
    assert all(isinstance(r.seed, int) for r in runs) and [r.seed for r in runs] == [1, 2, 3, 4]


def test_zip_pairs_values_and_random_draws_repeat_with_their_seed():
    data = {"controller": "idapbc", "zip": [{"plant.x0": [0, 1, 2], "plant.y0": [5, 6, 7]}],
            "random": [{"samples": 4, "seed": 9,
                        "parameters": {"plant.m": {"uniform": [2.0, 2.5]},
                                       "plant.Ixx": {"normal": [0.0363, 0.001]}}}]}
    first, again = list(spec(**data).runs()), list(spec(**data).runs())
    assert len(first) == 12
    assert [r.values for r in first] == [r.values for r in again]
    assert {(r.values["plant.x0"], r.values["plant.y0"]) for r in first} == {
        (0.0, 5.0), (1.0, 6.0), (2.0, 7.0)}
    masses = [r.values["plant.m"] for r in first[:4]]
    assert len(set(masses)) == 4 and all(2.0 <= m <= 2.5 for m in masses)
    other = dict(data, random=[dict(data["random"][0], seed=10)])
    assert [r.values["plant.m"] for r in list(spec(**other).runs())[:4]] != masses


def test_seeds_are_derived_and_paired_across_controllers():
    sweep = spec(controller="both", seeds=3, seed=7)
    runs = list(sweep.runs())
    assert len(runs) == 6
    seeds = [derived_seed(7, i) for i in range(3)]
    assert [r.seed for r in runs] == seeds + seeds
    assert [r.point for r in runs] == [0, 1, 2, 0, 1, 2]
    assert len(set(seeds)) == 3 and all(0 <= s < 2**31 - 1 for s in seeds)
    assert derived_seed(7, 0) != derived_seed(8, 0)


def test_gain_dimension_goes_only_to_the_law_that_has_it():
    sweep = spec(controller="both", grid={"controller.kp_3": [40, 60], "plant.m": [2, 2.5]})
    runs = list(sweep.runs())
    idapbc = [r for r in runs if r.controller == "idapbc"]
    backstepping = [r for r in runs if r.controller == "backstepping"]
    assert len(idapbc) == 4 and len(backstepping) == 2  # not once per IDA-PBC gain
    assert all("controller.kp_3" not in r.values for r in backstepping)
    assert {r.point for r in idapbc} == {r.point for r in backstepping} == {0, 1}
    # the design mass, common to both laws, goes to both
    both = list(spec(controller="both", grid={"controller.m": [2.0, 2.2]}).runs())
    assert len(both) == 4 and all("controller.m" in r.values for r in both)


def test_fixed_values_and_overrides():
    sweep = spec(controller="idapbc", set={"plant.noise_seed": 5}, grid={"plant.m": [2]})
    run = next(sweep.runs())
    assert run.seed == 5
    assert sweep.overrides(run) == {"plant.noise_seed": 5, "plant.m": 2.0}


def test_every_problem_in_one_setup_error():
    problems = problems_of(
        controller="idapbc", foo=1,
        grid={"plant.mass": [1], "plant.m": [-1], "plant.theta0": [3], "controller.c_1": [2],
              "plant.noise_seed": [1.5], "reference.path": "0:2:0", "nowhere.x": [1]},
        zip=[{"plant.x0": [1, 2], "plant.y0": [1]}],
        random=[{"samples": 0, "seed": 1, "parameters": {"plant.z0": {"uniform": [0, 1]}}}])
    text = "\n".join(problems)
    for expected in ("unknown key 'foo'", "plant.mass is not a parameter of QuadrotorPlant.fmu",
                     "plant.m = -1 is below the minimum", "plant.theta0 = 3 is above the maximum",
                     "controller.c_1 is not a parameter of IdaPbcController.fmu",
                     "it is backstepping's", "plant.noise_seed = 1.5 is not an integer",
                     "reference.path is an empty dimension", "lists differ in length",
                     "samples 0 is an empty dimension", "no instance 'nowhere'"):
        assert expected in text, expected
    assert len(problems) == 10  # one per offender
    error = SweepSpecError(problems)
    assert isinstance(error, SetupError) and error.exit_code == 2


def test_refusals_of_shape():
    assert any("varied twice" in p for p in problems_of(
        grid={"plant.m": [2]}, zip=[{"plant.m": [2], "plant.x0": [1]}]))
    assert any("both set" in p for p in problems_of(grid={"plant.m": [2]}, set={"plant.m": 2}))
    assert any("not a distribution" in p for p in problems_of(
        random=[{"samples": 2, "seed": 1, "parameters": {"plant.m": {"normal": [2, -1]}}}]))
    assert any("seed" in p for p in problems_of(
        random=[{"samples": 2, "parameters": {"plant.m": {"uniform": [2, 3]}}}]))
    assert any("is not one of" in p for p in problems_of(controller="pid"))
    assert any("stop_time" in p for p in problems_of(stop_time=-1))
    with pytest.raises(SweepSpecError, match="write inst.param"):
        parse_vary(["plant_m=1"])


def test_run_limit_needs_confirmation_and_is_counted_not_expanded():
    huge = {"controller": "both", "grid": {"plant.x0": "0:1:1000", "plant.y0": "0:1:1000"}}
    with pytest.raises(SweepSpecError, match="more than the limit of 100,000"):
        build_spec(huge, FMUS)
    assert build_spec(huge, FMUS, confirmed=True).run_count() == 2_000_000 > RUN_LIMIT
    assert math.prod([3, 3]) == build_spec({"controller": "idapbc", "grid": {
        "plant.x0": "0:1:3", "plant.y0": "0:1:3"}}, FMUS, limit=9).run_count()


def test_spec_file_scenario_is_relative_to_it(tmp_path):
    scenario = tmp_path / "mine.json"
    scenario.write_text(json.dumps({"name": "mine", "parameters": {"plant": {"noise_seed": 4}}}))
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps({"scenario": "mine.json", "controller": "idapbc",
                                "grid": {"plant.m": [2.0]}}))
    sweep = build_spec(load_spec_file(path), FMUS)
    assert next(sweep.runs()).seed == 4
    (tmp_path / "bad.json").write_text("[1]")
    with pytest.raises(SweepSpecError, match="a sweep spec is an object"):
        load_spec_file(tmp_path / "bad.json")
    with pytest.raises(SweepSpecError, match="does not exist"):
        load_spec_file(tmp_path / "none.json")
