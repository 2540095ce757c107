"""The FE compiler: a hexahedral voxel mesh of the body with per-element elastic properties, for FE solvers.

The element grid is the slab grid coarsened by whole voxels (:func:`wfab.compilers.fea.mesh.element_grid`);
properties are the design's fields at element centres (``requested``) or the inkjet allocation homogenised per
element (``realised``, the requested fields kept beside). Files: ``model.inp`` (CalculiX/Abaqus), ``model.xdmf``
+ ``model.h5`` and ``model.vtu`` (cell fields), ``manifest.json``; ``--solve`` runs CalculiX on the deck.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from wfab.analysis.catalog import attribute_catalog
from wfab.compilers.contract import Compiler, Manifest, Plan, Progress, no_progress, register_compiler
from wfab.compilers.fea import properties as props
from wfab.compilers.fea.calculix import ccx_path
from wfab.compilers.fea.mesh import conform_to_surface, element_grid, hex_mesh, support_constraints
from wfab.compilers.fea.options import ELEMENT_TYPES, FORMATS, MATERIAL_MODES, PROPERTIES, FeaOptions
from wfab.compilers.fea.writers import (
    LoadCase,
    material_sets,
    meshio_mesh,
    require_meshio,
    write_cell_files,
    write_inp,
)
from wfab.compilers.inkjet.options import COARSE_CELLS
from wfab.compilers.inkjet.planning import make_plan
from wfab.compilers.inkjet.printers import load_printer, validate_voxel
from wfab.compilers.staging import staged_output
from wfab.errors import PlanError, ResolutionError
from wfab.kernels.device import resolve_device
from wfab.kernels.grid import Grid
from wfab.kernels.sampling import attribute_requests, sample
from wfab.translation.model import translate
from wfab.translation.resolver import explain_chain, find_chain, regions, resolve_for


@register_compiler
class FeaCompiler(Compiler):
    """Hexahedral FE models (CalculiX/Abaqus ``.inp``, XDMF + HDF5, VTU) with E, nu and density per element."""

    name = "fea"
    requires = frozenset({"modulus"})
    Options = FeaOptions
    description = "hexahedral FE model (CalculiX/Abaqus .inp, XDMF+HDF5, VTU) with per-element E, nu, density"

    def resolve(self, design, options: FeaOptions, workflow: str | None = None):
        """Modulus where a chain exists (regions with only fractions are mixed from them), the fractions for
        realised properties, and Poisson ratio and density where a chain exists."""
        self.chains = {}
        shape = _resolve_optional(design, "modulus", workflow, self.chains)
        if not any(key.startswith(("modulus:", "volume_fractions:")) for key in attribute_catalog(shape.node)):
            try:
                resolve_for(design, {"modulus"}, workflow)
            except ResolutionError as error:  # name the routes to a modulus, and the fractions this target mixes
                raise ResolutionError(error.what, error.where, f"{error.hint}; or attach volume_fractions (the fea "
                                      "target mixes them per element, --homogenise)") from error
        if options.properties == "realised":
            shape = resolve_for(shape, {"volume_fractions"}, workflow)
        for name in ("poisson_ratio", "density"):
            shape = _resolve_optional(shape, name, workflow, self.chains)
        return shape

    def plan(self, design, options: FeaOptions, out: Path | None = None) -> Plan:
        _check_options(options)
        require_meshio()  # missing tools fail before any sampling
        if options.solve:
            ccx_path()
        voxel_grid = Grid.covering(design, slab_voxel(options))
        grid, cells = element_grid(voxel_grid, options.element_size)
        catalog = attribute_catalog(design.node)
        names = [n for n in ("modulus", "poisson_ratio", "density", "volume_fractions")
                 if any(key.split(":")[0] == n for key in catalog)]
        inkjet = make_plan(design, dataclasses.replace(options, color=False)) if options.properties == "realised" \
            else None
        details = {"grid": grid, "cells": cells, "voxel_grid": voxel_grid, "attributes": names, "inkjet": inkjet,
                   "device": resolve_device(options.device), "chains": dict(getattr(self, "chains", {}))}
        return Plan("fea", design, options, details)

    def run(self, plan: Plan, out: Path, progress: Progress | None = None) -> Manifest:
        progress, started, options = progress or no_progress, time.perf_counter(), plan.options
        details = plan.details
        inside, values, defined = props.sample_elements(plan.design, details["grid"], details["attributes"],
                                                        details["device"], options.workers, progress)
        mesh, conformed = hex_mesh(details["grid"], inside), None
        if options.conform:
            distance = lambda points: sample(plan.design, points, [], device=details["device"]).sdf  # noqa: E731
            mesh, conformed = conform_to_surface(mesh, distance)
        materials = _fraction_materials(plan.design, details["attributes"])
        requested = props.requested_properties(plan.design, details["grid"], inside, values, defined, materials,
                                               options, details["chains"])
        chosen, fields = requested, requested.fields()
        if details["inkjet"] is not None:
            chosen, fields = _realised(details, inside, requested, options, progress)
        timings = {"properties_s": time.perf_counter() - started}
        with staged_output(out) as folder:
            manifest = _write(folder, out, plan, mesh, chosen, fields, timings, progress, conformed)
        return manifest


def slab_voxel(options: FeaOptions) -> tuple[float, float, float]:
    """The slab grid's voxel (mm) the elements align with: the inkjet target's for the same options."""
    printer = load_printer(options.printer)
    if options.voxel is not None and options.coarse:
        raise PlanError("give either voxel or coarse, not both", "fea options", "drop one of them")
    pitch = printer.pitch_for(options.mode)
    if options.coarse:
        return tuple(p * c for p, c in zip(pitch, COARSE_CELLS, strict=True))
    if options.voxel is None:
        return pitch
    validate_voxel(printer, tuple(float(v) for v in options.voxel), options.mode)
    return tuple(float(v) for v in options.voxel)


def _applied_models(node, key: str) -> list[str]:
    """Cache ids (``name@version:hash``) and policies of the translations already applied that output ``key``."""
    found, stack, seen = [], [node], set()
    while stack:
        current = stack.pop()
        if id(current) in seen:
            continue
        seen.add(id(current))
        if current.op == "translate_attrs" and key in current.static[1]:
            found.append(f"{current.static[0]} (policy {current.static[3]})")
        stack.extend(current.children)
    return found


def _resolve_optional(design, name: str, workflow: str | None, chains: dict[str, str]):
    """``design`` with ``name`` resolved in every region that has a chain to it (others keep what they have)."""
    applied = _applied_models(design.node, f"{name}:scalar")
    if applied:
        chains[name] = "translated by " + ", ".join(applied)
    try:
        resolved = resolve_for(design, {name}, workflow)
        if not applied:
            chains[name] = "; ".join(line.strip() for line in explain_chain(design, [name], workflow).splitlines()[1:])
        return resolved
    except ResolutionError:
        pass
    for region in regions(design.node):
        try:
            chain = find_chain(region.keys, [name], workflow)
        except ResolutionError:
            continue
        for model in chain.steps:
            design = translate(design, model)
    return design


def _check_options(options: FeaOptions) -> None:
    for name, value, allowed in (("properties", options.properties, PROPERTIES),
                                 ("materials", options.materials, MATERIAL_MODES),
                                 ("element_type", options.element_type, ELEMENT_TYPES)):
        if value not in allowed:
            raise PlanError(f"unknown {name} {value!r}", "fea options", f"use one of {', '.join(allowed)}")
    unknown = [f for f in _formats(options) if f not in FORMATS]
    if unknown or not _formats(options):
        raise PlanError(f"unknown formats {unknown or options.formats!r}", "fea options",
                        f"use a comma-separated list of {', '.join(FORMATS)}")
    if options.bins < 1:
        raise PlanError(f"bins must be at least 1, got {options.bins}", "fea options")
    if (options.fixed is None) != (options.loaded is None) or (options.loaded is None) != (options.load is None):
        raise PlanError("a load case needs --fixed, --loaded and --load together", "fea options",
                        "e.g. --fixed xmin --loaded xmax --load 100,0,0")
    if options.solve and options.fixed is None:
        raise PlanError("--solve needs a load case", "fea options", "add --fixed, --loaded and --load")


def _formats(options: FeaOptions) -> list[str]:
    return [f.strip() for f in options.formats.split(",") if f.strip()]


def _fraction_materials(design, names: list[str]) -> tuple[str, ...]:
    if "volume_fractions" not in names:
        return ()
    return tuple(sorted(attribute_catalog(design.node)["volume_fractions:fractions"].materials))


def _realised(details, inside, requested, options, progress):
    inkjet = details["inkjet"]
    counts = props.count_realised(inkjet, details["cells"], details["grid"].shape, progress, options.workers)
    counts = counts[inside]
    (request,) = attribute_requests(inkjet.design, [inkjet.attribute])
    names = list(request.materials)  # the design's names, in label order (the palette's entries are the printer's)
    realised = props.realised_properties(counts, names, options)
    empty = realised.extra["fill_fraction"] == 0
    for name in props.PROPERTY_NAMES:  # elements whose centre is inside but no voxel was printed
        getattr(realised, name)[empty] = getattr(requested, name)[empty]
    realised.extra["unfilled_elements"] = int(empty.sum())
    fields = {**realised.fields(), **requested.fields("_requested"),
              **{k: v for k, v in realised.extra.items() if isinstance(v, np.ndarray)}}
    return realised, fields


def _load_case(mesh, options: FeaOptions) -> LoadCase | None:
    if options.fixed is None:
        return None
    nodes, forces = mesh.face_loads(options.loaded, np.asarray(options.load, float))
    return LoadCase(support_constraints(mesh, options.fixed, options.support), nodes, forces, options.fixed,
                    options.loaded)


def _write(folder: Path, out: Path, plan: Plan, mesh, chosen, fields, timings, progress, conformed) -> Manifest:
    options, tick = plan.options, time.perf_counter()
    progress("write", 0.0)
    sets = material_sets(chosen.modulus, chosen.poisson_ratio, chosen.density, options.materials, options.bins)
    fields = {**fields, "material": sets.assignment + 1}
    full = meshio_mesh(mesh, fields, sets)
    load, files = _load_case(mesh, options), []
    if "inp" in _formats(options):
        write_inp(folder / "model.inp", full, sets, options.element_type, load)
        files.append("model.inp")
    files += write_cell_files(folder, meshio_mesh(mesh, fields), _formats(options))
    timings["write_s"] = time.perf_counter() - tick
    progress("write", 1.0)
    solution = _solve(folder, load, mesh) if options.solve else None
    data = {**_manifest_data(plan, mesh, chosen, sets, load, solution, timings), "conformed": conformed}
    if solution is not None:  # the solver's own files (.dat, .frd, .sta, .cvg, .12d ...)
        files = sorted(p.name for p in folder.iterdir() if p.is_file() and p.name != "manifest.json")
    manifest = Manifest("fea", str(out), files + ["manifest.json"], data)
    manifest.write(folder / "manifest.json")
    return manifest


def _solve(folder: Path, load: LoadCase, mesh) -> dict:
    from wfab.compilers.fea.calculix import solve

    tick = time.perf_counter()
    displacement = solve(folder / "model.inp")
    on_face = np.array([displacement[int(n) + 1] for n in load.loaded_nodes])
    weights = np.linalg.norm(load.forces, axis=1)
    mean = (on_face * weights[:, None]).sum(axis=0) / max(weights.sum(), 1e-300)
    return {"solver": "CalculiX ccx", "seconds": time.perf_counter() - tick,
            "loaded_face_mean_displacement_mm": mean.tolist(),
            "loaded_face_max_displacement_mm": float(np.linalg.norm(on_face, axis=1).max())}


def _manifest_data(plan: Plan, mesh, chosen, sets, load, solution, timings) -> dict:
    grid, options = plan.details["grid"], plan.options
    ranges = {name: {"min": float(getattr(chosen, name).min()), "max": float(getattr(chosen, name).max())}
              for name in props.PROPERTY_NAMES}
    summary = (f"{len(mesh.cells)} {options.element_type} elements of {' x '.join(f'{e:.3g}' for e in grid.voxel)} mm, "
               f"{len(sets.members)} materials, modulus {ranges['modulus']['min']:.4g}-{ranges['modulus']['max']:.4g}"
               f" MPa ({options.properties})")
    if solution is not None:
        moved = solution["loaded_face_mean_displacement_mm"]
        summary += f"; CalculiX: the loaded face moved ({', '.join(f'{u:.4g}' for u in moved)}) mm on average"
    return {"properties": options.properties, "sources": chosen.sources, "ranges": ranges, "summary": summary,
            "element_grid": {"origin_mm": list(grid.origin), "element_mm": list(grid.voxel),
                             "shape_xyz": list(grid.shape), "voxels_per_element": list(plan.details["cells"]),
                             "slab_voxel_mm": list(plan.details["voxel_grid"].voxel)},
            "elements": int(len(mesh.cells)), "nodes": int(len(mesh.points)), "element_type": options.element_type,
            "materials": len(sets.members), "material_mode": options.materials,
            "units": {"length": "mm", "force": "N", "stress": "MPa", "density": "tonne/mm^3 (inp), g/cm^3 (fields)"},
            "load_case": None if load is None else {"fixed": load.fixed, "support": options.support,
                                                    "loaded": load.loaded, "load_n": list(options.load)},
            "solution": solution, "unfilled_elements": chosen.extra.get("unfilled_elements", 0),
            "elements_beyond_liquid_limit": chosen.extra.get("elements_beyond_liquid_limit", 0),
            "timings": {**timings, "total_wall_s": sum(timings.values())}}
