"""The inkjet compiler: volume fractions (or RGBA colour) → one material per voxel → RGBA PNG slice stack
for GrabCAD Voxel Print, a ``.gcvf`` archive and ``manifest.json`` with the fidelity report.

Streaming: the shared voxel run (:mod:`wfab.compilers.shared.voxel_run`) evaluates slabs of layers with the
fused kernel while earlier slabs are encoded to PNG by worker threads, so memory stays bounded at any print
size. Axis conventions are those of :mod:`wfab.kernels.grid`.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from wfab.analysis.catalog import attribute_catalog
from wfab.compilers.contract import Compiler, Manifest, Progress, no_progress, register_compiler
from wfab.compilers.inkjet.gcvf import write_gcvf
from wfab.compilers.inkjet.options import InkjetOptions
from wfab.compilers.inkjet.planning import DEFAULT_MATERIAL_NOTE, InkjetPlan, make_plan, uses_color
from wfab.compilers.inkjet.printers import load_printer
from wfab.compilers.inkjet.slab_kernel import TILE, InkjetKernel
from wfab.compilers.shared.materials import palette_rgba
from wfab.compilers.shared.png_stack import SliceStackWriter
from wfab.compilers.shared.voxel_run import VoxelRun
from wfab.compilers.staging import staged_output
from wfab.design.fields import fractions


@register_compiler
class InkjetCompiler(Compiler):
    """Material jetting (Stratasys J750/J850/J55 Voxel Print)."""

    name = "inkjet"
    requires = frozenset({"volume_fractions"})
    Options = InkjetOptions
    description = "voxel slice stacks (RGBA PNG + .gcvf) for GrabCAD Voxel Print"

    def required_attributes(self, design, options: InkjetOptions) -> set[str]:
        return {"color_rgba"} if uses_color(design, options) else {"volume_fractions"}

    def resolve(self, design, options: InkjetOptions, workflow: str | None = None):
        """As every compiler; a design with no attribute at all prints in the printer's default material."""
        if not attribute_catalog(design.node):
            material = load_printer(options.printer).default_material
            design = design.with_attribute("volume_fractions", fractions(**{material: 1.0})).named(
                f"{DEFAULT_MATERIAL_NOTE} {material}")
        return super().resolve(design, options, workflow)

    def plan(self, design, options: InkjetOptions, out: Path | None = None) -> InkjetPlan:
        return make_plan(design, options, out)

    def run(self, plan: InkjetPlan, out: Path, progress: Progress | None = None) -> Manifest:
        return InkjetRun(plan, Path(out), progress or no_progress).execute()


class InkjetRun:
    """One execution of an inkjet plan into ``out``."""

    def __init__(self, plan: InkjetPlan, out: Path, progress: Progress):
        self.plan, self.out, self.progress = plan, out, progress
        progress("prepare kernel", 0.0)
        self.voxels = VoxelRun(plan, InkjetKernel(plan, host_labels=False), progress, TILE)
        progress("prepare kernel", 1.0)

    def execute(self) -> Manifest:
        started = time.perf_counter()
        options = self.plan.options
        workers = options.workers or os.cpu_count() or 1
        palette = palette_rgba(self.plan.materials)
        with staged_output(self.out) as folder:
            with SliceStackWriter(folder, options.prefix, palette, workers=workers, min_slices=options.min_slices,
                                  keep_empty=options.keep_empty, compressor=options.compressor) as writer:
                for slab in self.voxels.slabs(workers):
                    writer.write_slab(slab.labels, slab.rows, owned=True, counts=slab.counts)  # fresh per slab
                self.progress("encode", 0.0)
                files = writer.close()
            self.progress("encode", 1.0)
            manifest = self._manifest(folder, files, writer, started)
        manifest.out = str(self.out)
        return manifest

    def _manifest(self, folder: Path, files: list[Path], writer: SliceStackWriter, started: float) -> Manifest:
        plan, options, timings = self.plan, self.plan.options, self.voxels.timings
        counts = writer.voxel_counts
        materials = [{"name": m.name, "role": m.role, "rgba": list(m.rgba), "voxels": int(counts[i + 1])}
                     for i, m in enumerate(plan.materials)]
        written = [f.name for f in files]
        if options.gcvf:
            tick = time.perf_counter()
            background = tuple(int(v) for v in palette_rgba(plan.materials)[0])
            archive = write_gcvf(folder / "print.gcvf", files, plan.printer, options.mode,
                                 [(m, int(counts[i + 1])) for i, m in enumerate(plan.materials)],
                                 prefix=options.prefix, background=background,
                                 preview_voxel_mm=None if plan.printable else plan.grid.voxel)
            timings["gcvf_wall_s"] = time.perf_counter() - tick
            written.append(archive.name)
        timings.update(encode_thread_s=writer.encode_seconds, write_thread_s=writer.write_seconds,
                       total_wall_s=time.perf_counter() - started)
        fidelity, color, summary = self.voxels.reports()
        nz, ny, nx = plan.grid_zyx
        data = {**plan.describe(), "materials": materials, "slices": len(files), "first_layer": writer.first_layer,
                "voxels": {"grid": nx * ny * nz, "inside": self.voxels.inside_voxels, "background": int(counts[0])},
                "timings": timings, "fidelity": fidelity, "color_fidelity": color,
                "samples_per_second": nx * ny * nz / max(timings["total_wall_s"], 1e-9),
                "axes": "slice k = layer k from the plate up; image column = +x; image row 0 = largest y",
                "summary": summary}
        manifest = Manifest("inkjet", str(self.out), written + ["manifest.json"], data)
        manifest.write(folder / "manifest.json")
        return manifest
