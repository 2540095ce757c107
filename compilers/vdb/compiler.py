"""The VDB compiler: sparse grids of the design's SDF and attribute fields for Blender, Houdini and ParaView.

``OUT/<name>.vdb`` (OpenVDB) and ``OUT/<name>.nvdb`` (NanoVDB, one segment per grid) hold the same grids in world
millimetres (voxel size and translation in the grid transform): ``sdf`` (a level set, active over the body and a
narrow band outside, background = the band's width), then each attribute inside the body
(:mod:`wfab.compilers.vdb.channels` names them). ``manifest.json`` lists grids, active voxel counts and sources.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from wfab.analysis.catalog import attribute_catalog
from wfab.compilers.contract import Compiler, Manifest, Plan, Progress, no_progress, register_compiler
from wfab.compilers.shared.preflight import check_grid
from wfab.compilers.staging import staged_output
from wfab.compilers.vdb.channels import sample_channels
from wfab.compilers.vdb.options import FORMATS, VdbOptions
from wfab.compilers.vdb.writers import openvdb_python, write_nvdb, write_vdb
from wfab.errors import PlanError
from wfab.kernels.device import resolve_device
from wfab.kernels.grid import Grid


@register_compiler
class VdbCompiler(Compiler):
    """OpenVDB / NanoVDB grids of the SDF and of each attribute."""

    name = "vdb"
    Options = VdbOptions
    description = "OpenVDB .vdb and NanoVDB .nvdb grids of the SDF and attribute fields (world mm)"

    def required_attributes(self, design, options: VdbOptions) -> set[str]:
        return set(_attribute_names(options) or ())

    def plan(self, design, options: VdbOptions, out: Path | None = None) -> Plan:
        formats = [f.strip() for f in options.formats.split(",") if f.strip()]
        if not formats or any(f not in FORMATS for f in formats):
            raise PlanError(f"unknown formats {options.formats!r}", "vdb options", "use vdb, nvdb or vdb,nvdb")
        if not options.voxel > 0 or not options.band >= 1:
            raise PlanError(f"voxel must be > 0 mm and band >= 1 voxel, got {options.voxel}, {options.band}",
                            "vdb options", "e.g. --voxel 0.5 --band 3")
        if not options.name.replace("-", "_").isidentifier():
            raise PlanError(f"file name {options.name!r} is not a plain name", "vdb options", "use letters and _")
        band_mm = options.band * options.voxel
        grid = Grid.covering(design, options.voxel, padding=band_mm)
        check_grid(grid, "vdb grid")
        names = _attribute_names(options)
        if names is None:
            names = sorted({key.split(":")[0] for key in attribute_catalog(design.node)})
        python = openvdb_python() if "vdb" in formats else None  # a missing writer fails before any sampling
        details = {"grid": grid, "band_mm": band_mm, "attributes": names, "formats": formats, "python": python,
                   "device": resolve_device(options.device)}
        return Plan("vdb", design, options, details)

    def run(self, plan: Plan, out: Path, progress: Progress | None = None) -> Manifest:
        progress, started, details, options = progress or no_progress, time.perf_counter(), plan.details, plan.options
        grid = details["grid"]
        channels = sample_channels(plan.design, grid, details["attributes"], details["band_mm"], details["device"],
                                   options.workers, progress)
        timings = {"sample_s": time.perf_counter() - started}
        translation = (np.asarray(grid.origin) + 0.5 * options.voxel).tolist()
        sources = {c.name: "signed distance (mm)" if c.kind == "level_set" else f"attribute, {c.units}"
                   for c in channels}
        files = []
        with staged_output(out) as folder:
            if "vdb" in details["formats"]:
                tick = time.perf_counter()
                write_vdb(folder / f"{options.name}.vdb", channels, options.voxel, translation, sources,
                          details["python"])
                files.append(f"{options.name}.vdb")
                timings["vdb_s"] = time.perf_counter() - tick
            if "nvdb" in details["formats"]:
                tick = time.perf_counter()
                write_nvdb(folder / f"{options.name}.nvdb", channels, options.voxel, translation, details["device"])
                files.append(f"{options.name}.nvdb")
                timings["nvdb_s"] = time.perf_counter() - tick
            timings["total_wall_s"] = time.perf_counter() - started
            data = {"voxel_mm": options.voxel, "band_mm": details["band_mm"], "translation_mm": translation,
                    "index_to_world": "world = translation + voxel * (i, j, k) (voxel centres)",
                    "sampling_grid": {"origin_mm": list(grid.origin), "shape_xyz": list(grid.shape)},
                    "grids": [{"name": c.name, "kind": c.kind, "units": c.units, "background": c.background,
                               "active_voxels": c.active} for c in channels], "timings": timings,
                    "summary": _summary(channels, options.voxel)}
            manifest = Manifest("vdb", str(out), files + ["manifest.json"], data)
            manifest.write(folder / "manifest.json")
        return manifest


def _attribute_names(options: VdbOptions) -> list[str] | None:
    if options.attributes is None:
        return None
    return [name.strip() for name in options.attributes.split(",") if name.strip()]


def _summary(channels, voxel: float) -> str:
    names = ", ".join(c.name for c in channels)
    return f"{len(channels)} grids at {voxel:g} mm ({names}); sdf {channels[0].active} active voxels"
