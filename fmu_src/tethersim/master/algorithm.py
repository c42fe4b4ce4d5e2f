"""Connections and stepping: which value goes where, in which order (libcosim's *algorithm*).

`resolve()` turns a SystemDescription and the FMUs' model descriptions into a `Plan`: checked
couplings (component output -> component input, units equal), fan-out of system connectors, the
order in which initial values propagate (topological order of the variable dependency graph made of
the connections plus each FMU's declared output dependencies) and the Gauss-Seidel step order.
Both are pure and testable without instantiating any FMU.

`GaussSeidel` and `Jacobi` then move values between instantiated slaves with value-reference
arrays and buffers prepared once: per step, one fmi2GetReal and one fmi2SetReal per pair of
connected FMUs, one fmi2DoStep per FMU, no Python objects created.
"""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

from .errors import AlgebraicLoopError, ConfigurationError, UnitMismatchError
from .slave import REAL_TYPES, Slave, real_array, variable_unit, vr_array
from .system import SystemDescription

Var = tuple[str, str]           # (component, variable)

SETTABLE_CAUSALITIES = ("parameter", "input")


@dataclass(frozen=True)
class Coupling:
    """A connection between two component variables: target = factor * source + offset."""

    source: Var
    target: Var
    factor: float = 1.0
    offset: float = 0.0


@dataclass
class Plan:
    """Everything the execution needs to know about the wiring, independent of any instance."""

    components: list[str]                               # SSD order
    couplings: list[Coupling]                            # in initial-value propagation order
    fanout: dict[str, list[Var]]                         # system connector -> component variables it feeds
    step_order: list[str]                                # Gauss-Seidel order
    connected_inputs: set[Var] = field(default_factory=set)


def _name(v: Var) -> str:
    return f"{v[0]}.{v[1]}"


def direct_dependencies(description, initial: bool = False) -> dict[str, list[str]]:
    """Output name -> names of the inputs it depends on directly (FMI 2 ModelStructure).

    No `dependencies` attribute means "depends on all inputs" (FMI 2.0 section 2.2.8); with
    initial=True the InitialUnknowns are used where they list the output.
    """
    inputs = [v.name for v in description.modelVariables if v.causality == "input"]
    result: dict[str, list[str]] = {}
    unknowns = list(description.outputs)
    if initial:
        by_var = {u.variable.name: u for u in description.initialUnknowns}
        unknowns = [by_var.get(u.variable.name, u) for u in unknowns]
    for u in unknowns:
        if u.dependencies is None:
            result[u.variable.name] = list(inputs)
        else:
            result[u.variable.name] = [d.name for d in u.dependencies if d.causality == "input"]
    for v in description.modelVariables:
        if v.causality == "output" and v.name not in result:
            result[v.name] = list(inputs)
    return result


def _toposort(nodes: list, edges: dict) -> tuple[list, list]:
    """Kahn's algorithm, stable in the order of `nodes`; returns (order, nodes left in cycles)."""
    indegree = {n: 0 for n in nodes}
    for a in nodes:
        for b in edges.get(a, ()):
            indegree[b] += 1
    position = {n: i for i, n in enumerate(nodes)}
    ready = sorted((n for n in nodes if indegree[n] == 0), key=position.__getitem__)
    order = []
    while ready:
        n = ready.pop(0)
        order.append(n)
        new = []
        for b in edges.get(n, ()):
            indegree[b] -= 1
            if indegree[b] == 0:
                new.append(b)
        if new:
            ready = sorted(ready + new, key=position.__getitem__)
    left = [n for n in nodes if indegree[n] > 0]
    return order, left


def _find_cycle(left: list, edges: dict) -> list:
    """One cycle among the nodes Kahn's algorithm left over, as [a, b, ..., a].

    Every left-over node has a predecessor that is left over too, so walking predecessors must
    come back to a node seen before; the cycle is rotated to start at the earliest node of `left`.
    """
    leftset = set(left)
    preds: dict = {n: [] for n in left}
    for a in left:
        for b in edges.get(a, ()):
            if b in leftset:
                preds[b].append(a)
    seen: dict = {}
    path = []
    n = left[0]
    while n not in seen:
        seen[n] = len(path)
        path.append(n)
        n = preds[n][0]
    cycle = list(reversed(path[seen[n]:]))
    position = {v: i for i, v in enumerate(left)}
    first = min(range(len(cycle)), key=lambda i: position[cycle[i]])
    cycle = cycle[first:] + cycle[:first]
    return cycle + [cycle[0]]


