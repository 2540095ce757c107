"""The raster compiler: per-material greyscale layer images for open and research inkjet RIPs.

It plans like the inkjet target (printer profile, grid, materials: :mod:`wfab.compilers.inkjet.planning`)
and runs the same shared voxel run and allocators (:mod:`wfab.compilers.shared.voxel_run`), so a 1-bit
halftone of material m is exactly the set of voxels the inkjet stack colours m for the same seed and
dither. Contone (8/16 bit) images carry each material's requested fraction instead, for RIPs that
halftone themselves. ``manifest.json`` follows the inkjet schema.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

from wfab.compilers.contract import Manifest, Progress, no_progress, register_compiler
from wfab.compilers.inkjet.compiler import InkjetCompiler
from wfab.compilers.inkjet.planning import InkjetPlan, make_plan
from wfab.compilers.inkjet.slab_kernel import TILE, InkjetKernel
from wfab.compilers.raster.options import DEPTHS, FORMATS, RasterOptions
from wfab.compilers.raster.writer import RasterStackWriter, safe_name
from wfab.compilers.shared.voxel_run import VoxelRun
from wfab.compilers.staging import staged_output
from wfab.errors import PlanError


@register_compiler
class RasterCompiler(InkjetCompiler):
    """Per-material bitmaps (1-bit halftone) or contone images (8/16-bit) per layer, TIFF or PNG.

    Required attributes and resolution (the printer's default material for a geometry-only design) are the
    inkjet target's; planning adds the image options; running writes images instead of a PNG stack.
    """

    name = "raster"
    Options = RasterOptions
    description = "per-material greyscale TIFF/PNG layers (1-bit halftone or 8/16-bit contone) for open RIPs"

    def plan(self, design, options: RasterOptions, out: Path | None = None) -> InkjetPlan:
        if options.depth not in DEPTHS:
            raise PlanError(f"unknown depth {options.depth!r}", "raster options", "use 1, 8 or 16 bits")
        if options.format not in FORMATS:
            raise PlanError(f"unknown image format {options.format!r}", "raster options",
                            f"use one of {', '.join(FORMATS)}")
        if options.gcvf:
            raise PlanError("the raster target writes per-material images, not a GrabCAD .gcvf archive",
                            "raster options", "drop --gcvf, or compile with --target inkjet for Voxel Print")
        if options.depth > 1:
            options = dataclasses.replace(options, fidelity=False)
        return dataclasses.replace(make_plan(design, options, out), target="raster")

    def run(self, plan: InkjetPlan, out: Path, progress: Progress | None = None) -> Manifest:
        progress = progress or no_progress
        started, options = time.perf_counter(), plan.options
        workers = options.workers or os.cpu_count() or 1
        contone = options.depth > 1
        progress("prepare kernel", 0.0)
        voxels = VoxelRun(plan, InkjetKernel(plan, keep_fractions=contone), progress, TILE)
        progress("prepare kernel", 1.0)
        names = [m.name for m in plan.materials]
        with staged_output(out) as folder:
            with RasterStackWriter(folder, names, plan.grid.voxel, options.depth, options.format, options.prefix,
                                   workers) as writer:
                for slab in voxels.slabs(workers):
                    if contone:
                        writer.write_fractions(slab.fractions, slab.labels > 0)
                    else:
                        writer.write_labels(slab.labels)
                progress("write", 0.0)
                files = writer.close()
            progress("write", 1.0)
            manifest = _manifest(plan, out, folder, files, writer, voxels, started)
        return manifest


def _manifest(plan: InkjetPlan, out: Path, folder: Path, files: list[Path], writer: RasterStackWriter,
              voxels: VoxelRun, started: float) -> Manifest:
    options, timings = plan.options, voxels.timings
    timings["total_wall_s"] = time.perf_counter() - started
    materials = [{"name": m.name, "role": m.role, "rgba": list(m.rgba), "folder": safe_name(m.name),
                  "voxels": float(writer.counts[i]) if options.depth > 1 else int(writer.counts[i])}
                 for i, m in enumerate(plan.materials)]
    fidelity, color, summary = voxels.reports()
    nz, ny, nx = plan.grid_zyx
    data = {**plan.describe(), "materials": materials, "slices": writer.layers, "first_layer": 0,
            "depth": options.depth, "format": options.format, "dpi": list(writer.dpi),
            "voxels": {"grid": nx * ny * nz, "inside": voxels.inside_voxels},
            "timings": timings, "fidelity": fidelity, "color_fidelity": color, "summary": summary,
            "samples_per_second": nx * ny * nz / max(timings["total_wall_s"], 1e-9),
            "axes": "image k = layer k from the plate up; image column = +x; image row 0 = largest y; "
                    "one folder per material"}
    written = [str(f.relative_to(folder)) for f in files] + ["manifest.json"]
    manifest = Manifest("raster", str(out), written, data)
    manifest.write(folder / "manifest.json")
    return manifest
