"""Infill from scan lines against the layer SDF (rectilinear) or from a gyroid's layer section (millimetres).

Scan lines run along x on even layers and along y on odd ones, one line spacing apart for solid infill.
Sparse infill keeps line ``i`` where ``floor((i + 1) d) > floor(i d)`` for the local density fraction
``d``, so the density may itself be a field (``infill_density``, %) and lines stay aligned where it is
constant. Line ends are the zero crossings of ``sdf - level`` found on the layer grid (linear
interpolation between samples). Top and bottom solid regions are where any of the layers within
``top``/``bottom`` layers lacks infill room.
"""

from __future__ import annotations

import math

import numpy as np

from .layers import LayerFrame, bilinear, contours
from .paths import INTERNAL_INFILL, SOLID_INFILL, ToolPath

GYROID_LENGTH_PER_AREA = 0.39  # mm of gyroid section curve per mm² at wavenumber 1/mm (measured numerically)


def solid_mask(sdf_neighbours: list[np.ndarray | None], level: float, shape: tuple[int, int]) -> np.ndarray:
    """Where the layer must be solid: a neighbour layer (None = beyond the stack) has no infill room there."""
    solid = np.zeros(shape, bool)
    for other in sdf_neighbours:
        if other is None:
            return np.ones(shape, bool)
        solid |= other > level
    return solid


def _line_field(field: np.ndarray, origin: float, pitch: float, coords: np.ndarray) -> np.ndarray:
    """Rows of ``field`` linearly interpolated at line positions ``coords`` (mm)."""
    r = np.clip((coords - origin) / pitch - 0.5, 0, field.shape[0] - 1.000001)
    r0 = np.floor(r).astype(np.int64)
    t = (r - r0)[:, None]
    return field[r0] * (1 - t) + field[r0 + 1] * t