def resolve(system: SystemDescription, descriptions: dict) -> Plan:
    """Check the wiring of `system` against its FMUs and compute the propagation and step orders.

    descriptions: component name -> fmpy ModelDescription. Raises ConfigurationError (unknown
    element or variable, wrong causality, an input fed twice, a non-Real connection),
    UnitMismatchError and AlgebraicLoopError.
    """
    where = str(system.path)
    variables = {c: {v.name: v for v in md.modelVariables} for c, md in descriptions.items()}

    declared: dict[str, set[str]] = {}
    for name, comp in system.components.items():
        declared[name] = {c.name for c in comp.connectors}
        for c in comp.connectors:
            var = variables[name].get(c.name)
            if var is None:
                raise ConfigurationError(f"{where}: component {name!r} declares connector {c.name!r}, which its "
                                         f"FMU {comp.source.name} does not have")
            if c.kind not in (var.causality, "inout"):
                raise ConfigurationError(f"{where}: connector {name}.{c.name} is declared {c.kind!r} but is an "
                                         f"{var.causality} of {comp.source.name}")
            unit = variable_unit(var)
            if c.unit and unit and c.unit != unit:
                raise UnitMismatchError(f"{where}: connector {name}.{c.name} is declared in {c.unit!r} but "
                                        f"{comp.source.name} has it in {unit!r}")

    def lookup(endpoint) -> object:
        if endpoint.element not in system.components:
            raise ConfigurationError(f"{where}: connection to unknown component {endpoint.element!r}")
        var = variables[endpoint.element].get(endpoint.connector)
        if var is None:
            raise ConfigurationError(f"{where}: component {endpoint.element!r} has no variable "
                                     f"{endpoint.connector!r} (connection {endpoint})")
        if declared[endpoint.element] and endpoint.connector not in declared[endpoint.element]:
            raise ConfigurationError(f"{where}: connection {endpoint}: {endpoint.connector!r} is not among the "
                                     f"connectors component {endpoint.element!r} declares")
        return var

    couplings: list[Coupling] = []
    fanout: dict[str, list[Var]] = defaultdict(list)
    fed: dict[Var, str] = {}
    for conn in system.connections:
        text = f"{conn.start} -> {conn.end}"
        if conn.end.element is None:
            # component output exposed as a system output: nothing to move, it is recorded anyway
            if conn.end.connector not in system.connectors:
                raise ConfigurationError(f"{where}: connection {text}: the system has no connector "
                                         f"{conn.end.connector!r}")
            continue
        target = lookup(conn.end)
        tvar = (conn.end.element, conn.end.connector)
        if tvar in fed:
            raise ConfigurationError(f"{where}: {conn.end} is fed by two connections ({fed[tvar]} and {conn.start})")
        fed[tvar] = str(conn.start)
        tunit = variable_unit(target)
        if conn.start.element is None:
            connector = system.connectors.get(conn.start.connector)
            if connector is None:
                raise ConfigurationError(f"{where}: connection {text}: the system has no connector "
                                         f"{conn.start.connector!r}")
            if target.causality not in SETTABLE_CAUSALITIES:
                raise ConfigurationError(f"{where}: connection {text}: {conn.end} is an {target.causality}, "
                                         "not an input or parameter")
            if connector.unit and tunit and connector.unit != tunit:
                raise UnitMismatchError(f"{where}: connection {text}: unit {connector.unit!r} of {conn.start} "
                                        f"does not match unit {tunit!r} of {conn.end} (no unit conversion)")
            fanout[conn.start.connector].append(tvar)
            continue
        source = lookup(conn.start)
        if source.causality != "output":
            raise ConfigurationError(f"{where}: connection {text}: {conn.start} is an {source.causality}, "
                                     "not an output")
        if target.causality != "input":
            raise ConfigurationError(f"{where}: connection {text}: {conn.end} is an {target.causality}, "
                                     "not an input")
        if source.type not in REAL_TYPES or target.type not in REAL_TYPES:
            raise ConfigurationError(f"{where}: connection {text}: only Real connections are supported "
                                     f"({source.type} -> {target.type})")
        sunit = variable_unit(source)
        if sunit != tunit and sunit is not None and tunit is not None:
            raise UnitMismatchError(f"{where}: connection {text}: unit {sunit!r} of {conn.start} does not "
                                    f"match unit {tunit!r} of {conn.end} (no unit conversion)")
        couplings.append(Coupling((conn.start.element, conn.start.connector), tvar, conn.factor, conn.offset))

    components = list(system.components)

    # variable-level graph: connections plus each FMU's direct dependencies (initialisation)
    nodes: list[Var] = []
    edges: dict[Var, list[Var]] = defaultdict(list)
    for c in components:
        for out, ins in direct_dependencies(descriptions[c], initial=True).items():
            for i in ins:
                edges[(c, i)].append((c, out))
        nodes.extend((c, v.name) for v in descriptions[c].modelVariables
                     if v.causality in ("input", "output"))
    for cp in couplings:
        edges[cp.source].append(cp.target)
    order, left = _toposort(nodes, edges)
    if left:
        cycle = _find_cycle(left, edges)
        raise AlgebraicLoopError(f"{where}: algebraic loop through direct dependencies: "
                                 + " -> ".join(_name(v) for v in cycle))
    rank = {v: i for i, v in enumerate(order)}
    couplings.sort(key=lambda cp: rank[cp.source])

    # component-level graph: A before B when A feeds an input of B that B's outputs depend on
    feedthrough = {c: {i for ins in direct_dependencies(descriptions[c]).values() for i in ins}
                   for c in components}
    cedges: dict[str, list[str]] = defaultdict(list)
    for cp in couplings:
        a, b = cp.source[0], cp.target[0]
        if a != b and cp.target[1] in feedthrough[b] and b not in cedges[a]:
            cedges[a].append(b)
    step_order: list[str] = []
    remaining = list(components)
    while remaining:
        sub_edges = {a: [b for b in cedges.get(a, ()) if b in remaining] for a in remaining}
        done, left = _toposort(remaining, sub_edges)
        step_order.extend(done)
        if not left:
            break
        # a cycle of feedthrough between components (no variable loop): the first in SSD order
        # steps first and sees the others' previous outputs
        step_order.append(left[0])
        remaining = [c for c in left if c != left[0]]

    return Plan(components=components, couplings=couplings, fanout=dict(fanout),
                step_order=step_order, connected_inputs=set(fed))


