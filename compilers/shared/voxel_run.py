"""The voxel half of the pipeline every voxel target runs: the design's allocation kernel slab by slab,
definedness checks, error diffusion where chosen, and the fidelity sums — delivering finished label slabs
in layer order to the target's writer (PNG stack, per-material rasters, ...).

Slabs come from :func:`wfab.kernels.schedule.run_slabs` (a thread pool on the CPU, in order on CUDA), so
memory stays bounded at any print size and the labels do not depend on the schedule.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from wfab.compilers.base import Progress
from wfab.compilers.shared.fidelity import ColorFidelity, FidelityAccumulator, format_report
from wfab.kernels.allocate import make_allocator
from wfab.kernels.schedule import SlabPlan, run_slabs
from wfab.sampling import require_defined

UNDEFINED_LABEL = 255
SLAB_BUDGET_BYTES = {"cpu": 24 << 20, "cuda": 768 << 20}


@dataclass
class FinishedSlab:
    """Labels of layers ``[z0, z0 + nz)`` (0 empty, m material m), the kernel's scanlines when it made them,
    and the requested fractions when the target asked to keep them."""

    z0: int
    labels: np.ndarray
    rows: np.ndarray | None
    fractions: np.ndarray | None


def slab_plan(plan, tile: int, keep_fractions: bool = False) -> SlabPlan:
    """Slabs of a voxel plan: a multiple of the fidelity window, within the device's memory budget."""
    nz, ny, nx = plan.grid_zyx
    if plan.options.slab_layers:
        return SlabPlan(nz, max(tile, plan.options.slab_layers // tile * tile))
    wide = plan.options.dither == "error-diffusion" or keep_fractions
    per_voxel = 1 + (4 * 8 if wide else 0) + (16 if plan.color else 0) + (4 if plan.scanlines_on_device else 0)
    budget = SLAB_BUDGET_BYTES["cpu" if plan.device == "cpu" else "cuda"]
    return SlabPlan.from_budget(nz, nx * ny * per_voxel, budget, multiple=tile)


class VoxelRun:
    """Labels for every layer of a voxel plan, with the fidelity report of what was allocated.

    Args:
        plan: A voxel plan (grid, materials, options with dither, seed, fidelity, sigma_px, workers).
        kernel: The plan's allocation kernel: ``run(z0, nz, device) -> SlabOutput``.
        progress: ``progress(stage, fraction)``.
        tile: The kernel's fidelity window edge (slabs are a multiple of it).
    """

    def __init__(self, plan, kernel, progress: Progress, tile: int):
        self.plan, self.kernel, self.progress, self.tile = plan, kernel, progress, tile
        nz, ny, nx = plan.grid_zyx
        names = [m.name for m in plan.materials]
        self.fidelity = FidelityAccumulator(names, (nz, ny, nx)) if plan.options.fidelity else None
        self.color_fidelity = None
        if plan.color and plan.options.fidelity:
            rgba = np.array([m.rgba for m in plan.materials], float) / 255.0
            self.color_fidelity = ColorFidelity(rgba, (nz, ny, nx), plan.options.sigma_px)
        self.allocator = None
        if plan.options.dither == "error-diffusion":
            self.allocator = make_allocator("error-diffusion", (nz, ny, nx), len(names), plan.options.seed,
                                            plan.device, validate=False)
        self.timings = {"kernel_thread_s": 0.0, "allocate_s": 0.0, "fidelity_s": 0.0}
        self.inside_voxels = 0

    def slabs(self, workers: int) -> Iterator[FinishedSlab]:
        """Finished slabs in layer order."""
        slabs = slab_plan(self.plan, self.tile, getattr(self.kernel, "store_fractions", False))
        run = lambda z0, nz: self.kernel.run(z0, nz, self.plan.device)  # noqa: E731
        for output in run_slabs(slabs, run, self.plan.device, workers, self.progress, "sample+allocate"):
            labels = self._finish(output)
            rows = output.rows if labels is output.labels else None
            yield FinishedSlab(output.z0, labels, rows, output.fractions)

    def _finish(self, output) -> np.ndarray:
        self.timings["kernel_thread_s"] += output.seconds
        labels = output.labels
        self._check_defined(output)
        if self.allocator is not None:
            tick = time.perf_counter()
            labels = self.allocator.allocate(output.fractions, (labels == 1).view(np.uint8), output.z0)
            self.timings["allocate_s"] += time.perf_counter() - tick
        tick = time.perf_counter()
        self.inside_voxels += int(output.inside_tiles.sum())
        inside = labels > 0
        if self.fidelity is not None:
            if self.allocator is not None:
                self.fidelity.add(labels, output.fractions, inside)
            else:
                self.fidelity.add_tile_sums(output.inside_tiles, output.realised_tiles, output.wanted_tiles)
        if self.color_fidelity is not None:
            self.color_fidelity.add(labels, output.rgba, inside)
        self.timings["fidelity_s"] += time.perf_counter() - tick
        return labels

    def _check_defined(self, output) -> None:
        bad = output.labels == UNDEFINED_LABEL
        if bad.any():
            require_defined(self.plan.design, self.plan.attribute, ~bad,
                            self.plan.grid.slab_point(output.z0, output.labels.shape),
                            consumer=f"the {self.plan.target} compiler")

    def reports(self) -> tuple[dict | None, dict | None, str]:
        """(fidelity, colour fidelity, one-paragraph summary)."""
        fidelity = self.fidelity.report() if self.fidelity else None
        color = self.color_fidelity.report() if self.color_fidelity else None
        return fidelity, color, format_report(fidelity, color) if fidelity else ""
