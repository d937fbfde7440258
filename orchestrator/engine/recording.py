"""The recorder plumbing of a run: which fmi2Get* calls read the recorded columns, and how
their values are put together into rows (the observers that receive the rows: recorder.py)."""

import contextlib
import ctypes
from collections.abc import Callable
from dataclasses import dataclass

from quadcosim.orchestrator.engine.fmu import FmuCallError, FmuInstance
from quadcosim.orchestrator.engine.interface import FmuInterface
from quadcosim.orchestrator.engine.system import Endpoint, System
from quadcosim.orchestrator.engine.transfers import Spot, Transfer, variable

RecordGroup = tuple[str, str, list[Endpoint]]  # (component, FMI call type, endpoints)


def record_groups(system: System, interfaces: dict[str, FmuInterface],
                  recorded: list[Endpoint]) -> list[RecordGroup]:
    """The recorded variables as (component, FMI call type, endpoints), in column order: one
    fmi2Get* call each (Enumerations are read with the Integers)."""
    groups = []
    for c in system.components:
        mine = [e for e in recorded if e.component == c.name]
        for kind in ("Real", "Integer", "Boolean"):
            chosen = [e for e in mine if variable(interfaces, e).type in
                      ((kind, "Enumeration") if kind == "Integer" else (kind,))]
            if chosen:
                groups.append((c.name, kind, chosen))
    return groups


def _coalesce(spots: list[Spot]) -> list[tuple[ctypes.Array, int, int]]:
    """(buffer, index) per column -> (buffer, start, stop) slices, neighbours merged."""
    pieces: list[list] = []
    for buffer, index in spots:
        if pieces and pieces[-1][0] is buffer and pieces[-1][2] == index:
            pieces[-1][2] = index + 1
        else:
            pieces.append([buffer, index, index + 1])
    return [tuple(p) for p in pieces]


@dataclass
class Recording:
    """Two plans for the same columns.

    Attributes
    ----------
    reads : list[Transfer]
        One fmi2Get* per record group, asking for every recorded output (the row after a
        failure, when the exchange's buffers cannot be trusted).
    extra_reads : list[Transfer]
        Only the recorded outputs that the exchange has not just read (every other row); run
        them before `row`.
    pieces : list[tuple[ctypes.Array, int, int]]
        (buffer, start, stop): where `row` takes the columns from, in order.
    buffers : list
        What the reads fill, to be kept alive with them.
    """

    reads: list[Transfer]
    extra_reads: list[Transfer]
    pieces: list[tuple[ctypes.Array, int, int]]
    buffers: list

    def row(self, t: float) -> list:
        """Time, then every column, from the buffers as the exchange and `extra_reads` left
        them."""
        row = [t]
        for values, lo, hi in self.pieces:
            row += values[lo:hi]
        return row

    def row_after_failure(self, t: float, broken: set[str],
                          fail: Callable[[str, str, int, float], None]) -> list:
        """Time, then every column asked of its FMU again (best effort).

        Parameters
        ----------
        t : float
            The row's time.
        broken : set[str]
            Instances not to ask (they returned Error or Fatal): nan for their columns.
        fail : Callable
            ``fail(instance, function, status, t)``, called on a refusal; it raises
            FmuCallError, after which every column not read yet is nan.

        Returns
        -------
        list
            The row, as long as `row`'s.
        """
        row = [t]
        with contextlib.suppress(FmuCallError):
            for f, c, refs, n, values, name in self.reads:
                if name in broken:
                    row += [float("nan")] * n.value
                    continue
                status = f(c, refs, n, values)
                if status > 1:
                    fail(name, f.__name__, status, t)
                row += values
        width = 1 + sum(hi - lo for _, lo, hi in self.pieces)
        return row + [float("nan")] * (width - len(row))  # what a failed read left


def compile_recording(groups: list[RecordGroup], interfaces: dict[str, FmuInterface],
                      instances: dict[str, FmuInstance],
                      landing: dict[Endpoint, Spot]) -> Recording:
    """The reads and the row layout of the recorded columns.

    Parameters
    ----------
    groups : list[RecordGroup]
        The recorded variables (`record_groups`).
    interfaces : dict[str, FmuInterface]
        Each component's interface, by component name.
    instances : dict[str, FmuInstance]
        The instantiated components, by name.
    landing : dict[Endpoint, Spot]
        Where the exchange leaves the outputs it reads (`transfers.Transfers.landing`): these
        columns are taken from there, not asked again.

    Returns
    -------
    Recording
        Both read plans and the row layout, over buffers of their own.
    """
    reads, extra_reads, spots, buffers = [], [], [], []
    for name, kind, chosen in groups:
        inst = instances[name]
        get = inst.raw["get"][kind]
        refs, values = inst.buffer([variable(interfaces, e) for e in chosen])
        reads.append((get, inst.handle, refs, ctypes.c_size_t(len(refs)), values, name))
        extra = [e for e in chosen if e not in landing]
        spot = {}
        if extra:
            refs, values = inst.buffer([variable(interfaces, e) for e in extra])
            extra_reads.append((get, inst.handle, refs, ctypes.c_size_t(len(refs)), values,
                                name))
            buffers.append(values)
            spot = {e: (values, i) for i, e in enumerate(extra)}
        spots += [landing.get(e) or spot[e] for e in chosen]
    return Recording(reads, extra_reads, _coalesce(spots), buffers)