class _Transfer:
    """All couplings from one source slave to one target slave, moved with one get and one set."""

    __slots__ = ("source", "target", "n", "src_vrs", "dst_vrs", "buf", "factor", "offset", "scaled")

    def __init__(self, source: Slave, target: Slave, couplings: list[Coupling]):
        self.source, self.target = source, target
        self.n = len(couplings)
        self.src_vrs = vr_array([source.variables[c.source[1]].valueReference for c in couplings])
        self.dst_vrs = vr_array([target.variables[c.target[1]].valueReference for c in couplings])
        self.buf = real_array(self.n)
        self.factor = [c.factor for c in couplings]
        self.offset = [c.offset for c in couplings]
        self.scaled = any(c.factor != 1.0 or c.offset != 0.0 for c in couplings)

    def get(self, t: float) -> None:
        s = self.source
        status = s.c_get_real(s.component, self.src_vrs, self.n, self.buf)
        if status:
            s.check(status, "fmi2GetReal", t)
        if self.scaled:
            self.rescale()

    def rescale(self) -> None:
        buf = self.buf
        for i in range(self.n):
            buf[i] = self.factor[i] * buf[i] + self.offset[i]

    def set(self, t: float) -> None:
        d = self.target
        status = d.c_set_real(d.component, self.dst_vrs, self.n, self.buf)
        if status:
            d.check(status, "fmi2SetReal", t)

    def transfer(self, t: float) -> None:
        self.get(t)
        self.set(t)


def _transfers(plan: Plan, slaves: dict[str, Slave]) -> dict[str, list[_Transfer]]:
    """Target component -> its incoming transfers (one per source component)."""
    grouped: dict[tuple[str, str], list[Coupling]] = defaultdict(list)
    for cp in plan.couplings:
        grouped[(cp.source[0], cp.target[0])].append(cp)
    incoming: dict[str, list[_Transfer]] = defaultdict(list)
    for (a, b), cps in grouped.items():
        incoming[b].append(_Transfer(slaves[a], slaves[b], cps))
    return incoming


