"""benchmarks/loops.py FloorBeside: the floors take, turn by turn, exactly the steps the master
took, two floors swap places every turn, and a floor with a life is renewed when it has taken
that many steps, then steps from 0 again."""

import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "benchmarks"))
try:
    import loops
finally:
    sys.path.remove(str(REPO / "benchmarks"))


class FakeFloor:
    def __init__(self, name: str, steps: int, log: list) -> None:
        self.name, self.steps, self.log = name, steps, log

    def advance(self, k0: int, k1: int) -> None:
        self.log.append((self.name, k0, k1))

    def renew(self) -> None:
        time.sleep(0.001)  # a renewal takes time, which FloorBeside notes
        self.log.append((self.name, "renew"))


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


def test_a_floor_with_a_life_is_renewed_and_steps_from_zero_again() -> None:
    log: list = []
    floor = FakeFloor("b", 95, log)
    beside = loops.FloorBeside([floor], 10, life=30)
    beside.start(None, [])
    for _ in range(11):  # rows at steps 0, 10, ..., 90 and the last one at 95
        beside.record([0.0])
    renewals = [i for i, entry in enumerate(log) if entry[1] == "renew"]
    assert renewals == [3, 7, 11]  # after 30, 60 and 90 of the master's steps
    assert [e[1:] for e in log if e[1] != "renew"] == [(0, 10), (10, 20), (20, 30)] * 3 + [(0, 5)]
    assert beside.done == 95 and len(beside.turns[0]) == len(beside.renewals) == 10
    assert [r > 0.0 for r in beside.renewals] == [False] * 3 + [True, False, False] * 2 + [True]
