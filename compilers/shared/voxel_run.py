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
import warp as wp

from wfab.compilers.contract import Progress
from wfab.compilers.shared.colour_fidelity import ColorFidelity, reference_pixel_mm
from wfab.compilers.shared.fidelity import FidelityAccumulator, format_report
from wfab.errors import PlanError
from wfab.kernels.allocate import make_allocator
from wfab.kernels.allocate.diffusion_pipeline import MAX_USEFUL_THREADS
from wfab.kernels.schedule import SlabPlan, run_slabs
from wfab.translation.defined import require_defined

UNDEFINED_LABEL = 255
SLAB_BUDGET_BYTES = {"cpu": 24 << 20, "cuda": 768 << 20}


@dataclass
class FinishedSlab:
    """Labels of layers ``[z0, z0 + nz)`` (0 empty, m material m), the kernel's scanlines when it made them,
    and the requested fractions when the target asked to keep them. ``labels`` is ``None`` where they stayed
    on the device (a kernel made with ``host_labels=False``); ``counts`` then has each layer's label counts."""

    z0: int
    labels: np.ndarray | None
    rows: np.ndarray | None
    fractions: np.ndarray | None
    counts: np.ndarray | None = None

    @property
    def nz(self) -> int:
        return len(self.labels if self.labels is not None else self.counts)

    def nonempty(self) -> np.ndarray:
        """(nz,) bool: layers holding any material."""
        if self.labels is None:
            return self.counts[:, 1:].any(axis=1)
        return self.labels.reshape(self.labels.shape[0], -1).any(axis=1)


