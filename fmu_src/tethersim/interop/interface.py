"""Can a candidate FMU stand in for a component? An interface check against the component's FMU.

    tethersim check-interface REFERENCE.fmu CANDIDATE.fmu

The reference is the FMU a system's component uses now (e.g. models/UmbilicalCable.fmu), the
candidate the one meant to replace it (e.g. LumpedMassCable.fmu, a C or FMI 3.0 build). Tools and
system files connect variables by name, so the candidate must have, for every input and output of
the reference:

  - a variable of the same name, with the same causality and the same type (FMI 2 Real = FMI 3
    Float64, Integer = Int32, Boolean, String),
  - the same unit (no conversion happens on a connection; a missing unit cannot be checked),
  - at least the reference's direct dependencies of each output (a master orders its steps by them:
    a cable force that no longer declares its dependency on the end position would be read before
    the vehicle has moved), except those on the end velocities (IGNORABLE_DEPENDENCY: a model whose
    drag ignores the cable's motion, as the quasi-static cable with relative_drag = 0, has none), and
    no direct dependency where the reference has none (that can close an algebraic loop the system
    did not have).

Optional variables (OPTIONAL_VARIABLE: the stiffness-aware coupling of design.md section 2, the
cable's end stiffness and damping and the vehicle's inputs for them, the top end's velocity, and the
cable's solver_error_estimate and shape points, diagnostics nothing connects) may be missing: the candidate then works
as before they existed (the force held over a step, a top at rest), and `run --replace` drops their
connections; each is listed as a note.

Each problem is one line naming the variable, what the reference has and what the candidate has.
Notes (not failures) list reference parameters the candidate lacks (a parameter file binding them is
then ignored, SSP rule) and extra direct dependencies of outputs that already have some.
Both FMI 2.0 and FMI 3.0 co-simulation FMUs can be compared with each other.
"""
from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ..master.algorithm import direct_dependencies
from ..master.errors import MasterError
from ..master.slave import read_fmu_description, variable_unit

__all__ = ["InterfaceReport", "check_interface", "is_optional", "replace_component", "main", "OPTIONAL_VARIABLE"]

#: FMI 3 type names -> the FMI 2 name they correspond to (for comparing across versions).
_TYPE_ALIASES = {"Float64": "Real", "Float32": "Real", "Int32": "Integer", "Int64": "Integer",
                 "Int16": "Integer", "Int8": "Integer", "UInt32": "Integer", "UInt16": "Integer",
                 "UInt8": "Integer", "UInt64": "Integer"}
INTERFACE_CAUSALITIES = ("input", "output")
#: Inputs an output of the reference may depend on directly without the candidate's having to: the end
#: velocities, which only drag relative to the cable's motion uses.
IGNORABLE_DEPENDENCY = re.compile(r"(end|top)_v[xyz]")
#: Interface variables a stand-in may lack (see the module docstring).
OPTIONAL_VARIABLE = re.compile(r"(end|cable)_(stiffness|damping)_[xyz]{2}|(end|cable)_ref_v?[xyz]|top_v[xyz]"
                               r"|solver_error_estimate|shape_([xyz]|tension)_\d+")


def is_optional(name: str) -> bool:
    """True if a stand-in may lack the interface variable ``name`` (OPTIONAL_VARIABLE)."""
    return OPTIONAL_VARIABLE.fullmatch(name) is not None


@dataclass
class InterfaceReport:
    """problems: one line each, empty = the candidate can stand in; notes: informative lines;
    missing_optional: the optional interface variables the candidate lacks (their connections go)."""

    reference: Path
    candidate: Path
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    missing_optional: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def lines(self) -> list[str]:
        verdict = (f"{self.candidate.name} can stand in for {self.reference.name}" if self.ok else
                   f"{self.candidate.name} cannot stand in for {self.reference.name}: "
                   f"{len(self.problems)} problem(s)")
        return [verdict] + [f"  problem: {p}" for p in self.problems] + [f"  note: {n}" for n in self.notes]


def _type(variable) -> str:
    return _TYPE_ALIASES.get(variable.type, variable.type)


def _describe(variable) -> str:
    unit = variable_unit(variable)
    return f"{variable.causality} {_type(variable)}" + (f" [{unit}]" if unit else "")


