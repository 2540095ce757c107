"""Launching generated kernels: a compiled design evaluates points or grid slabs on a Warp device.

Each of a design's kernels (points; on the CPU flat voxels or rows, see :mod:`wfab.kernels.cpu_kernels`;
the CUDA grid) is a Warp module of its own, compiled when first needed on a device: a CPU grid job
compiles only the grid kernel it runs, a probe only the point kernel, and never the kernels of the other
device (before, all compiled together, three times the work). On the CPU a grid job starts its kernel's
compile in the background (:meth:`CompiledDesign.prepare_grid`) while the caller goes on (imports, the
first slab's inputs: a mesh's column rays compile and run meanwhile), so two cores compile at once.
"""

from __future__ import annotations

import threading
from concurrent.futures import Future

import numpy as np
import warp as wp

from wfab.design.ir import Node

from .codegen import AttrRequest, Program, lower
from .cpu_kernels import VOXEL_LIMIT, render_row_kernel, render_voxel_kernel, voxel_kernel_fits
from .device import init_warp
from .module_cache import load_generated
from .module_loads import start_loading
from .render import render_module

KERNEL_DECORATOR = "@wp.kernel\n"
OWN_MODULE_DECORATOR = '@wp.kernel(enable_backward=False, module="unique")\n'


def with_own_modules(source: str) -> str:
    """Generated module source whose kernels are each a Warp module of their own (compiled on demand)."""
    return source.replace(KERNEL_DECORATOR, OWN_MODULE_DECORATOR)


def grid_kernel_name(device: str, flat: bool = False, voxels: int = 0) -> str:
    """The kernel a slab of ``voxels`` runs on ``device``: on the CPU the flat voxel kernel where the design
    fits it (``flat``) and the launch is not too large, else rows; one thread per voxel elsewhere."""
    if device != "cpu":
        return "sample_grid"
    return "sample_voxels" if flat and voxels <= VOXEL_LIMIT else "sample_rows"


def _wrap(array: np.ndarray, dtype, device: str):
    if device == "cpu":
        return wp.array(array, dtype=dtype, device="cpu", copy=False)
    return wp.empty(array.shape, dtype=dtype, device=device)


