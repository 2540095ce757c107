"""Sampling grids every target plans with: voxel grids (slabs of layers) and layer grids (fine 2-D layers).

Voxel convention (the one place it is written): voxel ``(i, j, k)`` of a :class:`Grid` has its centre at
``origin + ((i + 0.5) dx, (j + 0.5) dy, (k + 0.5) dz)`` mm; arrays are indexed ``[k, j, i]`` (z, y, x), so
``array[k]`` is layer k counted from the build plate up, rows run along +y and columns along +x. Sample
``(i, j)`` of layer ``k`` of a :class:`LayerGrid` is at ``(x0 + (i + 0.5) px, y0 + (j + 0.5) py, z[k])``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from wfab.design.geometry import Shape, root_node
from wfab.errors import DesignError, PlanError, UnboundedGeometryError

WARP_DIM_LIMIT = 2**31 - 1
Vec3 = tuple[float, float, float]


def voxel_size(voxel: Sequence[float] | float) -> Vec3:
    """Three positive voxel edges (mm) from one number or three."""
    voxel = (float(voxel),) * 3 if isinstance(voxel, int | float) else tuple(float(v) for v in voxel)
    if len(voxel) != 3 or not all(math.isfinite(v) and v > 0 for v in voxel):
        raise DesignError(f"voxel size must be three positive numbers (mm), got {voxel}")
    return voxel  # type: ignore[return-value]


def design_bounds(design, padding: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The design's bounding box ``(lo, hi)`` in mm, widened by ``padding``; unbounded designs raise."""
    bounds = Shape(root_node(design)).bounds()
    if bounds is None:
        raise UnboundedGeometryError("the design is unbounded, so no grid can cover it",
                                     where=root_node(design).label(),
                                     hint="intersect planes and lattices with a bounded body (wf.box(...) & ...)")
    return np.asarray(bounds[0], float) - padding, np.asarray(bounds[1], float) + padding


def cell_centres(origin: float, pitch: float, count: int) -> np.ndarray:
    """Centres (mm) of ``count`` cells of ``pitch`` starting at ``origin``."""
    return origin + (np.arange(count) + 0.5) * pitch


@dataclass(frozen=True)
class Grid:
    """A regular voxel grid: ``origin`` (mm, the corner), ``voxel`` (dx, dy, dz) mm, ``shape`` (nx, ny, nz)."""

    origin: Vec3
    voxel: Vec3
    shape: tuple[int, int, int]

    @classmethod
    def covering(cls, design, voxel: Sequence[float] | float, padding: float = 0.0) -> Grid:
        """The grid whose voxels cover the design's bounding box (centred on it)."""
        voxel = voxel_size(voxel)
        lo, hi = design_bounds(design, padding)
        shape = tuple(max(1, math.ceil((h - l) / v - 1e-9)) for l, h, v in zip(lo, hi, voxel, strict=True))
        centre = (lo + hi) / 2
        origin = tuple(float(c - n * v / 2) for c, n, v in zip(centre, shape, voxel, strict=True))
        return cls(origin, voxel, shape)  # type: ignore[arg-type]

    @property
    def count(self) -> int:
        nx, ny, nz = self.shape
        return nx * ny * nz

    @property
    def zyx(self) -> tuple[int, int, int]:
        """The array shape ``(nz, ny, nx)``."""
        nx, ny, nz = self.shape
        return nz, ny, nx

    @property
    def size_mm(self) -> np.ndarray:
        return np.asarray(self.shape, float) * np.asarray(self.voxel, float)

    def centres(self, axis: int) -> np.ndarray:
        """Voxel-centre coordinates (mm) along ``axis`` (0 = x, 1 = y, 2 = z)."""
        return cell_centres(self.origin[axis], self.voxel[axis], self.shape[axis])

    def point(self, i: int, j: int, k: int) -> np.ndarray:
        """The centre (mm) of voxel ``(i, j, k)``."""
        return np.asarray(self.origin) + (np.array([i, j, k], float) + 0.5) * np.asarray(self.voxel)

    def slab_point(self, z0: int, slab_shape: tuple[int, ...]):
        """A function from a flat index into a slab starting at layer ``z0`` to that voxel's centre (mm)."""
        def point(flat: int) -> np.ndarray:
            k, j, i = np.unravel_index(flat, slab_shape[:3])
            return self.point(int(i), int(j), int(k) + z0)
        return point

    def check_warp_limits(self, where: str = "grid") -> None:
        """Raise :class:`PlanError` if a layer or an axis exceeds Warp's 32-bit launch limits."""
        nx, ny, nz = self.shape
        if max(nx, ny, nz) > WARP_DIM_LIMIT or nx * ny > WARP_DIM_LIMIT:
            raise PlanError(f"grid {self.shape} voxels exceeds Warp's per-dimension limit ({WARP_DIM_LIMIT})",
                            where, "use a coarser voxel or split the design")


@dataclass(frozen=True)
class LayerGrid:
    """Fine 2-D grids at given heights: ``origin_xy`` (mm, corner), ``pitch_xy`` (mm), ``shape_xy`` (nx, ny),
    ``z`` (mm, one height per layer, ascending)."""

    origin_xy: tuple[float, float]
    pitch_xy: tuple[float, float]
    shape_xy: tuple[int, int]
    z: tuple[float, ...]

    @classmethod
    def covering(cls, design, pitch_xy: Sequence[float] | float, z: Sequence[float],
                 padding: float = 0.0) -> LayerGrid:
        """Layers at heights ``z`` whose cells cover the design's footprint (centred on it)."""
        pitch = voxel_size(pitch_xy if isinstance(pitch_xy, int | float) else (*pitch_xy, 1.0))[:2]
        lo, hi = design_bounds(design, padding)
        shape = tuple(max(1, math.ceil((hi[a] - lo[a]) / pitch[a] - 1e-9)) for a in range(2))
        origin = tuple(float((lo[a] + hi[a]) / 2 - shape[a] * pitch[a] / 2) for a in range(2))
        heights = tuple(float(v) for v in z)
        if not heights or not all(math.isfinite(v) for v in heights):
            raise DesignError(f"layer heights must be finite numbers (mm), got {list(z)[:4]}")
        return cls(origin, pitch, shape, heights)  # type: ignore[arg-type]

    @property
    def count(self) -> int:
        return self.shape_xy[0] * self.shape_xy[1] * len(self.z)

    def centres(self, axis: int) -> np.ndarray:
        """Cell-centre coordinates (mm) along ``axis`` (0 = x, 1 = y)."""
        return cell_centres(self.origin_xy[axis], self.pitch_xy[axis], self.shape_xy[axis])

    def as_voxel_grid(self, index: int, thickness: float = 1.0) -> Grid:
        """A one-layer voxel :class:`Grid` whose voxel centres are layer ``index``'s samples."""
        px, py = self.pitch_xy
        origin = (self.origin_xy[0], self.origin_xy[1], self.z[index] - thickness / 2)
        return Grid(origin, (px, py, thickness), (self.shape_xy[0], self.shape_xy[1], 1))
