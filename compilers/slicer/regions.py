"""Regions from fields: a resolved field sampled over the body on a voxel grid, discretised into N bins.

The design is sampled slab by slab with :func:`wfab.sample_grid` on a grid one voxel wider than the body on
every side (so region meshes close). Scalar fields are binned by value (uniform steps between the body's
minimum and maximum, or adaptive: edges at the field's quantiles, equal voxel counts per bin); colour is
halftoned across filaments (:mod:`wfab.compilers.slicer.halftone`). The result is a :class:`RegionVolume`:
the body SDF, one label per voxel (``0`` outside, ``r + 1`` for region ``r``) and, for scalar fields, the
field values used to place region boundaries between voxel centres. Lengths are in mm.

Memory: 4 bytes of SDF, 1 of label and (scalar fields) 4 of value per voxel of the region grid, which is
coarse (0.5 mm by default); :func:`check_memory` refuses grids that would not fit a budget.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

import wfab as wf
from wfab.errors import PlanError
from wfab.kernels.grid import Grid
from wfab.translation.defined import require_defined

MEMORY_BUDGET_BYTES = 3 << 30


@dataclass(frozen=True)
class Region:
    """One region: a bin of the field (or one filament), with what the slicer is told about it.

    Attributes:
        index: Region number (0-based; label ``index + 1``).
        low: Lowest field value of the bin (``-inf`` for the first bin); colour: the filament index.
        high: Highest field value of the bin (``inf`` for the last bin).
        value: The setting value the region carries (mean of the field over the bin's voxels).
        voxels: Body voxels in the region.
        flow: Temperature mode: mean flow multiplier over the region.
        color: Colour mode: the filament's ``#rrggbb``.
    """

    index: int
    low: float
    high: float
    value: float
    voxels: int
    flow: float | None = None
    color: str | None = None


@dataclass
class RegionVolume:
    """The sampled body and its region labels on ``grid`` (arrays indexed [z, y, x])."""

    grid: Grid
    sdf: np.ndarray
    labels: np.ndarray
    regions: list[Region]
    values: np.ndarray | None = None
    edges: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def voxel_volume(self) -> float:
        return float(np.prod(self.grid.voxel))

    @property
    def body_voxels(self) -> int:
        return int(np.count_nonzero(self.labels))


def check_memory(grid: Grid, bytes_per_voxel: int, where: str) -> None:
    """Refuse a region grid whose arrays would exceed :data:`MEMORY_BUDGET_BYTES`."""
    need = grid.count * bytes_per_voxel
    if need > MEMORY_BUDGET_BYTES:
        raise PlanError(f"the region grid {grid.shape} needs {need / 1e9:.1f} GB, more than the "
                        f"{MEMORY_BUDGET_BYTES / 1e9:.1f} GB budget", where,
                        "use a coarser region grid (--set voxel=1.0 or --coarse)")


def region_grid(design, voxel: tuple[float, float, float]) -> Grid:
    """The grid covering the design with one extra voxel of margin on every side."""
    return Grid.covering(design, voxel, padding=max(voxel))


def sample_volume(design, grid: Grid, attributes: list[str], device: str | None, progress,
                  per_slab: Callable | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Sample the design's SDF and scalar ``attributes`` over ``grid`` slab by slab.

    Args:
        design: The resolved design.
        grid: The region grid.
        attributes: Scalar attributes to keep (float32 arrays); each must be defined inside the body.
        device: Warp device.
        progress: ``progress(stage, fraction)``.
        per_slab: Optional ``per_slab(slab)`` called for each :class:`wf.GridSlab` (colour halftoning).

    Returns:
        ``(sdf, {name: values})`` as float32 arrays [z, y, x].
    """
    nz, ny, nx = grid.zyx
    sdf = np.empty((nz, ny, nx), np.float32)
    kept = {name: np.zeros((nz, ny, nx), np.float32) for name in attributes if not name.startswith("color")}
    for slab in wf.sample_grid(design, grid, attributes, device=device,
                               progress=lambda _s, f: progress("sample", f)):
        sdf[slab.z0:slab.z1] = slab.sdf
        inside = slab.inside
        for name in attributes:
            _require(design, name, slab, grid, inside)
            if name in kept:
                kept[name][slab.z0:slab.z1] = np.where(inside, slab.values[name], 0.0)
        if per_slab is not None:
            per_slab(slab)
    return sdf, kept


def _require(design, name: str, slab, grid: Grid, inside: np.ndarray) -> None:
    defined = slab.defined[name][inside]
    if defined.all():
        return
    k, j, i = (axis[~defined] for axis in np.nonzero(inside))
    points = np.stack([grid.origin[a] + (idx + 0.5) * grid.voxel[a] for a, idx in
                       enumerate((i, j, k + slab.z0))], -1)
    require_defined(design, name, defined[~defined], points, consumer="the slicer-project compiler")


def bin_edges(values: np.ndarray, count: int, binning: str) -> np.ndarray:
    """``count + 1`` increasing edges over ``values`` (duplicates merged, so a constant field gives one bin).

    Args:
        values: The field's values at the body's voxels.
        count: Requested number of bins (>= 1).
        binning: ``uniform`` or ``adaptive`` (quantiles: equal voxel counts).
    """
    low, high = float(values.min()), float(values.max())
    if binning == "adaptive":
        edges = np.quantile(values.astype(np.float64), np.linspace(0.0, 1.0, count + 1))
    else:
        edges = np.linspace(low, high, count + 1)
    edges = np.unique(edges)
    if edges.size < 2 or high - low <= 1e-9 * max(1.0, abs(high)):
        return np.array([low, high])
    return edges


def label_bins(values: np.ndarray, inside: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Labels ``1..N`` of the bins ``[e_r, e_{r+1})`` (the last bin closed), ``0`` outside the body."""
    inner = edges[1:-1]
    labels = np.searchsorted(inner, values, side="right").astype(np.uint8) + 1
    labels[~inside] = 0
    return labels


def scalar_regions(labels: np.ndarray, values: np.ndarray, edges: np.ndarray, setting: str,
                   flow: np.ndarray | None = None) -> list[Region]:
    """One :class:`Region` per non-empty bin, carrying the bin's mean value (and mean flow)."""
    count = edges.size - 1
    flat = labels.ravel()
    voxels = np.bincount(flat, minlength=count + 1)[1:]
    sums = np.bincount(flat, weights=values.ravel(), minlength=count + 1)[1:]
    flows = np.bincount(flat, weights=flow.ravel(), minlength=count + 1)[1:] if flow is not None else None
    regions = []
    for r in range(count):
        if voxels[r] == 0:
            continue
        mean = float(sums[r] / voxels[r])
        low = -np.inf if r == 0 else float(edges[r])
        high = np.inf if r == count - 1 else float(edges[r + 1])
        regions.append(Region(r, low, high, setting_value(setting, mean), int(voxels[r]),
                              flow=None if flows is None else float(flows[r] / voxels[r])))
    return regions


def setting_value(setting: str, mean: float) -> float:
    """What the slicer is told for a bin of mean value ``mean`` (whole counts and whole °C: slicers take integers)."""
    if setting == "fill_density":
        return float(np.clip(round(mean, 2), 0.0, 100.0))
    if setting in ("perimeters", "solid_layers"):
        return float(max(0, round(mean)))
    return float(round(mean)) if setting == "temperature" else mean


def scalar_volume(design, grid: Grid, setting: str, attribute: str, count: int, binning: str,
                  device: str | None, progress) -> RegionVolume:
    """Sample and bin a scalar field (plus ``flow_rate`` for temperature) into a :class:`RegionVolume`."""
    attributes = [attribute] + (["flow_rate"] if setting == "temperature" else [])
    sdf, kept = sample_volume(design, grid, attributes, device, progress)
    inside = sdf <= 0.0
    if not inside.any():
        raise PlanError("the design has no inside voxel on the region grid", "slicer regions",
                        "use a finer --set voxel=... or check the design's geometry")
    values = kept[attribute]
    edges = bin_edges(values[inside], count, binning)
    labels = label_bins(values, inside, edges)
    regions = scalar_regions(labels, values, edges, setting, kept.get("flow_rate"))
    return RegionVolume(grid, sdf, labels, regions, values=values, edges=edges)