def _runs(keep: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(line, first column, last column) of every run of True along axis 1."""
    padded = np.pad(keep, ((0, 0), (1, 1))).astype(np.int8)
    step = np.diff(padded, axis=1)
    lines, starts = np.nonzero(step == 1)
    _, ends = np.nonzero(step == -1)
    return lines, starts, ends - 1


def _edge(values: np.ndarray, inside: np.ndarray, lines, cols, outward: int, level: float) -> np.ndarray:
    """Fractional column of a run's end: the level crossing at a geometric edge, else the cell edge."""
    nx = values.shape[1]
    other = np.clip(cols + outward, 0, nx - 1)
    geometric = (other != cols) & ~inside[lines, other]
    a, b = values[lines, cols], values[lines, other]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip((level - a) / (b - a), 0.0, 1.0)
    return np.where(geometric, cols + outward * np.nan_to_num(t), cols + 0.5 * outward)


def scan_segments(sdf: np.ndarray, keep: np.ndarray, frame: LayerFrame, level: float, axis: int,
                  spacing: float, min_length: float) -> list[np.ndarray]:
    """Segments ((2, 2) mm) of scan lines ``spacing`` apart where ``sdf < level`` and ``keep``.

    ``keep`` is either a layer-grid mask or an ``(n_lines, n_cols)`` mask over the lines (see
    :func:`line_positions`).
    """
    lines = _ScanLines(sdf, frame, axis, spacing)
    return lines.segments(lines.keep(keep), level, min_length)


class _ScanLines:
    """A layer's scan lines ``spacing`` apart along ``axis``, and the layer SDF interpolated onto them."""

    def __init__(self, sdf: np.ndarray, frame: LayerFrame, axis: int, spacing: float):
        self.axis, self.shape = axis, sdf.shape
        self.values, _, self.origin, self.pitch, self.cross_origin, self.cross_pitch = _oriented(sdf, sdf, frame,
                                                                                                 axis)
        self.coords = line_positions(self.cross_origin, self.cross_pitch, self.values.shape[0], spacing)
        self.sdf = self.field(self.values)

    def keep(self, mask: np.ndarray, line_field: np.ndarray | None = None) -> np.ndarray:
        """A layer-grid mask (or one already over the lines) as a mask over the lines; ``line_field``: the
        grid mask's own interpolation onto the lines, when already made."""
        if self.axis == 1 and mask.shape == self.shape:
            mask = mask.T
        if mask.shape == self.sdf.shape:
            return mask
        return (line_field if line_field is not None else self.field(mask.astype(np.float32))) > 0.5

    def field(self, oriented: np.ndarray) -> np.ndarray:
        """An (oriented) layer field's rows interpolated at the lines."""
        return _line_field(oriented, self.cross_origin, self.cross_pitch, self.coords)

    def segments(self, line_keep: np.ndarray, level: float, min_length: float) -> list[np.ndarray]:
        inside = self.sdf < level
        lines, first, last = _runs(inside & line_keep)
        start = _edge(self.sdf, inside, lines, first, -1, level)
        end = _edge(self.sdf, inside, lines, last, +1, level)
        a, b = self.origin + (start + 0.5) * self.pitch, self.origin + (end + 0.5) * self.pitch
        long_enough = (b - a) >= min_length
        segments = []
        for line, s, e in zip(lines[long_enough], a[long_enough], b[long_enough], strict=True):
            c = self.coords[line]
            segments.append(np.array([[s, c], [e, c]]) if self.axis == 0 else np.array([[c, s], [c, e]]))
        return segments


def line_positions(cross_origin: float, cross_pitch: float, count: int, spacing: float) -> np.ndarray:
    """Scan-line coordinates across the lines (mm): multiples of ``spacing`` (plus half), so layers align."""
    lo, hi = cross_origin, cross_origin + count * cross_pitch
    first, last = math.ceil(lo / spacing - 0.5), math.floor(hi / spacing - 0.5)
    return (np.arange(first, last + 1) + 0.5) * spacing


def _oriented(sdf, keep, frame: LayerFrame, axis: int):
    if axis == 0:
        return sdf, keep, frame.origin[0], frame.pitch[0], frame.origin[1], frame.pitch[1]
    keep_t = keep.T if keep.shape == sdf.shape else keep
    return sdf.T, keep_t, frame.origin[1], frame.pitch[1], frame.origin[0], frame.pitch[0]


def density_keep(sdf: np.ndarray, solid: np.ndarray, density: np.ndarray, frame: LayerFrame, axis: int,
                 width: float, line_solid: np.ndarray | None = None) -> np.ndarray:
    """Per scan line (one width apart) and column: sparse infill keeps line ``i`` where density selects it
    (``line_solid``: the solid mask already interpolated onto these lines, when the caller has it)."""
    values, solid_o, _, _, cross_origin, cross_pitch = _oriented(sdf, solid, frame, axis)
    dens_o = density if axis == 0 else density.T
    coords = line_positions(cross_origin, cross_pitch, values.shape[0], width)
    index = np.round(coords / width - 0.5)[:, None]
    if dens_o.size and dens_o.min() == dens_o.max():  # one density: every column of a line gets the same value
        dens_o = dens_o[:, :1]
    fraction = np.clip(_line_field(dens_o, cross_origin, cross_pitch, coords) / 100.0, 0.0, 1.0)
    selected = np.floor((index + 1) * fraction + 1e-9) > np.floor(index * fraction + 1e-9)
    if line_solid is None:
        line_solid = _line_field(solid_o.astype(np.float32), cross_origin, cross_pitch, coords)
    return selected & (line_solid <= 0.5)


def rectilinear(sdf, solid, density, frame: LayerFrame, level: float, axis: int, width: float) -> list[ToolPath]:
    """Solid lines where ``solid``, density-selected lines elsewhere, all inside ``sdf < level`` (the SDF and
    the solid mask are interpolated onto the lines once for both)."""
    lines = _ScanLines(sdf, frame, axis, width)
    line_solid = lines.field((solid if axis == 0 else solid.T).astype(np.float32))
    paths = [ToolPath(SOLID_INFILL, seg, False) for seg in lines.segments(lines.keep(solid, line_solid), level, width)]
    sparse = density_keep(sdf, solid, density, frame, axis, width, line_solid)
    paths += [ToolPath(INTERNAL_INFILL, seg, False) for seg in lines.segments(lines.keep(sparse), level, width)]
    return paths


def gyroid(sdf, solid, density_fraction: float, frame: LayerFrame, z: float, level: float, width: float,
           tolerance: float) -> list[ToolPath]:
    """Sparse infill along the gyroid's section at height ``z``; solid regions stay rectilinear."""
    if density_fraction <= 0:
        return []
    k = density_fraction / (GYROID_LENGTH_PER_AREA * width)
    ny, nx = sdf.shape
    x = frame.origin[0] + (np.arange(nx) + 0.5) * frame.pitch[0]
    y = frame.origin[1] + (np.arange(ny) + 0.5) * frame.pitch[1]
    gx, gy = np.meshgrid(k * x, k * y)
    g = np.sin(gx) * np.cos(gy) + np.sin(gy) * np.cos(k * z) + np.sin(k * z) * np.cos(gx)
    blocked = (sdf >= level) | solid
    g = np.where(blocked, 1.5, g)  # no section curve where there is no sparse infill room
    paths = []
    for curve in contours(g, 0.0, frame, tolerance, min_length=width):
        room = bilinear(sdf, frame, curve) < level - max(frame.pitch)
        inside = room & (bilinear(np.where(blocked, 1.0, -1.0), frame, curve) < -0.99)
        paths += [ToolPath(INTERNAL_INFILL, piece, False) for piece in _pieces(curve, inside) if len(piece) >= 2]
    return paths


def _pieces(points: np.ndarray, keep: np.ndarray) -> list[np.ndarray]:
    lines, first, last = _runs(keep[None, :])
    return [points[a:b + 1] for a, b in zip(first, last, strict=True) if b > a]
