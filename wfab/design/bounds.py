"""Axis-aligned bounding boxes propagated through the design graph (mm).

Primitive boxes are exact. Transforms map the box's corners (exact for translation, scale and axis
permutations; a tight enclosing box otherwise). Unions enclose, intersections overlap, differences keep the
base. Unbounded geometry (planes, lattices) gives None until intersected with a bounded body.
"""

from __future__ import annotations

import itertools

import numpy as np

from wfab.errors import DesignError

from .extensions import geometry_bounds
from .ir import Node
from .primitives import is_primitive, primitive

Box = tuple[np.ndarray, np.ndarray] | None


def _transform(box: Box, node: Node) -> Box:
    if box is None:
        return None
    lo, hi = box
    if node.op == "translate":
        t = np.array(node.params)
        return lo + t, hi + t
    if node.op == "scale":
        return lo * node.params[0], hi * node.params[0]
    matrix = np.array(node.params).reshape(3, 3)
    corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
    mapped = corners @ matrix.T
    return mapped.min(axis=0), mapped.max(axis=0)


def _combine(op: str, boxes: list[Box], k: float) -> Box:
    if op == "difference":
        return boxes[0]
    if op == "union":
        if any(b is None for b in boxes):
            return None
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        return lo - k / 4, hi + k / 4  # a polynomial smooth union bulges by at most k/4
    bounded = [b for b in boxes if b is not None]
    if not bounded:
        return None
    lo = np.max([b[0] for b in bounded], axis=0)
    hi = np.min([b[1] for b in bounded], axis=0)
    return lo, np.maximum(hi, lo)


def shape_bounds(node: Node) -> Box:
    """Bounding box ``(lo, hi)`` of a geometry node, or None when unbounded."""
    op = node.op
    if op in ("attribute", "translate_attrs", "sampled"):
        return shape_bounds(node.children[0]) if op != "sampled" else (
            np.array(node.params[0:3]), np.array(node.params[3:6]))
    if op in ("translate", "scale", "orthogonal"):
        return _transform(shape_bounds(node.children[0]), node)
    if op in ("union", "intersection", "difference"):
        count = node.static[0]
        return _combine(op, [shape_bounds(c) for c in node.children[:count]], node.params[0])
    if op in ("offset", "shell"):
        inner = shape_bounds(node.children[0])
        grow = node.params[0] if op == "offset" else node.params[0] / 2
        return None if inner is None else (inner[0] - grow, inner[1] + grow)
    if is_primitive(op):
        return primitive(op).box(node.params)
    extension = geometry_bounds().get(op)
    if extension is not None:
        return extension(node, shape_bounds)
    raise DesignError(f"no bounds known for op {op!r}", where=node.label(),
                      hint="register geometry ops with their bounds (wfab.design.primitives.register_primitive)")
