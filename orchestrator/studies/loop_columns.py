"""The loop's columns of a run whose blocks record the loop's signals under their own names.

A controller mapped by a mapping file records `controller.w1`, not `controller.Omega2_1`; the
study's figures and metrics read the loop's names. `add_loop_columns` appends each of them to
the run's results.csv after the run, computed from the recorded column with the mapping's gain
and offset (scenarios.mapped_columns), so that the study treats every law alike; `LoopView`
shows them to an observer during a run (a sweep's metrics).
"""

import csv
import os
from pathlib import Path

from quadcosim.orchestrator.engine.master import Observer, RunResult
from quadcosim.orchestrator.engine.system import LinearTransformation, System


def add_loop_columns(results: Path,
                     columns: dict[str, tuple[str, LinearTransformation | None]]) -> None:
    """Append the loop's columns to a results.csv (rewritten in place, atomically).

    Parameters
    ----------
    results : Path
        The run's results.csv.
    columns : dict
        Loop column -> (recorded column, gain and offset or None); columns already there, or
        whose source is not recorded, are left out.
    """
    with open(results, newline="", encoding="utf-8") as file:
        rows = list(csv.reader(file))
    if not rows:
        return
    header = rows[0]
    added = [(name, header.index(source), transformation)
             for name, (source, transformation) in columns.items()
             if name not in header and source in header]
    if not added:
        return
    temporary = results.with_suffix(".csv.part")
    with open(temporary, "w", newline="", encoding="utf-8") as file:
        writer = csv.writer(file, lineterminator="\n")
        writer.writerow(header + [name for name, _, _ in added])
        for row in rows[1:]:
            writer.writerow(row + [_converted(row[index], transformation)
                                   for _, index, transformation in added])
    os.replace(temporary, results)


def _converted(text: str, transformation: LinearTransformation | None) -> str:
    if transformation is None or text == "":
        return text
    return format(transformation.factor * float(text) + transformation.offset, ".17g")


class LoopView(Observer):
    """An observer that sees a run under the loop's names: the loop's columns of a mapped
    block (scenarios.mapped_columns) appended to every row, for an observer such as the
    tracking metrics, which reads the loop's names.

    Parameters
    ----------
    observer : Observer
        The observer to hand the rows on to.
    columns : dict
        Loop column -> (recorded column, gain and offset or None).
    """

    def __init__(self, observer: Observer,
                 columns: dict[str, tuple[str, LinearTransformation | None]]) -> None:
        self.observer, self.columns = observer, columns
        self.added: list[tuple[int, LinearTransformation | None]] = []

    def start(self, system: System, columns: list[str]) -> None:
        chosen = [(name, columns.index(source), transformation)
                  for name, (source, transformation) in self.columns.items()
                  if name not in columns and source in columns]
        self.added = [(1 + index, transformation) for _, index, transformation in chosen]
        self.observer.start(system, columns + [name for name, _, _ in chosen])

    def record(self, row: list) -> None:
        if self.added:
            row = row + [value if t is None else t.factor * value + t.offset
                         for value, t in ((row[i], t) for i, t in self.added)]
        self.observer.record(row)

    def finish(self, result: RunResult) -> None:
        self.observer.finish(result)
