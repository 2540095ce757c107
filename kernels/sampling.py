"""The four kernel families every target asks for, all from the design's one generated module:
points (:func:`sample`), voxel slabs (:func:`sample_grid`), fine 2-D layers (:func:`sample_layers`) and
attributes along paths (:func:`sample_polyline`). Grid conventions are those of :mod:`wfab.kernels.grid`.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from wfab.analysis.requests import AttrRequest, attribute_requests
from wfab.design.geometry import root_node
from wfab.errors import DesignError, WfabError

from .device import resolve_device
from .grid import Grid, LayerGrid
from .launch import CompiledDesign, compiled
from .schedule import SlabPlan, run_slabs

POINT_CHUNK = 1 << 22
SLAB_BUDGET_BYTES = 64 << 20


def split_outputs(requests: list[AttrRequest], values: np.ndarray, defined: np.ndarray) -> tuple[dict, dict]:
    """Per-attribute views of a kernel's packed ``values`` and ``defined`` outputs."""
    out_values, out_defined, column = {}, {}, 0
    for slot, request in enumerate(requests):
        block = values[..., column:column + request.width]
        out_values[request.name] = block[..., 0] if request.type == "scalar" else block
        out_defined[request.name] = defined[..., slot].astype(bool)
        column += request.width
    return out_values, out_defined


def _materials(requests: list[AttrRequest]) -> dict[str, tuple[str, ...]]:
    return {r.name: r.materials for r in requests if r.type == "fractions"}


@dataclass
class SampleResult:
    """Samples at points: ``sdf`` (N,), ``values[name]`` (N,) or (N, k), ``defined[name]`` (N,) bool.

    ``materials[name]`` gives the component order of fractions attributes.
    """

    sdf: np.ndarray
    values: dict[str, np.ndarray]
    defined: dict[str, np.ndarray]
    materials: dict[str, tuple[str, ...]]


