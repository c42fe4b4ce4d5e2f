"""Write a system for other tool chains in one folder (what a `tethersim export` command needs).

    from tethersim.master import read_system
    from tethersim.interop.bundle import export_system
    files = export_system(read_system("models/TetheredVehicle.ssd"), Path("export"))

The folder then holds the FMUs and, for each peer:

- libcosim / OSP: ``OspSystemStructure.xml`` and ``<Model>_OspModelDescription.xml`` of every FMU
  whose model has an OSP description (the tether models); when the system holds one vehicle and one
  cable, the tether connections become VariableGroupConnections;
- SSP masters that read less of SSP (libcosim's SSP loader, fmpy.ssp): ``<name>.ssd``, ``<name>.ssp``
  (flat, see `tethersim.interop.ssd`) and ``<name>_parameters.ssv`` for fmpy.ssp;
- fmu-manipulation-toolbox: ``<name>_container.json`` for ``fmucontainer -container`` (the inputs the
  default experiment's time table drives are exposed as container inputs, ``<component>_<variable>``);
- fmpy.ssp, when the default experiment has a time table: ``<name>_fmpy.ssp``, the flat system plus
  one system input connector per table column (``<component>_<variable>``), since fmpy.ssp drives
  only system inputs (libcosim refuses these connectors, hence a file of its own);
- the default experiment's time table (manoeuvre), if any, as a libcosim scenario
  ``<name>_scenario.json`` (`tethersim.interop.scenario`); the SSP and container files carry no table.
"""
from __future__ import annotations

import json
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from . import container, export, osp, ssd, tether


@dataclass(frozen=True)
class ExportedFiles:
    folder: Path
    fmus: tuple[Path, ...]
    osp_system: Path
    osp_model_descriptions: tuple[Path, ...]
    ssd: Path
    ssp: Path
    parameter_set: Path
    container: Path
    scenario: Path | None = None
    fmpy_ssp: Path | None = None


def _default_descriptions() -> dict[str, osp.OspModelDescription]:
    return {m: tether.tether_model_description(m) for m in (tether.VEHICLE_MODEL, tether.CABLE_MODEL)}


def export_system(system: Any, out_dir: Path, step_size: float | None = None,
                  descriptions: Mapping[str, osp.OspModelDescription] | None = None,
                  container_outputs: Sequence[str] | None = None) -> ExportedFiles:
    """Write `system` (a tethersim.master SystemDescription) for libcosim, fmpy.ssp and
    fmucontainer into out_dir (created; the FMUs are copied there).

    descriptions: OSP model description by FMU model name (default: the tether models).
    container_outputs: `component.variable` names the container exposes (default: every output)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    descriptions = _default_descriptions() if descriptions is None else descriptions
    name = system.name or Path(system.path).stem
    fmus = []
    for component in system.components.values():
        target = out_dir / Path(component.source).name
        if Path(component.source).resolve() != target.resolve():
            shutil.copyfile(component.source, target)
        fmus.append(target)
    local = replace(system, components={n: replace(c, source=out_dir / Path(c.source).name)
                                        for n, c in system.components.items()})
    plain = export.system_from_ssp(local, out_dir, step_size)
    models, written = {}, []
    for simulator in plain.simulators:
        interface = osp.FmuInterface.from_fmu(out_dir / simulator.source)
        description = descriptions.get(interface.model_name)
        if description is not None:
            path = osp.write_model_description(description, out_dir)
            if path not in written:
                written.append(path)
        models[simulator.name] = osp.Model(interface, description)
    by_model = {}
    for simulator_name, model in models.items():
        by_model.setdefault(model.fmu.model_name, []).append(simulator_name)
    vehicles, cables = by_model.get(tether.VEHICLE_MODEL, []), by_model.get(tether.CABLE_MODEL, [])
    grouped = plain
    if len(vehicles) == 1 and len(cables) == 1 and all(models[s].description is not None for s in vehicles + cables):
        grouped = export.use_group_connections(plain, tether.tether_connections(vehicles[0], cables[0]), models)
    osp_path = osp.write_system_structure(grouped, out_dir / osp.SYSTEM_STRUCTURE_FILE)
    ssd_path = out_dir / f"{name}.ssd"
    ssd_path.write_bytes(ssd.flat_ssd_xml(grouped, models, name))
    ssp_path = ssd.write_ssp(grouped, models, out_dir, out_dir / f"{name}.ssp", name)
    ssv_path = out_dir / f"{name}_parameters.ssv"
    ssv_path.write_bytes(ssd.parameter_set_xml(grouped))
    if container_outputs is None:
        container_outputs = [f"{s}.{v.name}" for s, m in models.items() for v in m.fmu.variables.values()
                             if v.causality == "output"]
    experiment = system.experiment
    table_columns = ()
    if experiment.input is not None:
        from tethersim.master.inputs import TimeTable

        columns = TimeTable.from_csv(experiment.input, experiment.interpolation or "linear").columns
        # component inputs only: a column named after a system connector has no place in the flat exports
        table_columns = tuple(c for c in columns if "." in c)
    description = container.container_description(grouped, container_outputs, f"{name}Container.fmu", models,
                                                   inputs=table_columns)
    container_path = out_dir / f"{name}_container.json"
    container_path.write_text(json.dumps(description, indent=2) + "\n")
    scenario_path = None
    if experiment.input is not None and experiment.stop_time is not None:
        from .scenario import write_scenario

        scenario_path = write_scenario(experiment.input, out_dir / f"{name}_scenario.json", grouped.base_step_size,
                                       experiment.stop_time, experiment.start_time,
                                       experiment.interpolation or "linear")
    fmpy_path = None
    if table_columns:
        inputs = [osp.Endpoint(*column.split(".", 1)) for column in table_columns]
        fmpy_path = ssd.write_ssp(grouped, models, out_dir, out_dir / f"{name}_fmpy.ssp", name, inputs)
    return ExportedFiles(out_dir, tuple(fmus), osp_path, tuple(written), ssd_path, ssp_path, ssv_path,
                         container_path, scenario_path, fmpy_path)
