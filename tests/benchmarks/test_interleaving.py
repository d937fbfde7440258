"""quadcosim.benchmarks.loops FloorBeside and run_interleaved: the floors take, turn by turn,
exactly the steps the master took, two floors swap places every turn, a floor with a life is
renewed when it has taken that many steps and goes on from there; each column's time is its
own, the renewals nobody's; and the growth verdicts (sections/growth.py) see a cost that rises
along a run, steady or rare, and not the machine's pace (a fake clock). That a renewed floor goes on
with the same trajectory is checked on the real FMUs (test_bench_smoke)."""

import time
from types import SimpleNamespace

import pytest

from quadcosim.benchmarks import loops
from quadcosim.benchmarks.sections import growth
from quadcosim.orchestrator.engine.system import Experiment


class FakeFloor:
    def __init__(self, name: str, steps: int, log: list) -> None:
        self.name, self.steps, self.log = name, steps, log

    def advance(self, k0: int, k1: int) -> None:
        self.log.append((self.name, k0, k1))

    def renew(self, step: int) -> None:
        time.sleep(0.001)  # a renewal takes time, which FloorBeside notes
        self.log.append((self.name, "renew", step))


def test_turns_cover_the_masters_steps_once_and_floors_alternate() -> None:
    log: list = []
    # 205 steps recorded every 10: rows at steps 0, 10, ..., 200 and the last one at 205.
    floors = [FakeFloor("b", 205, log), FakeFloor("b'", 205, log)]
    beside = loops.FloorBeside(floors, 10)
    beside.start(None, [])
    for _ in range(22):
        beside.record([0.0])
    b = [(k0, k1) for name, k0, k1 in log if name == "b"]
    assert b == [(k, min(k + 10, 205)) for k in range(0, 205, 10)]
    assert [(k0, k1) for name, k0, k1 in log if name == "b'"] == b
    assert beside.done == 205 and [len(t) for t in beside.turns] == [21, 21]
    firsts = [log[i][0] for i in range(0, len(log), 2)]
    assert firsts == ["b", "b'"] * 10 + ["b"]  # who runs right after the master alternates


def test_a_floor_with_a_life_is_renewed_and_goes_on_from_there() -> None:
    log: list = []
    beside = loops.FloorBeside([FakeFloor("b", 95, log)], 10, life=30)
    beside.start(None, [])
    for _ in range(11):  # rows at steps 0, 10, ..., 90 and the last one at 95
        beside.record([0.0])
    assert [e[2] for e in log if e[1] == "renew"] == [30, 60, 90]
    assert [i for i, e in enumerate(log) if e[1] == "renew"] == [3, 7, 11]
    assert [e[1:] for e in log if e[1] != "renew"] == [(k, min(k + 10, 95))
                                                        for k in range(0, 95, 10)]
    assert beside.done == 95 and len(beside.turns[0]) == len(beside.renewals) == 10
    assert [r > 0.0 for r in beside.renewals] == [False] * 3 + [True, False, False] * 2 + [True]


@pytest.mark.parametrize("life", [25, 0, -10])
def test_a_life_that_is_not_a_whole_number_of_rows_is_refused(life: int) -> None:
    with pytest.raises(ValueError, match=f"life of {life} steps"):
        loops.FloorBeside([FakeFloor("b", 100, [])], 10, life=life)


# --- a fake clock: the master, the floors and the renewals cost what the test says ---


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def perf_counter(self) -> float:
        return self.now


