"""Geometry primitives, each one registration: op code, parameters, Warp lowering, numpy reference, bounds.

A primitive's Warp lowering is a call template over its parameters and the query point ``{p}`` (the
functions live in :mod:`wfab.kernels.sdf_library`, or in any module given as ``warp_module``, imported
into the generated kernel); its numpy reference evaluates the same distance on (N, 3) float64 points
(the test oracle); its bounds map the parameters to an axis-aligned box ``(lo, hi)`` in mm, or
:data:`UNBOUNDED`. Registration checks every part is there, so a forgotten piece fails at once instead
of silently making a shape unbounded or unlowerable. Built-in op codes keep their saved-design index
(:data:`wfab.design.ir.OPS`); new primitives are keyed by name.

Adding one (this is all)::

    star = wf.register_primitive(wf.Primitive(
        "my_star", ("r",), "my_star_sdf({p}, {0})", lambda p, r: ..., lambda r: ((-r,) * 3, (r,) * 3),
        warp_module=my_warp_funcs))
    part = star(5.0)        # wf.register_primitive returns the constructor of wf shapes
                            # sample, sample_grid, compile and the reference all know it
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from wfab.errors import DesignError

from .extensions import load_builtin_extensions
from .ir import Node, register_op

UNBOUNDED = "unbounded"


@dataclass(frozen=True)
class Primitive:
    """One geometry primitive.

    Attributes:
        op: Op code name.
        params: Parameter names, in order (mm unless said).
        warp: Warp call template: ``{p}`` the query point, ``{0}``... the parameters.
        reference: numpy ``(points (N, 3), *params) -> sdf (N,)``.
        bounds: ``(*params) -> (lo, hi)`` mm, or :data:`UNBOUNDED`.
        warp_module: The module defining the template's ``@wp.func`` (None: the SDF library).
    """

    op: str
    params: tuple[str, ...]
    warp: str
    reference: Callable
    bounds: Callable | str
    warp_module: ModuleType | None = None

    def box(self, params: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray] | None:
        """The primitive's bounding box for these parameters, or None when unbounded."""
        if self.bounds == UNBOUNDED:
            return None
        lo, hi = self.bounds(*params)
        return np.asarray(lo, float), np.asarray(hi, float)


_REGISTRY: dict[str, Primitive] = {}


def register_primitive(primitive: Primitive) -> Primitive:
    """Register ``primitive`` everywhere it is needed (op code, lowering, reference, bounds).

    ``wf.register_primitive`` (:func:`wfab.design.geometry.register_primitive`) also returns its constructor.
    """
    _check(primitive)
    register_op(primitive.op)
    _REGISTRY[primitive.op] = primitive
    return primitive


def primitive_node(op: str, params) -> Node:
    """The node of primitive ``op`` with ``params`` (checked for count and finiteness)."""
    shape = primitive(op)
    values = tuple(float(v) for v in params)
    if len(values) != len(shape.params) or not all(np.isfinite(values)):
        raise DesignError(f"{op} takes {len(shape.params)} finite parameter(s) ({', '.join(shape.params)}), "
                          f"got {list(params)}")
    return Node(op, (), values)


def _check(primitive: Primitive) -> None:
    where = f"primitive {primitive.op!r}"
    if not primitive.op.isidentifier():
        raise DesignError("a primitive's op must be an identifier", where=where)
    if primitive.op in _REGISTRY:
        raise DesignError("a primitive of this name is registered already", where=where,
                          hint="choose another op name")
    if not isinstance(primitive.warp, str) or "{p}" not in primitive.warp:
        raise DesignError("the Warp lowering must be a call template using {p}", where=where)
    if not callable(primitive.reference):
        raise DesignError("the numpy reference is missing", where=where, hint="give reference=fn(points, *params)")
    if not (callable(primitive.bounds) or primitive.bounds == UNBOUNDED):
        raise DesignError("the bounds are missing", where=where, hint="give bounds=fn(*params) or UNBOUNDED")


def is_primitive(op: str) -> bool:
    if op not in _REGISTRY:
        load_builtin_extensions()
    return op in _REGISTRY


def primitive(op: str) -> Primitive:
    """The registered primitive ``op``."""
    if not is_primitive(op):
        raise DesignError(f"{op!r} is not a registered primitive", hint=f"primitives: {', '.join(_REGISTRY)}")
    return _REGISTRY[op]


def primitives() -> list[str]:
    load_builtin_extensions()
    return list(_REGISTRY)


# --- the built-in primitives (numpy references in float64) -----------------------------------------------

def _length(*parts):
    return np.sqrt(sum(p * p for p in parts))


def _box(p, hx, hy, hz):
    q = np.abs(p) - np.array([hx, hy, hz])
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return outside + np.minimum(q.max(axis=1), 0.0)


def _cylinder(p, r, h):
    dx = _length(p[:, 0], p[:, 1]) - r
    dz = np.abs(p[:, 2]) - h / 2
    return _length(np.maximum(dx, 0), np.maximum(dz, 0)) + np.minimum(np.maximum(dx, dz), 0.0)


def _cone(p, r1, r2, h):
    hh = h / 2
    qx, qy = _length(p[:, 0], p[:, 1]), p[:, 2]
    k2x, k2y = r2 - r1, 2 * hh
    rr = np.where(qy < 0, r1, r2)
    cax, cay = qx - np.minimum(qx, rr), np.abs(qy) - hh
    t = np.clip(((r2 - qx) * k2x + (hh - qy) * k2y) / (k2x * k2x + k2y * k2y), 0, 1)
    cbx, cby = qx - r2 + k2x * t, qy - hh + k2y * t
    s = np.where((cbx < 0) & (cay < 0), -1.0, 1.0)
    return s * np.sqrt(np.minimum(cax * cax + cay * cay, cbx * cbx + cby * cby))


