"""Layers straight from the SDF: heights, the fine 2-D layer grid and oriented iso-contours (millimetres).

Each layer is sampled once on a :class:`~wfab.kernels.grid.LayerGrid` at its mid-height (in-plane pitch a
fraction of the line width). Contours of the layer's SDF at any level come from marching squares
(contourpy), are simplified within a tolerance (shapely) and oriented so
that the material is on the left: outer boundaries counter-clockwise, holes clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wfab.errors import MissingDependencyError, PlanError

from .batch import path_sums


def iso_lines(field: np.ndarray, level: float) -> list[np.ndarray]:
    """Closed iso-lines of ``field == level`` as (n, 2) (row, col) arrays, first point repeated at the end.

    Marching squares by contourpy (the C++ contouring behind matplotlib); lines cut by the grid border are
    dropped (the layer grid is padded so that the body's never are).
    """
    try:
        import contourpy
    except ImportError as error:
        raise MissingDependencyError("the mex target needs contourpy for layer contours", "",
                                     'pip install "wfab[mex]"') from error
    lines = contourpy.contour_generator(z=field, line_type="Separate").lines(level)
    return [line[:, ::-1] for line in lines if len(line) >= 4 and _closed(line[0].tolist(), line[-1].tolist())]


def _closed(first: list[float], last: list[float]) -> bool:
    """``np.allclose(first, last)`` of two points, in plain floats."""
    return all(abs(a - b) <= 1e-08 + 1e-05 * abs(b) for a, b in zip(first, last, strict=True))


def _shapely():
    try:
        import shapely
    except ImportError as error:
        raise MissingDependencyError("the mex target needs shapely to simplify contours", "",
                                     'pip install "wfab[mex]"') from error
    return shapely


@dataclass(frozen=True)
class LayerStack:
    """Layer tops ``z_top`` and thicknesses ``height`` (mm), bottom up; the build plate is at ``z_base``."""

    z_base: float
    z_top: np.ndarray
    height: np.ndarray

    @property
    def z_mid(self) -> np.ndarray:
        """Where each layer is sampled: half a layer below its top."""
        return self.z_top - self.height / 2.0

    def __len__(self) -> int:
        return len(self.z_top)


def layer_stack(z_min: float, z_max: float, layer_height: float, first_layer_height: float) -> LayerStack:
    """Layers from ``z_min`` up: the first ``first_layer_height`` thick, the rest ``layer_height``.

    The last layer is kept when its mid-height is still inside ``[z_min, z_max]``.
    """
    if z_max - z_min < first_layer_height / 2:
        raise PlanError(f"the design is {z_max - z_min:.3f} mm tall, less than half a first layer "
                        f"({first_layer_height} mm)", "layers", "use a thinner first layer or a taller body")
    count = 1 + max(0, math.floor((z_max - z_min - first_layer_height) / layer_height + 0.5))
    heights = np.full(count, float(layer_height))
    heights[0] = first_layer_height
    return LayerStack(float(z_min), z_min + np.cumsum(heights), heights)


@dataclass(frozen=True)
class LayerFrame:
    """The 2-D grid of one layer: ``origin`` corner (mm), ``pitch`` (mm), array shape ``(ny, nx)``."""

    origin: tuple[float, float]
    pitch: tuple[float, float]
    shape: tuple[int, int]

    def to_mm(self, rows_cols: np.ndarray) -> np.ndarray:
        """(row, col) array coordinates from marching squares to (x, y) mm."""
        x = self.origin[0] + (rows_cols[:, 1] + 0.5) * self.pitch[0]
        y = self.origin[1] + (rows_cols[:, 0] + 0.5) * self.pitch[1]
        return np.stack([x, y], axis=1)

    def to_index(self, xy: np.ndarray) -> np.ndarray:
        """(x, y) mm to fractional (col, row) array coordinates."""
        return np.stack([(xy[:, 0] - self.origin[0]) / self.pitch[0] - 0.5,
                         (xy[:, 1] - self.origin[1]) / self.pitch[1] - 0.5], axis=1)


def bilinear(field: np.ndarray, frame: LayerFrame, xy: np.ndarray) -> np.ndarray:
    """A layer field (indexed [row, col]) interpolated at (x, y) mm points, clamped at the grid edge."""
    idx = frame.to_index(np.asarray(xy, float))
    ny, nx = field.shape[:2]
    c = np.clip(idx[:, 0], 0, nx - 1.000001)
    r = np.clip(idx[:, 1], 0, ny - 1.000001)
    c0, r0 = np.floor(c).astype(np.int64), np.floor(r).astype(np.int64)
    tc, tr = c - c0, r - r0
    top = field[r0, c0] * (1 - tc) + field[r0, c0 + 1] * tc
    bottom = field[r0 + 1, c0] * (1 - tc) + field[r0 + 1, c0 + 1] * tc
    return top * (1 - tr) + bottom * tr


def contours(sdf: np.ndarray, level: float, frame: LayerFrame, tolerance: float,
             min_length: float = 0.0) -> list[np.ndarray]:
    """Closed iso-contours ``sdf == level`` as (n, 2) mm loops (last point = first), material on the left.

    Args:
        sdf: The layer's signed distance (mm), indexed [row (y), col (x)], positive on the grid border.
        level: The iso-level (mm); negative levels lie inside the body.
        frame: Where the grid lies.
        tolerance: Simplification tolerance (mm).
        min_length: Loops shorter than this (mm) are dropped.
    """
    if not (sdf < level).any():
        return []
    lines = iso_lines(sdf, level)
    if not lines:
        return []
    sizes = np.array([len(line) for line in lines], np.int64)
    loops = _material_left(frame.to_mm(np.vstack(lines)), sizes, sdf, frame, level)
    shapely = _shapely()
    rings = shapely.linearrings(loops, indices=np.repeat(np.arange(len(sizes)), sizes))
    simplified = shapely.simplify(rings, tolerance, preserve_topology=True)
    coords, which = shapely.get_coordinates(simplified, return_index=True)
    counts = np.bincount(which, minlength=len(sizes))
    steps = np.linalg.norm(np.diff(coords, axis=0), axis=1)
    within = np.ones(len(steps), bool)
    within[np.cumsum(counts)[:-1] - 1] = False  # from one ring's last point to the next ring's first
    lengths = path_sums(steps[within], np.maximum(counts - 1, 0)).tolist()
    bounds = np.concatenate([[0], np.cumsum(counts)]).tolist()
    return [coords[a:b] for a, b, n, length in zip(bounds[:-1], bounds[1:], counts.tolist(), lengths, strict=True)
            if n >= 4 and length >= min_length]


def _material_left(points: np.ndarray, sizes: np.ndarray, sdf: np.ndarray, frame: LayerFrame,
                   level: float) -> np.ndarray:
    """Loops (``sizes[k]`` points each, one after the other) with those reversed that need it for ``sdf < level``
    to lie on their left: probed a quarter cell to the left of each loop's longest step (the first if tied)."""
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    steps = np.diff(points, axis=0)
    squared = np.einsum("ij,ij->i", steps, steps)
    loop = np.repeat(np.arange(len(sizes)), sizes)[:-1]
    squared[starts[1:] - 1] = -1.0  # the step from one loop's last point to the next loop's first
    longest = np.maximum.reduceat(squared, starts)
    index = np.where(squared == longest[loop], np.arange(len(squared)), len(squared))
    i = np.minimum.reduceat(index, starts)
    step = steps[i]
    normal = np.stack([-step[:, 1], step[:, 0]], axis=1) / np.maximum(np.linalg.norm(step, axis=1), 1e-12)[:, None]
    probe = (points[i] + points[i + 1]) / 2 + normal * 0.25 * min(frame.pitch)
    flip = np.repeat(~(bilinear(sdf, frame, probe) < level), sizes)
    order = np.arange(len(points))
    mirrored = np.repeat(2 * starts + sizes - 1, sizes) - order  # a reversed loop's points, last first
    return points[np.where(flip, mirrored, order)]


def signed_area(loop: np.ndarray) -> float:
    """Shoelace area (mm²): positive for counter-clockwise loops."""
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1]))


