"""The inkjet compiler: volume fractions (or RGBA colour) → one material per voxel → RGBA PNG slice stack
for GrabCAD Voxel Print, a ``.gcvf`` archive and ``manifest.json`` with the fidelity report.

Streaming: slabs of layers are evaluated by the fused kernel (a thread pool on the CPU, one stream on
CUDA) while earlier slabs are encoded to PNG by worker threads, so memory stays bounded at any print size.
Axis conventions are those of :mod:`wfab.compilers.inkjet.planning`.
"""

from __future__ import annotations

import os
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from wfab.compilers.base import Compiler, Manifest, Progress, no_progress, register_compiler
from wfab.compilers.inkjet.fused_kernel import UNDEFINED_LABEL
from wfab.compilers.inkjet.gcvf import write_gcvf
from wfab.compilers.inkjet.options import InkjetOptions
from wfab.compilers.inkjet.planning import InkjetPlan, make_plan, uses_color
from wfab.compilers.inkjet.slab_kernel import TILE, InkjetKernel, SlabOutput
from wfab.compilers.shared.fidelity import ColorFidelity, FidelityAccumulator, format_report
from wfab.compilers.shared.materials import palette_rgba
from wfab.compilers.shared.png_stack import SliceStackWriter
from wfab.compilers.staging import staged_output
from wfab.sampling import require_defined

SLAB_BUDGET_BYTES = {"cpu": 24 << 20, "cuda": 768 << 20}


@register_compiler
class InkjetCompiler(Compiler):
    """Material jetting (Stratasys J750/J850/J55 Voxel Print)."""

    name = "inkjet"
    requires = frozenset({"volume_fractions"})
    Options = InkjetOptions
    description = "voxel slice stacks (RGBA PNG + .gcvf) for GrabCAD Voxel Print"

    def required_attributes(self, design, options: InkjetOptions) -> set[str]:
        return {"color_rgba"} if uses_color(design, options) else {"volume_fractions"}

    def plan(self, design, options: InkjetOptions, out: Path | None = None) -> InkjetPlan:
        return make_plan(design, options, out)

    def run(self, plan: InkjetPlan, out: Path, progress: Progress | None = None) -> Manifest:
        return InkjetRun(plan, Path(out), progress or no_progress).execute()