def slab_plan(plan, tile: int, keep_fractions: bool = False) -> SlabPlan:
    """Slabs of a voxel plan: a multiple of the fidelity window, within the device's memory budget."""
    nz, ny, nx = plan.grid_zyx
    if plan.options.slab_layers:
        return SlabPlan(nz, max(tile, plan.options.slab_layers // tile * tile))
    wide = plan.options.dither == "error-diffusion" or keep_fractions
    per_voxel = 1 + (4 * 8 if wide else 0) + (16 if plan.color else 0) + (4 if plan.scanlines_on_device else 0)
    budget = SLAB_BUDGET_BYTES["cpu" if plan.device == "cpu" else "cuda"]
    return SlabPlan.from_budget(nz, nx * ny * per_voxel, budget, multiple=tile)


def export_allocator_state(allocator) -> dict[str, np.ndarray]:
    """What a layer-ordered allocator (error diffusion) carries into its next slab: every Warp array it
    holds (host copies) and the next layer it expects."""
    state = {name: value.numpy() for name, value in vars(allocator).items() if isinstance(value, wp.array)}
    return {**state, "next_z0": np.int64(allocator.next_z0)}


def import_allocator_state(allocator, state: dict[str, np.ndarray]) -> None:
    """Continue from :func:`export_allocator_state` of the same allocator kind over the layers below.

    Raises:
        PlanError: The state is of another allocator or grid.
    """
    arrays = {name: value for name, value in vars(allocator).items() if isinstance(value, wp.array)}
    if set(arrays) != set(state) - {"next_z0"} or any(arrays[n].shape != state[n].shape for n in arrays):
        raise PlanError("the carried allocation state does not match this allocator", "VoxelRun.start_range",
                        "continue a z-range only from the one below it, of the same job and wfab version")
    for name, array in arrays.items():
        array.assign(np.ascontiguousarray(state[name]))
    allocator.next_z0 = int(state["next_z0"])


def color_fidelity(plan) -> ColorFidelity:
    """The colour report of a colour plan: its materials seen from above through Kubelka-Munk layers of their
    appearance (:func:`wfab.compilers.inkjet.color_choice.plan_color_fidelity`)."""
    from wfab.compilers.inkjet.color_choice import plan_color_fidelity

    return plan_color_fidelity(plan, reference_pixel_mm(plan.design))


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
        self.color_fidelity = color_fidelity(plan) if plan.color and plan.options.fidelity else None
        self.allocator = None
        if plan.options.dither == "error-diffusion":
            threads = getattr(plan.options, "workers", None)  # None: the allocator's default (cores, at most 2)
            threads = None if threads is None else min(int(threads), MAX_USEFUL_THREADS)
            self.allocator = make_allocator("error-diffusion", (nz, ny, nx), len(names), plan.options.seed,
                                            plan.device, validate=False, threads=threads)
        self.timings = {"kernel_thread_s": 0.0, "allocate_s": 0.0, "allocate_thread_s": 0.0, "fidelity_s": 0.0}
        self.inside_voxels = 0

    def slabs(self, workers: int, z_range: tuple[int, int] | None = None) -> Iterator[FinishedSlab]:
        """Finished slabs in layer order: every layer, or layers ``[k0, k1)`` of ``z_range`` (``k0`` a multiple
        of the fidelity window; see :meth:`start_range`). Each slab's arrays are its own (never reused), so a
        consumer may keep them."""
        slabs = slab_plan(self.plan, self.tile, getattr(self.kernel, "store_fractions", False))
        if z_range is not None:
            slabs = slabs.window(*z_range, multiple=self.tile)
        run = lambda z0, nz: self.kernel.run(z0, nz, self.plan.device)  # noqa: E731
        for output in run_slabs(slabs, run, self.plan.device, workers, self.progress, "sample+allocate"):
            labels = self._finish(output)
            rows = output.rows if labels is output.labels else None
            fractions = output.fractions
            if getattr(output, "release", None) is not None:  # a recycled buffer: only the allocation read it
                output.release()
                fractions = None
            yield FinishedSlab(output.z0, labels, rows, fractions, getattr(output, "counts", None))

    def _finish(self, output) -> np.ndarray:
        self.timings["kernel_thread_s"] += output.seconds
        labels, realised = output.labels, output.realised_tiles
        self._check_defined(output)
        if self.allocator is not None:
            labels, realised = self._allocate(output)
        tick = time.perf_counter()
        self.inside_voxels += int(output.inside_tiles.sum())
        if self.fidelity is not None:
            self.fidelity.add_tile_sums(output.inside_tiles, realised, output.wanted_tiles)
        if self.color_fidelity is not None:
            self.color_fidelity.add(labels, output.rgba, labels > 0)
        self.timings["fidelity_s"] += time.perf_counter() - tick
        return labels

    def _allocate(self, output) -> tuple[np.ndarray, np.ndarray | None]:
        """Error diffusion of a slab the kernel marked inside (label 1): its labels, and their counts per
        fidelity tile where the report is kept (the allocator counts as it goes)."""
        tick, thread_tick = time.perf_counter(), time.thread_time()
        helpers = self.allocator.helper_seconds  # the pipelined CPU scan's threads besides this one
        inside = (output.labels == 1).view(np.uint8)
        if self.fidelity is not None:
            labels, realised = self.allocator.allocate_counting(output.fractions, inside, output.z0, self.tile)
        else:
            labels, realised = self.allocator.allocate(output.fractions, inside, output.z0), None
        self.timings["allocate_s"] += time.perf_counter() - tick
        helpers = self.allocator.helper_seconds - helpers
        self.timings["allocate_thread_s"] += time.thread_time() - thread_tick + helpers
        return labels, realised

    def _check_defined(self, output) -> None:
        if output.labels is None:  # stayed on the device, where no voxel was undefined
            return
        if output.labels.size == 0 or output.labels.max() != UNDEFINED_LABEL:  # one pass, no mask (labels < 255)
            return
        bad = output.labels == UNDEFINED_LABEL
        if bad.any():
            require_defined(self.plan.design, self.plan.attribute, ~bad,
                            self.plan.grid.slab_point(output.z0, output.labels.shape),
                            consumer=f"the {self.plan.target} compiler")

    def start_range(self, k0: int, carry: dict | None = None) -> None:
        """Begin at layer ``k0`` (a multiple of the fidelity window) of a job split along z, continuing from
        ``carry`` (:meth:`carry` of the run that did the layers below) where the allocation or colour
        fidelity carries state from layer to layer."""
        if self.fidelity is not None:
            self.fidelity.start_at(k0)
        if k0 and self.chained and carry is None:
            raise PlanError(f"layers from {k0} need the carried state of the layers below", "VoxelRun.start_range",
                            "run the z-ranges in order, passing each one's carry() to the next")
        if self.allocator is not None and carry is not None:
            import_allocator_state(self.allocator, carry["allocator"])
        if self.color_fidelity is not None:
            if carry is not None:
                self.color_fidelity.import_state(carry["color"])
            else:
                self.color_fidelity.cursor.next_layer = k0

    @property
    def chained(self) -> bool:
        """Whether layer k's results depend on layer k - 1's (error diffusion, colour top view)."""
        return self.allocator is not None or self.color_fidelity is not None

    def carry(self) -> dict | None:
        """The state the next z-range continues from (None when layers are independent)."""
        if not self.chained:
            return None
        return {"allocator": export_allocator_state(self.allocator) if self.allocator is not None else None,
                "color": self.color_fidelity.export_state() if self.color_fidelity is not None else None}

    def partial(self, k0: int, k1: int) -> dict:
        """This run's sums over layers ``[k0, k1)``: fidelity (per layer and window), inside voxels, timings."""
        return {"fidelity": self.fidelity.partial(k0, k1) if self.fidelity is not None else None,
                "inside_voxels": self.inside_voxels, "timings": dict(self.timings)}

    def absorb(self, partials: list[dict], carry: dict | None) -> None:
        """Take the sums of z-ranges covering the grid (their :meth:`partial`, in any order) and the top
        range's :meth:`carry`: the reports then equal a single run's over every layer, bit for bit."""
        ordered = sorted(partials, key=lambda part: int(part["fidelity"]["k0"]) if part["fidelity"] else 0)
        if self.fidelity is not None:
            self.fidelity = FidelityAccumulator.merged(self.fidelity.names, self.fidelity.shape,
                                                       [part["fidelity"] for part in ordered], self.fidelity.window)
        if self.color_fidelity is not None and carry is not None:
            self.color_fidelity.import_state(carry["color"])
        self.inside_voxels = sum(int(part["inside_voxels"]) for part in ordered)
        for name in self.timings:
            self.timings[name] = float(sum(float(part["timings"].get(name, 0.0)) for part in ordered))

    def reports(self) -> tuple[dict | None, dict | None, str]:
        """(fidelity, colour fidelity, one-paragraph summary)."""
        fidelity = self.fidelity.report() if self.fidelity else None
        color = self.color_fidelity.report() if self.color_fidelity else None
        return fidelity, color, format_report(fidelity, color) if fidelity else ""