BLOCK = 8  # cells per side of the blocks that bound the exact in-plane distance work


def planar_sdf(sdf: np.ndarray, frame: LayerFrame, depth: float) -> np.ndarray:
    """The layer section's own (in-plane) signed distance, exact to ``depth`` mm inside the boundary.

    Within a few line widths of a horizontal face the body's 3-D distance is the distance to that face, not
    to the section's outline, so perimeters need the 2-D distance. The sign is the 3-D sign. The in-plane
    distance is never smaller than the 3-D one, so samples deeper than ``depth`` (plus two cells) in 3-D keep
    it; every other inside sample takes its distance to the zero contour (marching squares, densified to half
    a cell) from a k-d tree, capped at that depth. Outside, the 3-D distance is kept (walls are what it
    measures there).
    """
    from scipy.spatial import cKDTree

    inside = sdf < 0
    cap = depth + 2 * max(frame.pitch)
    band = inside & (sdf > -cap)
    boundary = [frame.to_mm(c) for c in iso_lines(sdf, 0.0)]
    if not band.any() or not boundary:
        return sdf
    points = np.vstack([densify(c, max(frame.pitch) / 2) for c in boundary])
    rows, cols = np.nonzero(band)
    near = _near_blocks(points, frame, cap, sdf.shape)
    keep = near[rows // BLOCK, cols // BLOCK]
    rows, cols = rows[keep], cols[keep]
    centres = frame.to_mm(np.column_stack([rows, cols]).astype(np.float64))
    distance, _ = cKDTree(points).query(centres, distance_upper_bound=cap, workers=-1)  # (same result on any count)
    planar = np.where(band, -cap, sdf).astype(np.float32)
    planar[rows, cols] = -np.minimum(distance, cap)
    return planar


def _near_blocks(points: np.ndarray, frame: LayerFrame, reach: float, shape: tuple[int, int]) -> np.ndarray:
    """Blocks of BLOCK x BLOCK cells that lie within ``reach`` mm of any of ``points`` (conservatively)."""
    from scipy import ndimage

    blocks = (-(-shape[0] // BLOCK), -(-shape[1] // BLOCK))
    index = np.floor(frame.to_index(points) / BLOCK).astype(np.int64)
    near = np.zeros(blocks, bool)
    near[np.clip(index[:, 1], 0, blocks[0] - 1), np.clip(index[:, 0], 0, blocks[1] - 1)] = True
    steps = int(np.ceil(reach / (BLOCK * min(frame.pitch)))) + 1
    return ndimage.binary_dilation(near, np.ones((3, 3), bool), iterations=steps)


def densify(points: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline's vertices plus points along each segment no more than ``spacing`` apart."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    counts = np.maximum(1, np.ceil(steps / spacing).astype(np.int64))
    seg = np.repeat(np.arange(len(counts)), counts)
    t = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    t = t / np.repeat(counts, counts)
    return np.vstack([points[seg] + (points[seg + 1] - points[seg]) * t[:, None], points[-1:]])