def slab_layers(plan: InkjetPlan) -> int:
    """Layers per slab: a multiple of the fidelity window, within the device's memory budget."""
    if plan.options.slab_layers:
        return max(TILE, plan.options.slab_layers // TILE * TILE)
    nz, ny, nx = plan.grid_zyx
    per_voxel = 1 + (4 * 8 if plan.options.dither == "error-diffusion" else 0) + (16 if plan.color else 0)
    per_voxel += 4 if plan.scanlines_on_device else 0
    budget = SLAB_BUDGET_BYTES["cpu" if plan.device == "cpu" else "cuda"]
    layers = budget // max(1, nx * ny * per_voxel) // TILE * TILE
    return int(min(max(TILE, layers), -(-nz // TILE) * TILE))


class InkjetRun:
    """One execution of an inkjet plan into ``out``."""

    def __init__(self, plan: InkjetPlan, out: Path, progress: Progress):
        self.plan, self.out, self.progress = plan, out, progress
        self.kernel = InkjetKernel(plan)
        nz, ny, nx = plan.grid_zyx
        names = [m.name for m in plan.materials]
        self.fidelity = FidelityAccumulator(names, (nz, ny, nx)) if plan.options.fidelity else None
        self.color_fidelity = None
        if plan.color and plan.options.fidelity:
            rgba = np.array([m.rgba for m in plan.materials], float) / 255.0
            self.color_fidelity = ColorFidelity(rgba, (nz, ny, nx), plan.options.sigma_px)
        self.allocator = None
        if plan.options.dither == "error-diffusion":
            from wfab.kernels.allocate import make_allocator

            self.allocator = make_allocator("error-diffusion", (nz, ny, nx), len(names), plan.options.seed,
                                            plan.device, validate=False)
        self.timings = {"kernel_s": 0.0, "allocate_s": 0.0, "fidelity_s": 0.0}
        self.inside_voxels = 0

    def execute(self) -> Manifest:
        started = time.perf_counter()
        options = self.plan.options
        workers = options.workers or os.cpu_count() or 1
        palette = palette_rgba(self.plan.materials)
        with staged_output(self.out) as folder:
            with SliceStackWriter(folder, options.prefix, palette, workers=workers, min_slices=options.min_slices,
                                  keep_empty=options.keep_empty, compressor=options.compressor) as writer:
                for output in self._slabs(workers):
                    labels = self._finish_slab(output)
                    writer.write_slab(labels, output.rows if labels is output.labels else None)
                self.progress("encode", 0.0)
                files = writer.close()
            self.progress("encode", 1.0)
            manifest = self._manifest(folder, files, writer, started)
        manifest.out = str(self.out)
        return manifest

    def _slabs(self, workers: int):
        """Slab outputs in layer order (parallel on the CPU, bounded in flight)."""
        nz = self.plan.grid_zyx[0]
        layers = slab_layers(self.plan)
        starts = list(range(0, nz, layers))
        device = self.plan.device
        if device != "cpu":
            for index, z0 in enumerate(starts):
                yield self.kernel.run(z0, min(layers, nz - z0), device)
                self.progress("sample+allocate", (index + 1) / len(starts))
            return
        with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="wfab-inkjet") as pool:
            pending: deque = deque()
            try:
                for index, z0 in enumerate(starts):
                    pending.append(pool.submit(self.kernel.run, z0, min(layers, nz - z0), device))
                    if len(pending) >= workers + 1:
                        yield pending.popleft().result()
                        self.progress("sample+allocate", (index + 1 - len(pending)) / len(starts))
                while pending:
                    yield pending.popleft().result()
                    self.progress("sample+allocate", 1 - len(pending) / len(starts))
            except BaseException:
                for job in pending:
                    job.cancel()
                raise

    def _finish_slab(self, output: SlabOutput) -> np.ndarray:
        """Check definedness, run error diffusion if chosen, add fidelity; returns the slab's labels."""
        self.timings["kernel_s"] += output.seconds
        labels = output.labels
        self._check_defined(output)
        if self.allocator is not None:
            tick = time.perf_counter()
            inside = labels == 1
            labels = self.allocator.allocate(output.fractions, inside.view(np.uint8), output.z0)
            self.timings["allocate_s"] += time.perf_counter() - tick
        tick = time.perf_counter()
        inside_mask = labels > 0
        self.inside_voxels += int(output.inside_tiles.sum())
        if self.fidelity is not None:
            if self.allocator is not None:
                self.fidelity.add(labels, output.fractions, inside_mask)
            else:
                self.fidelity.add_tile_sums(output.inside_tiles, output.realised_tiles, output.wanted_tiles)
        if self.color_fidelity is not None:
            self.color_fidelity.add(labels, output.rgba, inside_mask)
        self.timings["fidelity_s"] += time.perf_counter() - tick
        return labels

    def _check_defined(self, output: SlabOutput) -> None:
        bad = output.labels == UNDEFINED_LABEL
        if not bad.any():
            return
        grid = self.plan.grid

        def point(flat: int) -> np.ndarray:
            k, j, i = np.unravel_index(flat, output.labels.shape)
            return np.array([grid.origin[0] + (i + 0.5) * grid.voxel[0], grid.origin[1] + (j + 0.5) * grid.voxel[1],
                             grid.origin[2] + (k + output.z0 + 0.5) * grid.voxel[2]])

        require_defined(self.plan.design, self.plan.attribute, ~bad, point, consumer="the inkjet compiler")

    def _manifest(self, folder: Path, files: list[Path], writer: SliceStackWriter, started: float) -> Manifest:
        plan, options = self.plan, self.plan.options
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
            self.timings["gcvf_s"] = time.perf_counter() - tick
            written.append(archive.name)
        self.timings.update(encode_s=writer.encode_seconds, write_s=writer.write_seconds,
                            total_s=time.perf_counter() - started)
        fidelity = self.fidelity.report() if self.fidelity else None
        color = self.color_fidelity.report() if self.color_fidelity else None
        nz, ny, nx = plan.grid_zyx
        data = {**plan.describe(), "materials": materials, "slices": len(files), "first_layer": writer.first_layer,
                "voxels": {"grid": nx * ny * nz, "inside": self.inside_voxels, "background": int(counts[0])},
                "timings": self.timings, "fidelity": fidelity, "color_fidelity": color,
                "samples_per_second": nx * ny * nz / max(self.timings["total_s"], 1e-9),
                "axes": "slice k = layer k from the plate up; image column = +x; image row 0 = largest y"}
        data["summary"] = format_report(fidelity, color) if fidelity else ""
        manifest = Manifest("inkjet", str(self.out), written + ["manifest.json"], data)
        manifest.write(folder / "manifest.json")
        return manifest
