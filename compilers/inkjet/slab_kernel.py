"""Running the fused inkjet kernel on one slab of layers (CPU or CUDA)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import warp as wp

from wfab.compilers.inkjet.color_choice import model_for_options
from wfab.compilers.inkjet.fused_kernel import BLUE_NOISE, FRACTIONS_ONLY, STOCHASTIC, render_inkjet_module
from wfab.compilers.inkjet.planning import InkjetPlan
from wfab.compilers.inkjet.scanlines import ScanlineFilter
from wfab.compilers.shared.materials import palette_rgba
from wfab.kernels.allocate.blue_noise import BlueNoiseAllocator
from wfab.kernels.codegen import lower
from wfab.kernels.device import init_warp
from wfab.kernels.launch import slab_inputs
from wfab.kernels.module_cache import load_generated
from wfab.kernels.sampling import attribute_requests

TILE = 8  # fidelity window edge in voxels: one thread per 8 x 8 patch of a layer
METHODS = {"stochastic": STOCHASTIC, "blue-noise": BLUE_NOISE, "error-diffusion": FRACTIONS_ONLY}


@dataclass
class SlabOutput:
    """What one slab produced (host arrays, indexed [z, y, x])."""

    z0: int
    labels: np.ndarray
    inside_tiles: np.ndarray
    realised_tiles: np.ndarray
    wanted_tiles: np.ndarray
    fractions: np.ndarray | None = None
    rgba: np.ndarray | None = None
    seconds: float = 0.0
    rows: np.ndarray | None = None
    counts: np.ndarray | None = None
    """(nz, n_materials + 1) int64 pixels of each label per layer, where the labels stayed on the device."""
    release: Callable[[], None] | None = None
    """Where set, ``fractions`` is a recycled buffer, meaningful only where the label is 1 (the error
    diffusion's inside voxels); call it once done reading them (the buffer then goes to a later slab)."""


class InkjetKernel:
    """The design's fused inkjet kernel, loaded once, with its per-device inputs."""

    def __init__(self, plan: InkjetPlan, keep_fractions: bool = False, host_labels: bool = True,
                 strips: bool | None = None):
        """``host_labels=False``: a consumer that needs only the scanlines and label counts (the PNG stack);
        where the scanlines are made on the device, the labels then stay there (a CUDA compile copies back a
        quarter of the bytes and the host makes no pass over them). ``strips``: one thread per strip of
        patches (None: on the CPU) or per patch (CUDA's layout); both give the same outputs."""
        init_warp()
        self.plan = plan
        requests = attribute_requests(plan.design, [plan.attribute])
        self.program = lower(plan.design.node, requests, grid_mode=True, sign_only=True)
        self._render = lambda strips: render_inkjet_module(self.program, requests[0].key, plan.color, strips)
        self.method = METHODS[plan.options.dither]
        self.k = 6 if plan.color else requests[0].width
        self.store_fractions = keep_fractions or plan.options.dither == "error-diffusion"
        self.store_rgba = plan.color and plan.options.fidelity
        self.labels_stay = not (host_labels or plan.color or self.store_fractions) and plan.scanlines_on_device
        self.strips = strips
        # fractions kept only for the error diffusion that follows: their buffers are recycled on the CPU (a
        # fresh 8 bytes per voxel for every slab costs the kernel more page faults than its own work)
        self.recycle_fractions = self.store_fractions and not keep_fractions
        self._spare_fractions: list[wp.array] = []
        self._device_state: dict[str, dict] = {}
        self._lock = threading.Lock()

    def _state(self, device: str) -> dict:
        with self._lock:
            if device not in self._device_state:
                self._device_state[device] = self._make_state(device)
            return self._device_state[device]

    def _make_state(self, device: str) -> dict:
        options = self.plan.options
        thresholds, offset = np.zeros((1, 1, 1), np.float32), (0, 0, 0)
        if self.method == BLUE_NOISE:
            allocator = BlueNoiseAllocator(self.plan.grid_zyx, self.k, options.seed, device)
            thresholds, offset = allocator.thresholds.numpy(), tuple(allocator.offset)
        table = np.zeros((2, 2, 2, 6), np.float32)
        if self.plan.color:
            model = model_for_options(options)
            table = np.asarray(model.table, np.float32)
        strips = self.strips if self.strips is not None else not wp.get_device(device).is_cuda
        module = load_generated(self._render(strips))
        wp.load_module(module, device=device)
        params = np.asarray(self.program.params or [0.0], np.float32)
        scanlines = ScanlineFilter(palette_rgba(self.plan.materials), device) if self.plan.scanlines_on_device else None
        return {"scanlines": scanlines, "kernel": module.inkjet_tiles, "strips": strips,
                "params": wp.array(params, dtype=wp.float32, device=device),
                "thresholds": wp.array(thresholds, dtype=wp.float32, device=device),
                "offset": wp.vec3i(*offset),
                "table": wp.array(table, dtype=wp.float32, device=device),
                "inputs": [provide(device) for provide in self.program.input_providers]}

    def run(self, z0: int, nz: int, device: str) -> SlabOutput:
        """Evaluate, allocate and sum fidelity tiles for layers ``[z0, z0 + nz)``."""
        clock = time.thread_time if device == "cpu" else time.perf_counter  # CPU: this thread's CPU seconds
        started = clock()
        state = self._state(device)
        _, ny, nx = self.plan.grid_zyx
        tiles = (nz, -(-ny // TILE), -(-nx // TILE))
        labels = wp.empty((nz, ny, nx), dtype=wp.uint8, device=device)
        fractions, release = self._fractions_buffer((nz, ny, nx, self.k) if self.store_fractions else (1, 1, 1, 1),
                                                    device)
        rgba = wp.zeros((nz, ny, nx, 4) if self.store_rgba else (1, 1, 1, 1), dtype=wp.float32, device=device)
        sums = [wp.zeros(tiles, dtype=wp.int64, device=device),
                wp.zeros(tiles + (self.k,), dtype=wp.int64, device=device),
                wp.zeros(tiles + (self.k,), dtype=wp.float64, device=device)]
        grid, options = self.plan.grid, self.plan.options
        wp.launch(state["kernel"], dim=(nz, tiles[2]) if state["strips"] else tiles, device=device, inputs=[
            wp.vec3(*grid.origin), wp.vec3(*grid.voxel), int(z0), int(ny), int(nx), TILE, state["params"],
            self.method, wp.uint32(int(options.seed) & 0xFFFFFFFF), state["thresholds"], state["offset"],
            state["table"], labels, fractions, rgba, int(self.store_fractions), int(self.store_rgba), *sums,
            *state["inputs"], *slab_inputs(self.program, device, grid.origin, grid.voxel, z0, (nz, ny, nx))])
        rows = state["scanlines"].rows(labels) if state["scanlines"] is not None else None
        realised, counts, host_labels = sums[1].numpy(), None, None
        if self.labels_stay:  # the labels' counts from the kernel's tiles (undefined voxels are in no tile)
            counts = label_counts(realised, ny * nx)
            if rows.unknown_labels:  # undefined fractions: the host's check names the node and the point
                host_labels = labels.numpy()
        else:
            host_labels = labels.numpy()
        return SlabOutput(z0, host_labels, sums[0].numpy(), realised, sums[2].numpy(),
                          fractions.numpy() if self.store_fractions else None,
                          rgba.numpy() if self.store_rgba else None, clock() - started, rows, counts, release)

    def _fractions_buffer(self, shape: tuple[int, ...], device: str) -> tuple[wp.array, Callable[[], None] | None]:
        """The slab's fractions array: a spare one of that shape where they are recycled (CPU), else zeros;
        and the call that gives a recycled one back."""
        if not (self.recycle_fractions and device == "cpu"):
            return wp.zeros(shape, dtype=wp.float32, device=device), None
        with self._lock:
            fitting = [array for array in self._spare_fractions if tuple(array.shape) == shape]
            if fitting:
                self._spare_fractions.remove(fitting[0])
        buffer = fitting[0] if fitting else wp.zeros(shape, dtype=wp.float32, device=device)

        def release() -> None:
            with self._lock:
                self._spare_fractions.append(buffer)

        return buffer, release


def label_counts(realised_tiles: np.ndarray, layer_pixels: int) -> np.ndarray:
    """(nz, k + 1) pixels per label and layer from the kernel's (nz, TY, TX, k) tile counts (label 0: the rest)."""
    per_layer = realised_tiles.sum(axis=(1, 2))
    return np.concatenate([layer_pixels - per_layer.sum(axis=1, keepdims=True), per_layer], axis=1)
