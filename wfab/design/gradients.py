"""Gradient helpers: the paper's Fig. 2 cases as ready-made fields (mm).

Each helper blends two values ``a`` and ``b`` (scalars, vectors, RGBA or fraction fields) by a
parameter ``t`` clamped to [0, 1], so values hold constant beyond the ends.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from wfab.errors import DesignError

from .fields import D, Field, FieldLike, X, Y, Z, as_field, atan2, clamp, lerp, sin, sqrt

Vec = Sequence[float]


def _unit(vector: Vec, what: str) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in vector)
    norm = math.sqrt(x * x + y * y + z * z)
    if norm == 0.0:
        raise DesignError(f"{what} must not be the zero vector")
    return x / norm, y / norm, z / norm


def _along(direction: Vec, origin: Vec = (0.0, 0.0, 0.0)) -> Field:
    """Signed coordinate along a unit direction from an origin."""
    ux, uy, uz = direction
    ox, oy, oz = (float(c) for c in origin)
    return (X - ox) * ux + (Y - oy) * uy + (Z - oz) * uz


def linear(a: FieldLike, b: FieldLike, start: Vec, end: Vec) -> Field:
    """``a`` at ``start``, ``b`` at ``end``, linear in between along the segment, clamped beyond it."""
    sx, sy, sz = (float(c) for c in start)
    ex, ey, ez = (float(c) for c in end)
    length = math.dist((sx, sy, sz), (ex, ey, ez))
    if length == 0.0:
        raise DesignError("linear(): start and end are the same point", hint="give two distinct points (mm)")
    direction = ((ex - sx) / length, (ey - sy) / length, (ez - sz) / length)
    t = clamp(_along(direction, start) / length, 0.0, 1.0)
    return lerp(a, b, t)


def spherical(a: FieldLike, b: FieldLike, radius: float, center: Vec = (0.0, 0.0, 0.0)) -> Field:
    """``a`` at ``center``, ``b`` at distance ``radius`` and beyond (spherical radius)."""
    cx, cy, cz = (float(c) for c in center)
    r = sqrt((X - cx) * (X - cx) + (Y - cy) * (Y - cy) + (Z - cz) * (Z - cz))
    return lerp(a, b, clamp(r / float(radius), 0.0, 1.0))


def radial(a: FieldLike, b: FieldLike, radius: float, center: Vec = (0.0, 0.0, 0.0),
           axis: Vec = (0.0, 0.0, 1.0)) -> Field:
    """``a`` on the axis through ``center``, ``b`` at distance ``radius`` from it (cylindrical radius)."""
    u = _unit(axis, "radial(): axis")
    cx, cy, cz = (float(c) for c in center)
    h = _along(u, center)
    dx, dy, dz = X - cx - h * u[0], Y - cy - h * u[1], Z - cz - h * u[2]
    r = sqrt(dx * dx + dy * dy + dz * dz)
    return lerp(a, b, clamp(r / float(radius), 0.0, 1.0))


def cylindrical(a: FieldLike, b: FieldLike, center: Vec = (0.0, 0.0, 0.0)) -> Field:
    """Angular sweep around the z axis through ``center``: ``a`` at angle -180°, ``b`` at +180°."""
    cx, cy = float(center[0]), float(center[1])
    theta = atan2(Y - cy, X - cx)
    return lerp(a, b, (theta + math.pi) / (2.0 * math.pi))


def boundary(a: FieldLike, b: FieldLike, depth: float) -> Field:
    """``a`` on the body's surface, ``b`` at ``depth`` mm inside and deeper (distance from boundary)."""
    if depth <= 0:
        raise DesignError(f"boundary(): depth must be positive, got {depth}")
    return lerp(a, b, clamp(-D / float(depth), 0.0, 1.0))


def periodic(a: FieldLike, b: FieldLike, period: float, axis: Vec = (1.0, 0.0, 0.0), phase: float = 0.0) -> Field:
    """Sinusoid between ``a`` and ``b`` along ``axis`` with ``period`` mm (``phase`` in radians)."""
    if period <= 0:
        raise DesignError(f"periodic(): period must be positive, got {period}")
    u = _unit(axis, "periodic(): axis")
    t = 0.5 + 0.5 * sin(_along(u) * (2.0 * math.pi / float(period)) + phase)
    return lerp(as_field(a), as_field(b), t)