def _capsule(p, ax, ay, az, bx, by, bz, r):
    a, b = np.array([ax, ay, az]), np.array([bx, by, bz])
    pa, ba = p - a, b - a
    denom = ba @ ba
    t = np.clip(pa @ ba / denom, 0, 1) if denom > 0 else np.zeros(len(p))
    return np.linalg.norm(pa - t[:, None] * ba, axis=1) - r


def _ellipsoid(p, rx, ry, rz):
    radii = np.array([rx, ry, rz])
    k0 = np.linalg.norm(p / radii, axis=1)
    k1 = np.linalg.norm(p / radii**2, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(k1 == 0, -radii.min(), k0 * (k0 - 1) / k1)


def _tpms(p, cell, thickness, kind):
    k = 2 * np.pi / cell
    x, y, z = (p[:, i] * k for i in range(3))
    sx, sy, sz, cx, cy, cz = np.sin(x), np.sin(y), np.sin(z), np.cos(x), np.cos(y), np.cos(z)
    if kind == "gyroid":
        f = sx * cy + sy * cz + sz * cx
        g = (cx * cy - sz * sx, cy * cz - sx * sy, cz * cx - sy * sz)
    elif kind == "schwarz_p":
        f = cx + cy + cz
        g = (sx, sy, sz)
    else:
        f = sx * sy * sz + sx * cy * cz + cx * sy * cz + cx * cy * sz
        g = (cx * sy * sz + cx * cy * cz - sx * sy * cz - sx * cy * sz,
             sx * cy * sz - sx * sy * cz + cx * cy * cz - cx * sy * sz,
             sx * sy * cz - sx * cy * sz - cx * sy * sz + cx * cy * cz)
    grad = k * _length(*g)
    return np.abs(f) / np.maximum(grad, 1e-3 * k) - thickness / 2


def _centred(*half):
    half = np.asarray(half, float)
    return -half, half


def _capsule_bounds(ax, ay, az, bx, by, bz, r):
    a, b = np.array([ax, ay, az]), np.array([bx, by, bz])
    return np.minimum(a, b) - r, np.maximum(a, b) + r


BUILTIN = (
    Primitive("sphere", ("radius",), "sdf_sphere({p}, {0})", lambda p, r: np.linalg.norm(p, axis=1) - r,
              lambda r: _centred(r, r, r)),
    Primitive("box", ("x", "y", "z"), "sdf_box({p}, 0.5 * {0}, 0.5 * {1}, 0.5 * {2})",
              lambda p, x, y, z: _box(p, x / 2, y / 2, z / 2), lambda x, y, z: _centred(x / 2, y / 2, z / 2)),
    Primitive("rounded_box", ("x", "y", "z", "radius"), "sdf_rounded_box({p}, 0.5 * {0}, 0.5 * {1}, 0.5 * {2}, {3})",
              lambda p, x, y, z, r: _box(p, x / 2 - r, y / 2 - r, z / 2 - r) - r,
              lambda x, y, z, r: _centred(x / 2, y / 2, z / 2)),
    Primitive("cylinder", ("radius", "height"), "sdf_cylinder({p}, {0}, {1})", _cylinder,
              lambda r, h: _centred(r, r, h / 2)),
    Primitive("cone", ("radius_bottom", "radius_top", "height"), "sdf_cone({p}, {0}, {1}, {2})", _cone,
              lambda r1, r2, h: _centred(max(r1, r2), max(r1, r2), h / 2)),
    Primitive("capsule", ("ax", "ay", "az", "bx", "by", "bz", "radius"),
              "sdf_capsule({p}, wp.vec3({0}, {1}, {2}), wp.vec3({3}, {4}, {5}), {6})", _capsule, _capsule_bounds),
    Primitive("torus", ("major_radius", "minor_radius"), "sdf_torus({p}, {0}, {1})",
              lambda p, big, small: _length(_length(p[:, 0], p[:, 1]) - big, p[:, 2]) - small,
              lambda big, small: _centred(big + small, big + small, small)),
    Primitive("ellipsoid", ("rx", "ry", "rz"), "sdf_ellipsoid({p}, {0}, {1}, {2})", _ellipsoid,
              lambda rx, ry, rz: _centred(rx, ry, rz)),
    Primitive("plane", ("nx", "ny", "nz", "offset"), "sdf_plane({p}, {0}, {1}, {2}, {3})",
              lambda p, nx, ny, nz, off: p @ np.array([nx, ny, nz]) - off, UNBOUNDED),
    Primitive("gyroid", ("cell", "thickness"), "sdf_gyroid({p}, {0}, {1})",
              lambda p, c, t: _tpms(p, c, t, "gyroid"), UNBOUNDED),
    Primitive("schwarz_p", ("cell", "thickness"), "sdf_schwarz_p({p}, {0}, {1})",
              lambda p, c, t: _tpms(p, c, t, "schwarz_p"), UNBOUNDED),
    Primitive("diamond", ("cell", "thickness"), "sdf_diamond({p}, {0}, {1})",
              lambda p, c, t: _tpms(p, c, t, "diamond"), UNBOUNDED),
)
for _builtin in BUILTIN:
    register_primitive(_builtin)
