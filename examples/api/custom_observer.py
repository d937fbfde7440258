"""A custom observer: the rows of a run as they are recorded, without reading results.csv.

`TiltWatch` keeps the largest tilt (the angle between the body's z axis and the vertical)
and the first instant the position error stays below 10 cm. Run from any folder:

    python examples/api/custom_observer.py [OUTPUT_FOLDER]
"""

import math
import sys
from pathlib import Path

from quadcosim import Observer, RunResult, System, closed_loop, load_scenario, run_system

SETTLED_M = 0.10


class TiltWatch(Observer):
    """The largest tilt of a run and when its position error last came below SETTLED_M."""

    def start(self, system: System, columns: list[str]) -> None:
        at = {name: i + 1 for i, name in enumerate(columns)}  # row[0] is the time
        self.phi, self.theta = at["plant.phi"], at["plant.theta"]
        self.axes = [(at[f"plant.{a}"], at[f"reference.{a}_ref"]) for a in "xyz"]
        self.max_tilt_deg, self.settled_at = 0.0, None

    def record(self, row: list) -> None:
        tilt = math.acos(math.cos(row[self.phi]) * math.cos(row[self.theta]))
        self.max_tilt_deg = max(self.max_tilt_deg, math.degrees(tilt))
        error = math.sqrt(sum((row[p] - row[r]) ** 2 for p, r in self.axes))
        if error >= SETTLED_M:
            self.settled_at = None
        elif self.settled_at is None:
            self.settled_at = row[0]

    def finish(self, result: RunResult) -> None:
        self.status = result.status


def main(output: Path) -> None:
    watch = TiltWatch()
    for controller in ("idapbc", "backstepping"):
        system = closed_loop(load_scenario(), controller=controller).with_experiment(stop=8.0)
        run_system(system, output / controller, observers=[watch])
        settled = ("not settled" if watch.settled_at is None
                   else f"within {100 * SETTLED_M:g} cm from t = {watch.settled_at:.2f} s")
        print(f"{controller}: {watch.status}, largest tilt {watch.max_tilt_deg:.1f} deg, "
              f"{settled}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "results/api_examples"))