def _as_points(points) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float32)
    if pts.ndim == 1 and pts.shape[0] == 3:
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise DesignError(f"points must be an (N, 3) array in mm, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise DesignError("points must be finite numbers (mm)", hint="remove NaN or inf coordinates")
    return pts


def sample(design, points, attributes: Sequence[str] | None = None, device: str | None = None) -> SampleResult:
    """Evaluate geometry and attributes at ``points`` ((N, 3) array, mm) on a Warp device."""
    pts = _as_points(points)
    requests = attribute_requests(design, attributes)
    program = compiled(root_node(design), requests)
    device = resolve_device(device)
    parts = [program.run_points(pts[s:s + POINT_CHUNK], device) for s in range(0, max(len(pts), 1), POINT_CHUNK)]
    sdf, values, defined = (np.concatenate([p[i] for p in parts]) for i in range(3))
    out_values, out_defined = split_outputs(requests, values, defined)
    return SampleResult(sdf, out_values, out_defined, _materials(requests))


@dataclass
class GridSlab:
    """One slab of layers ``[z0, z1)``: arrays indexed [k - z0, j, i]."""

    z0: int
    z1: int
    sdf: np.ndarray
    values: dict[str, np.ndarray]
    defined: dict[str, np.ndarray]
    materials: dict[str, tuple[str, ...]]

    @property
    def inside(self) -> np.ndarray:
        return self.sdf <= 0.0


def bytes_per_voxel(program: CompiledDesign) -> int:
    """Host bytes one voxel's sdf, values and defined flags take."""
    return 4 + 4 * max(program.width, 1) + max(len(program.requests), 1)


def slab_layers_for(grid: Grid, per_voxel: int, budget_bytes: int = SLAB_BUDGET_BYTES) -> int:
    """Layers per slab so one slab's outputs stay within ``budget_bytes``."""
    nx, ny, nz = grid.shape
    return SlabPlan.from_budget(nz, nx * ny * per_voxel, budget_bytes).slab_layers


def sample_grid(design, grid: Grid | None = None, attributes: Sequence[str] | None = None, *,
                voxel: Sequence[float] | float | None = None, device: str | None = None,
                slab_layers: int | None = None, workers: int | None = None, progress=None) -> Iterator[GridSlab]:
    """Walk a voxel grid slab by slab (bounded memory), yielding :class:`GridSlab` in layer order."""
    if grid is None:
        if voxel is None:
            raise DesignError("sample_grid needs a grid or a voxel size", hint="voxel=(0.1, 0.1, 0.1)")
        grid = Grid.covering(design, voxel)
    grid.check_warp_limits()
    requests = attribute_requests(design, attributes)
    program = compiled(root_node(design), requests)
    device = resolve_device(device)
    nx, ny, nz = grid.shape
    slabs = SlabPlan(nz, slab_layers or slab_layers_for(grid, bytes_per_voxel(program)))
    program.prepare_grid(device)

    def run(z0: int, layers: int) -> GridSlab:
        sdf, values, defined = program.run_grid(grid.origin, grid.voxel, z0, (layers, ny, nx), device)
        out_values, out_defined = split_outputs(requests, values, defined)
        return GridSlab(z0, z0 + layers, sdf, out_values, out_defined, _materials(requests))

    yield from run_slabs(slabs, run, device, workers, progress, "sample")


def prepare_grid_sampling(design, attributes: Sequence[str] | None = None, device: str | None = None) -> None:
    """Start compiling (or loading from Warp's cache) the kernel :func:`sample_grid` of these attributes
    runs on ``device``, in the background: the compile then overlaps what the caller does before sampling
    (imports, reading files); :func:`sample_grid` waits for it. A design that cannot be sampled raises
    nothing here: the same error comes from :func:`sample_grid`, where the caller reports it."""
    try:
        requests = attribute_requests(design, attributes)
        compiled(root_node(design), requests).prepare_grid(resolve_device(device))
    except WfabError:
        return


@dataclass
class LayerSample:
    """One layer of a :class:`LayerGrid`: ``sdf`` [ny, nx], ``values[name]`` [ny, nx(, k)], ``defined``."""

    index: int
    z: float
    sdf: np.ndarray
    values: dict[str, np.ndarray]
    defined: dict[str, np.ndarray]
    materials: dict[str, tuple[str, ...]]

    @property
    def inside(self) -> np.ndarray:
        return self.sdf <= 0.0


def sample_layers(design, layers: LayerGrid, attributes: Sequence[str] | None = None,
                  device: str | None = None, workers: int | None = None, progress=None) -> Iterator[LayerSample]:
    """Sample fine 2-D layers at arbitrary heights, in order (one layer per slab, bounded memory)."""
    if not isinstance(layers, LayerGrid):
        raise DesignError(f"sample_layers needs a LayerGrid, got {type(layers).__name__}",
                          hint="LayerGrid.covering(design, pitch_xy=0.1, z=[0.1, 0.3, ...])")
    layers.as_voxel_grid(0).check_warp_limits("layer grid")
    requests = attribute_requests(design, attributes)
    program = compiled(root_node(design), requests)
    device = resolve_device(device)
    nx, ny = layers.shape_xy
    program.prepare_grid(device)

    def run(index: int, _count: int) -> LayerSample:
        grid = layers.as_voxel_grid(index)
        sdf, values, defined = program.run_grid(grid.origin, grid.voxel, 0, (1, ny, nx), device)
        out_values, out_defined = split_outputs(requests, values[0], defined[0])
        return LayerSample(index, layers.z[index], sdf[0], out_values, out_defined, _materials(requests))

    yield from run_slabs(SlabPlan(len(layers.z), 1), run, device, workers, progress, "layers")


@dataclass
class PolylineSample:
    """Attributes along a path: ``points`` (M, 3) mm, ``s`` (M,) arc length mm from the first vertex,
    ``segment`` (M,) index of the input segment each sample lies on (vertex ``i`` starts segment ``i``)."""

    points: np.ndarray
    s: np.ndarray
    segment: np.ndarray
    sdf: np.ndarray
    values: dict[str, np.ndarray]
    defined: dict[str, np.ndarray]
    materials: dict[str, tuple[str, ...]]


def polyline_points(vertices, step: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample positions along a polyline: every vertex, plus every ``step`` mm inside each segment."""
    verts = _as_points(vertices).astype(np.float64)
    lengths = np.linalg.norm(np.diff(verts, axis=0), axis=1)
    starts = np.concatenate([[0.0], np.cumsum(lengths)])
    if step is None or len(verts) < 2:
        return verts, starts, np.minimum(np.arange(len(verts)), max(len(verts) - 2, 0))
    if not step > 0:
        raise DesignError(f"polyline step must be a positive length in mm, got {step}")
    counts = np.maximum(1, np.ceil(lengths / step).astype(np.int64))
    segment = np.repeat(np.arange(len(lengths)), counts)
    first = np.cumsum(counts) - counts
    t = (np.arange(counts.sum()) - np.repeat(first, counts)) / np.repeat(counts, counts)
    points = verts[segment] + (verts[segment + 1] - verts[segment]) * t[:, None]
    s = starts[segment] + lengths[segment] * t
    return (np.vstack([points, verts[-1:]]), np.concatenate([s, starts[-1:]]),
            np.concatenate([segment, [len(lengths) - 1]]))


def sample_polyline(design, vertices, attributes: Sequence[str] | None = None, step: float | None = None,
                    device: str | None = None) -> PolylineSample:
    """Sample geometry and attributes along the path through ``vertices`` ((N, 3) mm)."""
    points, s, segment = polyline_points(vertices, step)
    result = sample(design, points, attributes, device)
    return PolylineSample(points.astype(np.float32), s, segment, result.sdf, result.values, result.defined,
                          result.materials)