@pytest.fixture
def fake(monkeypatch):
    """loops with a fake clock, floors that cost `costs.b(k)` per step k (`costs.renew` per
    renewal) and a master that costs `costs.a(k, rows)` per step, rows recorded every 10 steps;
    `costs.pace(now)` scales every cost (the machine's pace)."""
    clock = Clock()
    costs = SimpleNamespace(a=lambda k, rows: 1e-4, b=lambda k: 1e-4, renew=0.05,
                            pace=lambda now: 1.0, state_bytes=lambda step: 1000)
    monkeypatch.setattr(loops, "time", clock)

    class Floor:
        def __init__(self, system, keep_gil=True) -> None:
            self.steps = system.experiment.steps
            self.renewed_at: list[int] = []
            self.state_bytes: list[int] = []

        def __enter__(self):
            return self

        def __exit__(self, *exc) -> None:
            pass

        def advance(self, k0: int, k1: int) -> None:
            for k in range(k0, k1):
                clock.now += costs.b(k) * costs.pace(clock.now)

        def renew(self, step: int) -> None:
            clock.now += costs.renew
            self.renewed_at.append(step)
            self.state_bytes.append(costs.state_bytes(step))

        def state(self) -> list[float]:
            return [0.0]

        def close(self) -> None:
            pass

    def run_system(system, output_interval, observers):
        steps, t0 = system.experiment.steps, clock.now
        for o in observers:
            o.start(system, [])
        for k in range(steps):
            if k % 10 == 0:
                for o in observers:
                    o.record([k])
            clock.now += costs.a(k, k // 10) * costs.pace(clock.now)
        for o in observers:
            o.record([steps])
        return clock.now - t0, [0.0], steps // 10 + 1, steps

    monkeypatch.setattr(loops, "FloorLoop", Floor)
    monkeypatch.setattr(loops, "_run_system_beside", run_system)
    monkeypatch.setattr(growth, "log", lambda text: None)
    return costs


class FakeSystem:
    def __init__(self, stop: float) -> None:
        self.experiment = Experiment(0.0, stop, 1e-3)

    def with_experiment(self, stop: float) -> "FakeSystem":
        return FakeSystem(stop)


def test_each_turn_pairs_both_columns_time_for_the_same_steps(fake) -> None:
    fake.a = lambda k, rows: 3e-4 if k >= 1234 else 2e-4
    fake.b = lambda k: 2e-4 if k % 1000 >= 345 else 1e-4
    run = loops.run_interleaved(FakeSystem(2.5), life=1000)  # renewed at 1 and 2 s

    def turn(cost, i: int) -> float:
        return sum(cost(k) for k in range(10 * i, 10 * i + 10))

    assert run.ratios == [pytest.approx(turn(lambda k: fake.a(k, 0), i) / turn(fake.b, i))
                          for i in range(250)]
    assert run.a_gaps == [pytest.approx(turn(lambda k: fake.a(k, 0), i)) for i in range(250)]
    assert run.a.loop == pytest.approx(sum(fake.a(k, 0) for k in range(2500)))
    assert run.floors[0].loop == pytest.approx(sum(fake.b(k) for k in range(2500)))


def test_renewals_are_in_neither_columns_time(fake) -> None:
    run = loops.run_interleaved(FakeSystem(4.0), life=1000)  # renewed at 1, 2 and 3 s
    assert run.a.loop == pytest.approx(4000 * 1e-4)
    assert run.floors[0].loop == pytest.approx(4000 * 1e-4)
    assert run.a.total == pytest.approx(4000 * 1e-4)  # the fake master has no setup
    assert run.ratios == [pytest.approx(1.0)] * 400


def test_stop_time_growth_sees_a_steady_cost_that_rises_along_the_run(fake) -> None:
    fake.a = lambda k, rows: 1e-4 * (1.0 + k / 40000)  # 2x by 40 s
    fake.pace = lambda now: 1.0 + (int(now * 3) % 2)
    st = growth.stop_time_growth(FakeSystem(10.0), [1.0, 2.0, 4.0], 1)
    assert st.growth > 0.05 and st.spreads["steady"].segments > 0.05


def test_stop_time_growth_sees_a_rare_cost_that_rises_along_the_run(fake) -> None:
    # every 100 rows a pass over every row so far: the median turn never sees it
    fake.a = lambda k, rows: 1e-4 + (1e-4 * rows if rows % 100 == 99 and k % 10 == 9 else 0.0)
    st = growth.stop_time_growth(FakeSystem(10.0), [1.0, 2.0, 4.0], 1)
    assert st.spreads["steady"].segments == pytest.approx(0.0, abs=1e-9)
    assert st.growth > 0.05


def test_stop_time_growth_is_blind_to_the_machines_pace(fake) -> None:
    fake.pace = lambda now: 2.0 if 0.2 <= now < 1.0 else 1.0  # from the 2 s run on, 2x slower
    st = growth.stop_time_growth(FakeSystem(10.0), [1.0, 2.0, 4.0], 1)
    assert st.us_spread > 0.2
    # only the flips inside a turn, falling on one column, are left
    assert st.growth < 0.01


def test_a_model_state_that_grows_is_reported(fake) -> None:
    fake.state_bytes = lambda step: 1000 + step // 100  # 1010, 1020, 1030 at 1, 2, 3 s
    st = growth.stop_time_growth(FakeSystem(10.0), [1.0, 2.0, 4.0], 1)
    assert st.fmu_state_growth == pytest.approx(1030 / 1010 - 1)


def test_a_cost_of_the_simulated_time_is_not_taken_for_growth(fake) -> None:
    # both loops dearer in the first simulated second: a renewed floor that started from t = 0
    # again would pay it in every segment, and the master only in the first
    fake.b = fake.a = lambda k, *rows: 2e-4 if k < 1000 else 1e-4
    st = growth.stop_time_growth(FakeSystem(10.0), [1.0, 2.0, 4.0], 1)
    assert st.growth == pytest.approx(0.0, abs=1e-9)


def test_a_floor_system_of_another_experiment_is_refused(fake) -> None:
    with pytest.raises(ValueError, match="is not the master's"):
        loops.run_interleaved(FakeSystem(2.0), floor_system=FakeSystem(3.0))


def test_the_cost_over_the_floors_is_over_their_mean_turn() -> None:
    # two floors, one twice as dear: a over their mean, whole and per turn
    run = SimpleNamespace(a_gaps=[3.0, 3.0, 6.0, 30.0], turns=[[1.0, 1.0, 2.0, 1.0],
                                                               [2.0, 2.0, 4.0, 2.0]])
    whole, steady = growth.over_floor(run)
    assert whole == pytest.approx(42.0 / 7.5)  # a rare dear turn counts in the whole
    assert steady == pytest.approx(2.0)  # and not in the median turn
    assert growth.over_floor(run, 1, 3) == (pytest.approx(9.0 / 4.5), pytest.approx(2.0))


def test_the_state_check_compares_quadcosim_with_its_first_floor() -> None:
    run = SimpleNamespace(a=SimpleNamespace(state=[1.0, 2.0]),
                          floors=[SimpleNamespace(state=[1.0, 2.5]), SimpleNamespace(state=[])])
    assert growth.floor_state_check(run) == 0.5


def test_n_vehicles_run_beside_n_floors_of_one_vehicle(fmu_dir, monkeypatch, tmp_path) -> None:
    from quadcosim.orchestrator.studies.scenarios import closed_loop, load_scenario

    seen = []

    def spy(system, floors=(True,), floor_system=None, **kwargs):
        seen.append((len(system.components), len(floors), len(floor_system.components)))
        n = len(floors)
        return SimpleNamespace(a_gaps=[2.0 * n] * 10, turns=[[1.0] * 10] * n,
                               a=SimpleNamespace(total=1.0, loop=0.5, steady=1e-4, state=[0.0]),
                               floors=[SimpleNamespace(steady=1e-4, state=[0.0])] * n)

    monkeypatch.setattr(loops, "run_interleaved", spy)
    monkeypatch.setattr(growth, "log", lambda text: None)
    base = closed_loop(load_scenario(), fmu_dir, "idapbc")
    vh = growth.vehicle_growth(base, [1, 2, 4], 0.1, 1, tmp_path)
    assert sorted(seen) == [(4, 1, 4), (8, 2, 4), (16, 4, 4)]
    assert vh.fit_medians.slope == pytest.approx(0.5)  # 2 floors per vehicle