def check_interface(reference: Path, candidate: Path) -> InterfaceReport:
    """Compare candidate with reference (paths of .fmu files); raises MasterError if one cannot be read."""
    reference, candidate = Path(reference), Path(candidate)
    report = InterfaceReport(reference, candidate)
    ref_md = read_fmu_description(reference)
    cand_md = read_fmu_description(candidate)
    problems, notes = report.problems, report.notes
    if cand_md.coSimulation is None:
        problems.append(f"{candidate.name} has no co-simulation interface (model exchange only)")
    if not cand_md.fmiVersion.startswith(("2.", "3.")):
        problems.append(f"FMI {cand_md.fmiVersion}: the master runs FMI 2.0 and 3.0 only")

    ref_vars = {v.name: v for v in ref_md.modelVariables}
    cand_vars = {v.name: v for v in cand_md.modelVariables}
    for name, ref in ref_vars.items():
        if ref.causality not in INTERFACE_CAUSALITIES:
            continue
        cand = cand_vars.get(name)
        if cand is None and is_optional(name):
            report.missing_optional.append(name)
            continue
        if cand is None:
            text = f" ({ref.description})" if ref.description else ""
            problems.append(f"{name}: missing; the reference has {_describe(ref)}{text}")
            continue
        if cand.causality != ref.causality:
            problems.append(f"{name}: causality {cand.causality}, the reference has {ref.causality}")
        if _type(cand) != _type(ref):
            problems.append(f"{name}: type {cand.type}, the reference has {ref.type}")
        ref_unit, cand_unit = variable_unit(ref), variable_unit(cand)
        if ref_unit and not cand_unit:
            problems.append(f"{name}: no unit, the reference has {ref_unit!r}")
        elif ref_unit != cand_unit and ref_unit:
            problems.append(f"{name}: unit {cand_unit!r}, the reference has {ref_unit!r} "
                            "(no conversion on connections)")

    ref_deps = direct_dependencies(ref_md)
    cand_deps = direct_dependencies(cand_md)
    for name, needed in ref_deps.items():
        cand = cand_vars.get(name)
        if cand is None or cand.causality != "output":
            continue   # reported above
        declared = set(cand_deps.get(name, ()))
        missing = [d for d in needed if d not in declared and not IGNORABLE_DEPENDENCY.fullmatch(d)]
        if missing:
            problems.append(f"{name}: does not declare its direct dependency on {', '.join(missing)} "
                            "(the master orders the steps by it)")
        extra = sorted(declared - set(needed))
        if extra and not needed:
            problems.append(f"{name}: depends directly on {', '.join(extra)}; the reference has no direct "
                            "feedthrough (this can close an algebraic loop)")
        elif extra:
            notes.append(f"{name}: also depends directly on {', '.join(extra)}")

    if report.missing_optional:
        notes.append("optional interface variables the candidate does not have (their connections are dropped; "
                     "it works as without them): " + ", ".join(report.missing_optional))
    missing_parameters = [n for n, v in ref_vars.items() if v.causality == "parameter" and n not in cand_vars]
    if missing_parameters:
        notes.append("reference parameters the candidate does not have (bindings to them are ignored): "
                     + ", ".join(missing_parameters))
    return report


def replace_component(system, name: str, fmu: Path, where: str | None = None):
    """``system`` (a master SystemDescription) with its component ``name`` run from ``fmu``, after the
    interface check: ConfigurationError (prefixed by ``where``) if the FMU cannot stand in; the
    connections and connectors of optional variables the FMU lacks are dropped."""
    from ..master import ConfigurationError

    fmu = Path(fmu)
    where = where or f"component {name} from {fmu}"
    if name not in system.components:
        raise ConfigurationError(f"{where}: no component {name!r} in {system.name} "
                                 f"(components: {', '.join(system.components)})")
    components = dict(system.components)
    report = check_interface(components[name].source, fmu)
    if not report.ok:
        more = f" (and {len(report.problems) - 1} more; see tethersim check-interface)" \
            if len(report.problems) > 1 else ""
        raise ConfigurationError(f"{where}: it cannot stand in for {components[name].source.name}: "
                                 f"{report.problems[0]}{more}")
    missing = set(report.missing_optional)
    components[name] = dataclasses.replace(
        components[name], source=fmu.resolve(),
        connectors=tuple(c for c in components[name].connectors if c.name not in missing))
    connections = [c for c in system.connections
                   if not any(end.element == name and end.connector in missing for end in (c.start, c.end))]
    return dataclasses.replace(system, components=components, connections=connections)


def main(argv: list[str] | None = None) -> int:
    """Exit code 0: the candidate can stand in; 1: it cannot, or a file cannot be read."""
    parser = argparse.ArgumentParser(prog="tethersim check-interface", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("reference", type=Path, help="the FMU the component uses now")
    parser.add_argument("candidate", type=Path, help="the FMU meant to replace it")
    args = parser.parse_args(argv)
    try:
        report = check_interface(args.reference, args.candidate)
    except MasterError as exc:
        print(f"tethersim: error: {exc}", file=sys.stderr)
        return 1
    print("\n".join(report.lines()))
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
