"""The order of value transfers within one communication point, from the system's wiring and the
direct-feedthrough dependencies each FMU declares in its ModelStructure.

A transfer is either "get" (one fmi2Get* call reading a component's connected outputs) or
"set" (one fmi2Set* call writing all of a component's connected inputs of one type).
Gauss-Seidel orders them so that a feedthrough component (a controller) is read only after all
its inputs are written: its command computed from the state at t_k drives the plant over
[t_k, t_k + h]. Jacobi reads every output first and then writes every input: each component
sees the others as they were after the last step, the semantics of fmpy.ssp and libcosim.
"""

from dataclasses import dataclass

from quadcosim.errors import SetupError
from quadcosim.orchestrator.engine.interface import FmuInterface
from quadcosim.orchestrator.engine.system import Connection

ALGORITHMS = ("gauss-seidel", "jacobi")


class AlgebraicLoopError(SetupError):
    """Direct-feedthrough connections form a cycle that no step ordering can break."""


@dataclass(frozen=True)
class Get:
    component: str
    kind: str  # FMI type of the variables read


@dataclass(frozen=True)
class Set:
    component: str
    kind: str


def _feeds_through(interface: FmuInterface, inputs: set[str]) -> bool:
    return any(inputs & set(deps) for deps in interface.feedthrough.values())


def transfer_order(components: list[str], connections: list[Connection],
                   interfaces: dict[str, FmuInterface], kinds: dict[Connection, str],
                   algorithm: str) -> list[Get | Set]:
    """The get/set calls of one exchange, in the order the algorithm needs them."""
    sources: dict[Set, set[Get]] = {}
    inputs: dict[Set, set[str]] = {}
    for c in connections:
        node = Set(c.target.component, kinds[c])
        sources.setdefault(node, set()).add(Get(c.source.component, kinds[c]))
        inputs.setdefault(node, set()).add(c.target.variable)
    rank = {name: i for i, name in enumerate(components)}
    gets = sorted({g for group in sources.values() for g in group},
                  key=lambda g: (rank[g.component], g.kind))
    sets = sorted(sources, key=lambda s: (rank[s.component], s.kind))
    if algorithm == "jacobi":
        return gets + sets
    # Gauss-Seidel: Kahn's algorithm over the get/set nodes, in system order where free.
    after: dict[Get | Set, list[Get | Set]] = {node: [] for node in gets + sets}
    for node in sets:
        for get in sources[node]:
            after[get].append(node)
        if _feeds_through(interfaces[node.component], inputs[node]):
            after[node] += [g for g in gets if g.component == node.component]
    waiting = {node: 0 for node in after}
    for successors in after.values():
        for node in successors:
            waiting[node] += 1
    ready = [node for node in after if waiting[node] == 0]
    order: list[Get | Set] = []
    while ready:
        node = ready.pop(0)
        order.append(node)
        for successor in after[node]:
            waiting[successor] -= 1
            if waiting[successor] == 0:
                ready.append(successor)
    if len(order) < len(after):
        stuck = sorted({n.component for n in after if waiting[n] > 0})
        raise AlgebraicLoopError(
            "algebraic loop: direct-feedthrough connections form a cycle through "
            f"{', '.join(stuck)}; break it with a component whose outputs do not depend "
            "directly on its inputs")
    return order
