"""Geometry: primitives, transforms and booleans over signed distance fields (mm, negative inside).

A :class:`Shape` wraps a geometry :class:`~wfab.design.ir.Node`. Primitives are centred at the origin unless
placed; transforms only change the query point (``phi_T(p) = s * phi(T^-1 p)``) and attributes follow the
same inverse-coordinate rule.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from wfab.errors import DesignError

from .attach import attach_attribute
from .bounds import shape_bounds
from .ir import Node
from .primitives import Primitive, primitive_node
from .primitives import register_primitive as _register

Vec3 = Sequence[float]
ResolverSpec = str | Callable


def _positive(value: float, what: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise DesignError(f"{what} must be a positive number of mm, got {value!r}")
    return value


def _vec3(value: Vec3 | float, what: str) -> tuple[float, float, float]:
    if isinstance(value, int | float):
        return (float(value),) * 3
    items = tuple(float(v) for v in value)
    if len(items) != 3 or not all(math.isfinite(v) for v in items):
        raise DesignError(f"{what} must be three finite numbers (mm), got {value!r}")
    return items  # type: ignore[return-value]


class Shape:
    """A geometry node with attributes. Immutable: every method returns a new shape."""

    __slots__ = ("node",)

    def __init__(self, node: Node):
        self.node = node

    @property
    def key(self) -> str:
        """Content key of the design (changes with any number)."""
        return self.node.key

    def __repr__(self) -> str:
        return f"Shape({self.node.op}#{self.node.key[:8]})"

    def __bool__(self) -> bool:
        raise DesignError("a shape has no truth value", where=self.node.label(),
                          hint="combine shapes with |, & and - or wf.union/intersection/difference")

    def named(self, name: str) -> Shape:
        """The same shape with a name used in messages and ``wfab explain``."""
        n = self.node
        return Shape(Node(n.op, n.static, n.params, n.children, name=name, site=n.site))

    # -- transforms -----------------------------------------------------------------------------------
    def translate(self, offset: Vec3) -> Shape:
        """Move by ``offset`` mm."""
        return Shape(Node("translate", (), _vec3(offset, "translate offset"), (self.node,)))

    def rotate(self, angle_deg: float, axis: Vec3 = (0.0, 0.0, 1.0)) -> Shape:
        """Rotate by ``angle_deg`` degrees about ``axis`` through the origin (right-hand rule)."""
        return self._orthogonal(rotation_matrix(angle_deg, axis))

    def rotate_euler(self, x_deg: float = 0.0, y_deg: float = 0.0, z_deg: float = 0.0) -> Shape:
        """Rotate about x, then y, then z (extrinsic XYZ Euler angles, degrees)."""
        matrix = (rotation_matrix(z_deg, (0, 0, 1)) @ rotation_matrix(y_deg, (0, 1, 0))
                  @ rotation_matrix(x_deg, (1, 0, 0)))
        return self._orthogonal(matrix)

    def mirror(self, normal: Vec3 = (1.0, 0.0, 0.0)) -> Shape:
        """Reflect through the plane through the origin with the given normal."""
        n = np.asarray(_vec3(normal, "mirror normal"))
        if not np.any(n):
            raise DesignError("mirror normal must not be zero")
        n = n / np.linalg.norm(n)
        return self._orthogonal(np.eye(3) - 2.0 * np.outer(n, n))

    def scale(self, factor: float) -> Shape:
        """Uniform scale about the origin (``phi_T(p) = s * phi(p / s)``)."""
        return Shape(Node("scale", (), (_positive(factor, "scale factor"),), (self.node,)))

    def _orthogonal(self, matrix: np.ndarray) -> Shape:
        return Shape(Node("orthogonal", (), tuple(np.asarray(matrix, dtype=float).ravel()), (self.node,)))

    # -- modifiers ------------------------------------------------------------------------------------
    def offset(self, distance: float) -> Shape:
        """Grow (positive) or shrink (negative) the surface by ``distance`` mm."""
        return Shape(Node("offset", (), (float(distance),), (self.node,)))

    def shell(self, thickness: float) -> Shape:
        """A wall of ``thickness`` mm centred on the surface."""
        return Shape(Node("shell", (), (_positive(thickness, "shell thickness"),), (self.node,)))

    def with_attribute(self, name: str, value, type: str | None = None) -> Shape:
        """Attach a field for attribute ``name`` over this shape's domain (overrides children's)."""
        return Shape(attach_attribute(self, name, value, type))

    # -- booleans -------------------------------------------------------------------------------------
    def __or__(self, other: Shape) -> Shape:
        return union(self, other)

    def __and__(self, other: Shape) -> Shape:
        return intersection(self, other)

    def __sub__(self, other: Shape) -> Shape:
        return difference(self, other)

    def bounds(self):
        """Exact axis-aligned bounds ``(lo, hi)`` in mm, or None when unbounded."""
        return shape_bounds(self.node)


def rotation_matrix(angle_deg: float, axis: Vec3) -> np.ndarray:
    """Rotation matrix for ``angle_deg`` about ``axis`` (Rodrigues)."""
    a = np.asarray(_vec3(axis, "rotation axis"))
    if not np.any(a):
        raise DesignError("rotation axis must not be zero")
    a = a / np.linalg.norm(a)
    theta = math.radians(float(angle_deg))
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(theta) * k + (1 - math.cos(theta)) * (k @ k)


# -- primitives ---------------------------------------------------------------------------------------
def sphere(radius: float) -> Shape:
    """Sphere of ``radius`` mm."""
    return Shape(Node("sphere", (), (_positive(radius, "sphere radius"),)))


def box(size: Vec3 | float) -> Shape:
    """Box of full edge lengths ``size`` = (x, y, z) mm."""
    sx, sy, sz = _vec3(size, "box size")
    return Shape(Node("box", (), tuple(_positive(v, "box size") for v in (sx, sy, sz))))


def rounded_box(size: Vec3 | float, radius: float) -> Shape:
    """Box of full size ``size`` mm with edges rounded by ``radius`` mm."""
    dims = tuple(_positive(v, "box size") for v in _vec3(size, "box size"))
    r = float(radius)
    if not 0 <= r <= min(dims) / 2:
        raise DesignError(f"rounded_box radius {r} must lie in [0, {min(dims) / 2}] mm")
    return Shape(Node("rounded_box", (), dims + (r,)))


def cylinder(radius: float, height: float) -> Shape:
    """Cylinder along z of ``radius`` and ``height`` mm."""
    return Shape(Node("cylinder", (), (_positive(radius, "cylinder radius"), _positive(height, "cylinder height"))))


def cone(radius: float, height: float, top_radius: float = 0.0) -> Shape:
    """Capped cone along z: ``radius`` at z = -h/2, ``top_radius`` at z = +h/2."""
    if top_radius < 0:
        raise DesignError(f"cone top_radius must be >= 0, got {top_radius}")
    return Shape(Node("cone", (), (_positive(radius, "cone radius"), float(top_radius),
                                   _positive(height, "cone height"))))


def capsule(radius: float, length: float | None = None, a: Vec3 | None = None, b: Vec3 | None = None) -> Shape:
    """Capsule of ``radius`` around segment a–b (default: along z, ``length`` between cap centres)."""
    if a is None or b is None:
        half = _positive(length, "capsule length") / 2 if length else 0.0  # no length: a sphere
        a, b = (0.0, 0.0, -half), (0.0, 0.0, half)
    return Shape(Node("capsule", (), _vec3(a, "capsule a") + _vec3(b, "capsule b")
                      + (_positive(radius, "capsule radius"),)))


def torus(major_radius: float, minor_radius: float) -> Shape:
    """Torus in the xy plane: ring radius ``major_radius``, tube radius ``minor_radius`` (mm)."""
    return Shape(Node("torus", (), (_positive(major_radius, "torus major radius"),
                                    _positive(minor_radius, "torus minor radius"))))


def ellipsoid(radii: Vec3) -> Shape:
    """Ellipsoid with semi-axes ``radii`` mm (distance is the standard bound, exact on the surface)."""
    return Shape(Node("ellipsoid", (), tuple(_positive(v, "ellipsoid radius") for v in _vec3(radii, "radii"))))


def plane(normal: Vec3 = (0.0, 0.0, 1.0), offset: float = 0.0) -> Shape:
    """Half-space ``dot(p, n) <= offset`` (unbounded); n is normalised."""
    n = np.asarray(_vec3(normal, "plane normal"))
    if not np.any(n):
        raise DesignError("plane normal must not be zero")
    n = n / np.linalg.norm(n)
    return Shape(Node("plane", (), tuple(n) + (float(offset),)))


def _tpms(op: str, cell_size: float, wall_thickness: float) -> Shape:
    return Shape(Node(op, (), (_positive(cell_size, f"{op} cell size"),
                               _positive(wall_thickness, f"{op} wall thickness"))))


def gyroid(cell_size: float, wall_thickness: float) -> Shape:
    """Gyroid sheet lattice (unbounded; intersect with a body). Distance is first-order (f/|grad f|)."""
    return _tpms("gyroid", cell_size, wall_thickness)


def schwarz_p(cell_size: float, wall_thickness: float) -> Shape:
    """Schwarz-P sheet lattice (unbounded; intersect with a body)."""
    return _tpms("schwarz_p", cell_size, wall_thickness)


def diamond(cell_size: float, wall_thickness: float) -> Shape:
    """Schwarz-D (diamond) sheet lattice (unbounded; intersect with a body)."""
    return _tpms("diamond", cell_size, wall_thickness)


# -- booleans -----------------------------------------------------------------------------------------
def _flatten(shapes: Sequence) -> list[Shape]:
    flat: list[Shape] = []
    for s in shapes:
        if isinstance(s, list | tuple):
            flat.extend(_flatten(s))
        elif isinstance(s, Shape):
            flat.append(s)
        else:
            raise DesignError(f"expected a shape, got {type(s).__name__} {s!r}",
                              hint="booleans combine wf shapes (wf.box, wf.sphere, ...)")
    return flat


def _boolean(op: str, shapes: Sequence, k: float, resolvers: Mapping[str, ResolverSpec] | None) -> Shape:
    from wfab.design.conflict_rules import conflict_rule_table

    children = _flatten(shapes)
    minimum = 1 if op == "union" else 2
    if len(children) < minimum or (op == "difference" and len(children) < 2):
        raise DesignError(f"{op} needs at least {max(minimum, 2 if op == 'difference' else 1)} shapes,"
                          f" got {len(children)}")
    if not (math.isfinite(k) and k >= 0):
        raise DesignError(f"{op} blend radius k must be >= 0 mm, got {k}")
    table, custom_nodes = conflict_rule_table(resolvers or {})
    static = (len(children), bool(k > 0), table)
    nodes = tuple(c.node for c in children) + tuple(custom_nodes)
    return Shape(Node(op, static, (float(k),), nodes))


def union(*shapes: Shape, k: float = 0.0, resolvers: Mapping[str, ResolverSpec] | None = None) -> Shape:
    """Union of shapes (N-ary). ``k`` > 0 blends smoothly; ``resolvers`` settle attribute conflicts."""
    return _boolean("union", shapes, k, resolvers)


def intersection(*shapes: Shape, k: float = 0.0, resolvers: Mapping[str, ResolverSpec] | None = None) -> Shape:
    """Intersection of shapes (N-ary), smooth with ``k`` > 0."""
    return _boolean("intersection", shapes, k, resolvers)


def difference(base: Shape, *cutters: Shape, k: float = 0.0) -> Shape:
    """``base`` minus every cutter; attributes come from ``base`` only."""
    return _boolean("difference", (base, *cutters), k, None)


def root_node(design) -> Node:
    """The geometry node of a design given as a :class:`Shape` or a :class:`Node`."""
    if isinstance(design, Shape):
        return design.node
    if isinstance(design, Node):
        return design
    raise DesignError(f"expected a design (wf shape), got {type(design).__name__}",
                      hint="build one with wf.box(...), wf.sphere(...), ...")


def register_primitive(primitive: Primitive) -> Callable[..., Shape]:
    """Register a geometry primitive (:class:`wfab.design.primitives.Primitive`); returns ``make(*params) -> Shape``."""
    _register(primitive)

    def make(*params: float) -> Shape:
        return Shape(primitive_node(primitive.op, params))

    make.__name__ = primitive.op
    make.__doc__ = f"{primitive.op}({', '.join(primitive.params)}) mm: a registered geometry primitive."
    return make