class CompiledDesign:
    """A design lowered, rendered and loaded for a list of attribute requests."""

    def __init__(self, root: Node, requests: list[AttrRequest]):
        init_warp()
        self.root = root
        self.requests = list(requests)
        self.program: Program = lower(root, self.requests)
        grid = lower(root, self.requests, grid_mode=True)
        # grids keep their own lowering where it differs (per-slab inputs, or band-limited mesh distances)
        self.grid_program: Program = grid if grid.slab_providers or grid.lines != self.program.lines else self.program
        self.flat = voxel_kernel_fits(self.grid_program)
        self.source = with_own_modules(render_module(self.program, self.grid_program)
                                       + render_row_kernel(self.grid_program)
                                       + (render_voxel_kernel(self.grid_program) if self.flat else ""))
        self.module = load_generated(self.source)
        self.params = np.asarray(self.program.params or [0.0], dtype=np.float32)
        self.width = sum(r.width for r in self.requests)
        self._device_params: dict[str, wp.array] = {}
        self._device_inputs: dict[tuple[str, int], list] = {}
        self._lock = threading.Lock()

    def params_on(self, device: str) -> wp.array:
        with self._lock:
            if device not in self._device_params:
                self._device_params[device] = wp.array(self.params, dtype=wp.float32, device=device)
            return self._device_params[device]

    def start_loading(self, name: str, device: str) -> Future:
        """Compile (or load from Warp's cache) kernel ``name`` for ``device``, once: on the CPU in a
        background thread; on CUDA here, in the calling thread (see :mod:`wfab.kernels.module_loads`)."""
        return start_loading(getattr(self.module, name), device)

    def kernel(self, name: str, device: str):
        """Kernel ``name``, loaded on ``device`` (waits for a compile under way)."""
        return self.start_loading(name, device).result()

    def prepare_grid(self, device: str) -> None:
        """Upload the parameters and start loading the grid kernel of ``device`` (slabs wait for it)."""
        self.params_on(device)
        self.start_loading(grid_kernel_name(device, self.flat), device)
        if device == "cpu" and "mesh_sign" in self.source:  # a mesh's column and tile kernels, beside it
            from .mesh_sdf import start_loading_grid_kernels

            start_loading_grid_kernels(self.source, device)

    def inputs_on(self, device: str, program: Program | None = None) -> list:
        """Launch values of a program's extra inputs (sampled data) on ``device``."""
        program = program or self.program
        with self._lock:
            key = (device, id(program))
            if key not in self._device_inputs:
                self._device_inputs[key] = [provide(device) for provide in program.input_providers]
            return self._device_inputs[key]

    def run_points(self, points: np.ndarray, device: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Evaluate at (N, 3) float32 points; returns (sdf (N,), values (N, W), defined (N, A))."""
        n = len(points)
        sdf = np.empty(n, np.float32)
        values = np.empty((n, max(self.width, 1)), np.float32)
        defined = np.empty((n, max(len(self.requests), 1)), np.uint8)
        params = self.params_on(device)
        outs = [_wrap(a, t, device) for a, t in ((sdf, wp.float32), (values, wp.float32), (defined, wp.uint8))]
        pts = wp.array(np.ascontiguousarray(points, np.float32), dtype=wp.vec3, device=device)
        wp.launch(self.kernel("sample_points", device), dim=n, inputs=[pts, params, *outs, *self.inputs_on(device)],
                  device=device)
        if device != "cpu":
            sdf, values, defined = (o.numpy() for o in outs)
        return sdf, values, defined

    def run_grid(self, origin, spacing, z0: int, shape: tuple[int, int, int], device: str):
        """Evaluate a slab of ``shape`` = (nz, ny, nx) voxel centres starting at global layer ``z0``."""
        nz, ny, nx = shape
        sdf = np.empty((nz, ny, nx), np.float32)
        values = np.empty((nz, ny, nx, max(self.width, 1)), np.float32)
        defined = np.empty((nz, ny, nx, max(len(self.requests), 1)), np.uint8)
        params = self.params_on(device)
        inputs = [*self.inputs_on(device, self.grid_program),
                  *slab_inputs(self.grid_program, device, origin, spacing, z0, shape)]
        name = grid_kernel_name(device, self.flat, nz * ny * nx)
        kernel = self.kernel(name, device)
        flat = name == "sample_voxels"  # the same arrays, seen as 1-D (row-major views, no copies)
        arrays = [a.reshape(-1) if flat else a for a in (sdf, values, defined)]
        outs = [_wrap(a, t, device) for a, t in zip(arrays, (wp.float32, wp.float32, wp.uint8), strict=True)]
        head = [wp.vec3(*origin), wp.vec3(*spacing), int(z0), params, *outs]
        if flat:
            wp.launch(kernel, dim=nz * ny * nx, inputs=[*head, int(nx), int(ny), *inputs], device=device)
        elif device == "cpu":
            wp.launch(kernel, dim=(nz, ny), inputs=[*head, int(nx), *inputs], device=device)
        else:
            wp.launch(kernel, dim=(nz, ny, nx), inputs=[*head, *inputs], device=device)
        if device != "cpu":
            sdf, values, defined = (o.numpy() for o in outs)
        return sdf, values, defined


def slab_inputs(program: Program, device: str, origin, spacing, z0: int, shape) -> list:
    """The program's per-slab inputs for layers ``[z0, z0 + nz)`` of a grid."""
    return [provide(device, tuple(origin), tuple(spacing), int(z0), tuple(shape))
            for provide in program.slab_providers]


_COMPILED: dict[tuple, CompiledDesign] = {}
_COMPILED_LOCK = threading.Lock()


def compiled(root: Node, requests: list[AttrRequest]) -> CompiledDesign:
    """A cached :class:`CompiledDesign` for this exact design and request list."""
    key = (root.key, tuple(requests))
    with _COMPILED_LOCK:
        if key not in _COMPILED:
            _COMPILED[key] = CompiledDesign(root, requests)
        return _COMPILED[key]