def propagate_initial_values(plan: Plan, slaves: dict[str, Slave], t0: float) -> None:
    """In initialisation mode: move every connected value in dependency order (one coupling at a
    time, as a later output may depend on an input set just before)."""
    for cp in plan.couplings:
        src, dst = slaves[cp.source[0]], slaves[cp.target[0]]
        buf = real_array(1)
        src.get_real(vr_array([src.variables[cp.source[1]].valueReference]), 1, buf, t0)
        buf[0] = cp.factor * buf[0] + cp.offset
        dst.set_real(vr_array([dst.variables[cp.target[1]].valueReference]), 1, buf, t0)


def zero_connected_inputs(plan: Plan, slaves: dict[str, Slave], t0: float) -> None:
    """In initialisation mode: set every connected input to 0.0 instead of its source's value (the
    start of masters that initialise every connector to zero, such as fmpy.ssp)."""
    zero = real_array(1)
    for cp in plan.couplings:
        dst = slaves[cp.target[0]]
        dst.set_real(vr_array([dst.variables[cp.target[1]].valueReference]), 1, zero, t0)


class GaussSeidel:
    """Each slave in `plan.step_order` gets its inputs from the latest outputs, then steps.

    With the vehicle first and the cable second: the vehicle steps on the cable force of t_k,
    the cable then takes the vehicle's new position (t_k+1) and its force goes to the vehicle in
    the next step.
    """

    name = "gauss-seidel"

    def __init__(self, plan: Plan, slaves: dict[str, Slave], before_step):
        incoming = _transfers(plan, slaves)
        # before_step(component) -> callable(t) setting its time-table inputs, or None
        self._sequence = tuple((slaves[c], tuple(incoming.get(c, ())), before_step(c))
                               for c in plan.step_order)
        # the same, flattened for the hot loop: the C functions and their arguments, bound once
        self._flat = tuple(
            (slave.c_do_step, slave.component, slave,
             tuple((tr.source.c_get_real, tr.source.component, tr.src_vrs, tr.n, tr.buf,
                    tr.target.c_set_real, tr.target.component, tr.dst_vrs, tr) for tr in transfers),
             drive)
            for slave, transfers, drive in self._sequence)

    def step(self, t: float, h: float) -> None:
        for do_step, component, slave, moves, drive in self._flat:
            for get, src, src_vrs, n, buf, put, dst, dst_vrs, tr in moves:
                status = get(src, src_vrs, n, buf)
                if status:
                    tr.source.check(status, "fmi2GetReal", t)
                if tr.scaled:
                    tr.rescale()
                status = put(dst, dst_vrs, n, buf)
                if status:
                    tr.target.check(status, "fmi2SetReal", t)
            if drive is not None:
                drive(t)
            status = do_step(component, t, h, 1)
            if status:
                slave.check(status, "fmi2DoStep", t)


class Jacobi:
    """All slaves step on the inputs of t_k; then all outputs are sampled and all inputs set.

    Sampling every output before setting any input means that an output with direct feedthrough
    (the spring's force, the cable's force) still reflects the input of the previous exchange:
    through such a component Jacobi adds one step of delay compared with Gauss-Seidel.
    """

    name = "jacobi"

    def __init__(self, plan: Plan, slaves: dict[str, Slave], before_step):
        incoming = _transfers(plan, slaves)
        self._slaves = tuple((slaves[c], before_step(c)) for c in plan.components)
        self._transfers = tuple(tr for c in plan.components for tr in incoming.get(c, ()))

    def step(self, t: float, h: float) -> None:
        for slave, drive in self._slaves:
            if drive is not None:
                drive(t)
            status = slave.c_do_step(slave.component, t, h, 1)
            if status:
                slave.check(status, "fmi2DoStep", t)
        t1 = t + h
        for tr in self._transfers:
            tr.get(t1)
        for tr in self._transfers:
            tr.set(t1)


ALGORITHM_CLASSES = {GaussSeidel.name: GaussSeidel, Jacobi.name: Jacobi}
