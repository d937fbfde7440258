"""The transfers of one system compiled to raw FMI calls on preallocated buffers.

Each destination has one input buffer per type, which one fmi2Set* call writes. A source that
feeds one destination reads its outputs straight into that destination's buffer; one that feeds
several reads into its own buffer, then copies each destination's run. A connection with a
linear transformation (SSP's unit conversion) is converted in the input buffer just before the
set. Every transfer is then a
tuple (function, component, refs, n, values, name) run as `status = function(component, refs,
n, values)`, `name` the instance to blame for a refusal.
"""

import ctypes
from collections.abc import Callable
from dataclasses import dataclass

from quadcosim.orchestrator.engine.fmu import FmuInstance, linear_transform
from quadcosim.orchestrator.engine.interface import FmuInterface, Variable
from quadcosim.orchestrator.engine.schedule import Get, Set
from quadcosim.orchestrator.engine.system import Connection, Endpoint, System

Transfer = tuple  # (function, component, refs, n, values, name)
Spot = tuple[ctypes.Array, int]  # (buffer, index) where a value sits


@dataclass
class Transfers:
    """One exchange of a system, ready to run.

    Attributes
    ----------
    ops : list[Transfer]
        The transfers in the order of `schedule.transfer_order`.
    landing : dict[Endpoint, Spot]
        Where each output the exchange reads sits once the exchange is done, for the outputs
        whose value still holds then (no input they depend on directly is set after the read).
    buffers : list
        What the ops' pointers point into, to be kept alive as long as the ops.
    """

    ops: list[Transfer]
    landing: dict[Endpoint, Spot]
    buffers: list


def variable(interfaces: dict[str, FmuInterface], end: Endpoint) -> Variable:
    """The variable an endpoint names."""
    return interfaces[end.component].variables[end.variable]


def _copy(dst, src, nbytes: ctypes.c_size_t, _unused) -> int:
    """A transfer that duplicates a fanned-out source's values (status OK)."""
    ctypes.memmove(dst, src, nbytes.value)
    return 0


def _pointer(array: ctypes.Array, index: int, keep: list):
    """A pointer to array[index], for FMI calls that fill or read a slice in place; `array`
    joins `keep`, which must outlive the pointer."""
    ctype = array._type_
    keep.append(array)
    return ctypes.cast(ctypes.addressof(array) + index * ctypes.sizeof(ctype),
                       ctypes.POINTER(ctype))


def _still_fresh(system: System, interfaces: dict[str, FmuInterface], order: list[Get | Set],
                 kinds: dict[Connection, str], position: int) -> Callable[[str], bool]:
    """A test of an output's name: does its value, read at `position` of the transfer order,
    still hold at the end of the exchange (no input it depends on directly is set later)?"""
    node = order[position]
    later = {c.target.variable for c in system.connections
             if c.target.component == node.component and Set(node.component, kinds[c])
             in order[position + 1:]}
    feedthrough = interfaces[node.component].feedthrough
    return lambda name: not later.intersection(feedthrough.get(name, ()))


def compile_transfers(system: System, interfaces: dict[str, FmuInterface],
                      order: list[Get | Set],
                      kinds: dict[Connection, str],
                      instances: dict[str, FmuInstance]) -> Transfers:
    """Resolve every transfer of `order` to a raw FMI call on its buffers.

    Parameters
    ----------
    system : System
        The system whose connections are transferred.
    interfaces : dict[str, FmuInterface]
        Each component's interface, by component name.
    order : list[Get | Set]
        The nodes of `schedule.transfer_order`.
    kinds : dict[Connection, str]
        The FMI type of each connection.
    instances : dict[str, FmuInstance]
        The instantiated components, by name.

    Returns
    -------
    Transfers
        The ops in order, where their outputs land, and the buffers to keep.
    """
    segments: dict[Get, list[tuple[str, int, list[Connection]]]] = {}
    inputs: dict[Set, tuple] = {}
    converted: dict[Set, list[tuple]] = {}  # (index in the input buffer, transformation)
    for node in (n for n in order if isinstance(n, Set)):
        mine = [c for c in system.connections
                if c.target.component == node.component and kinds[c] == node.kind]
        # Grouped by source, so that each source's values form one contiguous run.
        conns = [c for s in dict.fromkeys(c.source.component for c in mine)
                 for c in mine if c.source.component == s]
        inputs[node] = instances[node.component].buffer(
            [variable(interfaces, c.target) for c in conns])
        converted[node] = [(i, c.transformation) for i, c in enumerate(conns)
                           if c.transformation is not None]
        for source in dict.fromkeys(c.source.component for c in conns):
            run = [c for c in conns if c.source.component == source]
            segments.setdefault(Get(source, node.kind), []).append(
                (node.component, conns.index(run[0]), run))
    ops: list[Transfer] = []
    landing: dict[Endpoint, Spot] = {}
    keep: list = [inputs]

    def land(run: list[Connection], buffer, offset: int, fresh) -> None:
        for j, c in enumerate(run):
            if fresh(c.source.variable) and c.transformation is None:  # else converted there
                landing.setdefault(c.source, (buffer, offset + j))

    for position, node in enumerate(order):
        inst = instances[node.component]
        if isinstance(node, Set):
            refs, values = inputs[node]
            ops += [(linear_transform, values, i, t.factor, t.offset, inst.name)
                    for i, t in converted[node]]
            ops.append((inst.raw["set"][node.kind], inst.handle, refs,
                        ctypes.c_size_t(len(refs)), values, inst.name))
            continue
        runs = segments[node]
        refs, own = inst.buffer([variable(interfaces, c.source) for _, _, run in runs
                                 for c in run])
        fresh = _still_fresh(system, interfaces, order, kinds, position)
        if len(runs) == 1:
            target, offset, run = runs[0]
            buffer = inputs[Set(target, node.kind)][1]
            land(run, buffer, offset, fresh)
            ops.append((inst.raw["get"][node.kind], inst.handle, refs,
                        ctypes.c_size_t(len(refs)), _pointer(buffer, offset, keep), inst.name))
            continue
        ops.append((inst.raw["get"][node.kind], inst.handle, refs, ctypes.c_size_t(len(refs)),
                    own, inst.name))
        position_in_own = 0
        for target, offset, run in runs:
            land(run, own, position_in_own, fresh)
            dst = _pointer(inputs[Set(target, node.kind)][1], offset, keep)
            src = _pointer(own, position_in_own, keep)
            nbytes = ctypes.c_size_t(len(run) * ctypes.sizeof(own._type_))
            ops.append((_copy, dst, src, nbytes, None, inst.name))
            position_in_own += len(run)
    return Transfers(ops, landing, keep)
