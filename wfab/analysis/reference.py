"""The numpy reference evaluator of the design graph (float64): the oracle for the generated kernels.

It interprets the same IR with the same semantics as ``wfab.kernels.codegen`` but shares no code with it:
primitives, transforms, booleans with the margin rule, attribute attachment, conflict resolution and
field expressions are written again here on arrays.
"""

from __future__ import annotations

import numpy as np

from wfab.design.conflict_rules import conflict_rule_for
from wfab.design.extensions import expression_references, geometry_references
from wfab.design.fields import Field, fraction_materials
from wfab.design.geometry import root_node
from wfab.design.ir import Node
from wfab.design.primitives import is_primitive, primitive
from wfab.errors import DesignError

from .requests import attribute_requests

Values = dict[str, tuple[np.ndarray, np.ndarray]]  # key -> (values (N, w), defined (N,))


def smooth_min(a, b, k):
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0, 1)
    return b + (a - b) * h - k * h * (1 - h)


UNARY = {"neg": np.negative, "abs": np.abs, "sin": np.sin, "cos": np.cos, "tan": np.tan, "asin": np.arcsin,
         "acos": np.arccos, "atan": np.arctan, "exp": np.exp, "log": np.log, "log10": np.log10,
         "sqrt": np.sqrt, "floor": np.floor, "ceil": np.ceil, "sign": np.sign,
         "not": lambda a: (a == 0).astype(float)}
BINARY = {"add": np.add, "sub": np.subtract, "mul": np.multiply, "div": np.divide, "pow": np.power,
          "min": np.minimum, "max": np.maximum, "atan2": np.arctan2,
          "mod": lambda a, b: np.fmod(a, b),
          "lt": lambda a, b: (a < b).astype(float), "le": lambda a, b: (a <= b).astype(float),
          "gt": lambda a, b: (a > b).astype(float), "ge": lambda a, b: (a >= b).astype(float),
          "and": lambda a, b: ((a != 0) & (b != 0)).astype(float),
          "or": lambda a, b: ((a != 0) | (b != 0)).astype(float)}


class Reference:
    """Evaluates a design on numpy arrays of points for a list of requests (AttrRequest-like)."""

    def __init__(self, requests):
        self.requests = {r.key: r for r in requests}
        self.geometry_refs = geometry_references()
        self.expression_refs = expression_references()

    def geometry(self, node: Node, p: np.ndarray, margin, keys) -> tuple[np.ndarray, Values]:
        op = node.op
        if is_primitive(op):
            return primitive(op).reference(p, *node.params), {}
        if op in self.geometry_refs:
            return self.geometry_refs[op](self, node, p, margin, keys)
        if op == "translate":
            return self.geometry(node.children[0], p - np.array(node.params), margin, keys)
        if op == "orthogonal":
            return self.geometry(node.children[0], p @ np.array(node.params).reshape(3, 3), margin, keys)
        if op == "scale":
            s = node.params[0]
            sdf, values = self.geometry(node.children[0], p / s, margin / s, keys)
            return s * sdf, values
        if op == "offset":
            r = node.params[0]
            sdf, values = self.geometry(node.children[0], p, margin + max(r, 0.0), keys)
            return sdf - r, values
        if op == "shell":
            t = node.params[0]
            sdf, values = self.geometry(node.children[0], p, margin + t / 2, keys)
            return np.abs(sdf) - t / 2, values
        if op == "attribute":
            return self._attribute(node, p, margin, keys)
        if op in ("union", "intersection", "difference"):
            return self._boolean(node, p, margin, keys)
        raise DesignError(f"reference: unknown geometry op {op!r}", where=node.label())

    def _attribute(self, node, p, margin, keys):
        key = f"{node.static[0]}:{node.static[1]}"
        sdf, values = self.geometry(node.children[0], p, margin, [k for k in keys if k != key])
        if key in keys:
            comps, valid = self.expression(node.children[1], p, sdf)
            values[key] = self.attach(key, node.children[1], comps, valid, sdf <= margin)
        return sdf, values

    def attach(self, key, field_node, comps, valid, inside):
        request = self.requests[key]
        vals = np.stack([np.broadcast_to(c, inside.shape).astype(float) for c in comps], axis=1)
        with np.errstate(invalid="ignore"):
            finite = np.all(np.isfinite(vals), axis=1)  # raw values: NaN/inf is undefined
        if request.type == "fractions":
            own = fraction_materials(Field(field_node))
            full = np.zeros((len(inside), len(request.materials)))
            for column, material in enumerate(request.materials):
                if material in own:
                    full[:, column] = np.maximum(vals[:, own.index(material)], 0.0)
            total = full.sum(axis=1)
            vals = full / np.maximum(total, 1e-30)[:, None]
            inside = inside & (total > 0)
        with np.errstate(invalid="ignore"):
            defined = inside & finite & valid
        return vals, defined

    def _boolean(self, node, p, margin, keys):
        count, smooth, table = node.static
        k = node.params[0]
        child_margin = margin + k if smooth else margin
        results = [self.geometry(c, p, child_margin, keys if (node.op != "difference" or i == 0) else [])
                   for i, c in enumerate(node.children[:count])]
        sdf = results[0][0]
        for other, _ in results[1:]:
            if node.op == "union":
                sdf = smooth_min(sdf, other, k) if smooth else np.minimum(sdf, other)
            else:
                other = other if node.op == "intersection" else -other
                sdf = -smooth_min(-sdf, -other, k) if smooth else np.maximum(sdf, other)
        values = {}
        for key in keys:
            sources = results[:1] if node.op == "difference" else results
            candidates = [r[1][key] for r in sources if key in r[1]]
            if not candidates:
                continue
            name, type_ = key.split(":")
            kind, custom = conflict_rule_for(table, name, type_)
            vals, defined = self.resolve(key, kind, node.children[count + custom] if kind == "custom" else None,
                                         candidates)
            values[key] = (vals, defined & (sdf <= margin)) if node.op != "union" else (vals, defined)
        return sdf, values

    def resolve(self, key, kind, custom_node, candidates):
        if len(candidates) == 1:
            return candidates[0]
        fractions = self.requests[key].type == "fractions"
        if kind == "priority":
            vals, defined = candidates[-1][0].copy(), candidates[-1][1].copy()
            for v, d in reversed(candidates[:-1]):
                vals[d] = v[d]
                defined |= d
            return vals, defined
        if kind == "mean":
            count = sum(d.astype(float) for _, d in candidates)
            total = sum(np.where(d[:, None], v, 0.0) for v, d in candidates)
            vals, defined = total / np.maximum(count, 1.0)[:, None], count > 0
        else:
            vals, defined = candidates[0][0].copy(), candidates[0][1].copy()
            for v, d in candidates[1:]:
                combined = self._combine(kind, custom_node, vals, v, fractions)
                both = defined & d
                vals = np.where(both[:, None], combined, np.where(d[:, None], v, vals))
                defined = defined | d
        if fractions:
            vals = np.maximum(vals, 0.0)
            vals = vals / np.maximum(vals.sum(axis=1), 1e-30)[:, None]
        return vals, defined

    def _combine(self, kind, custom_node, a, b, fractions):
        if kind == "min":
            return np.minimum(a, b)
        if kind == "max":
            return np.maximum(a, b)
        if kind == "sum":
            return a + b
        if fractions:
            return np.stack([self.expression(custom_node, None, None, ([a[:, i]], [b[:, i]]))[0][0]
                             for i in range(a.shape[1])], axis=1)
        comps, _ = self.expression(custom_node, None, None, ([a[:, i] for i in range(a.shape[1])],
                                                             [b[:, i] for i in range(b.shape[1])]))
        return np.stack([np.broadcast_to(c, a.shape[:1]) for c in comps], axis=1)

    def expression(self, node: Node, p, d, args=()):
        """Evaluate an expression; returns (list of component arrays, valid bool array or True)."""
        op = node.op
        if op == "const":
            return [np.float64(node.params[0])], True
        if op == "coord":
            return [p[:, node.static[0]]], True
        if op == "distance":
            return [d], True
        if op == "arg":
            return list(args[node.static[0]]), True
        if op in self.expression_refs:
            return self.expression_refs[op](self, node, p, d, args)
        parts = [self.expression(c, p, d, args) for c in node.children]
        valid = True
        for _, v in parts:
            valid = valid & v
        if op == "compose":
            return [c[0] for c, _ in parts], valid
        if op == "component":
            return [parts[0][0][node.static[0]]], valid
        width = max(len(c) for c, _ in parts)
        spread = [c * width if len(c) == 1 else c for c, _ in parts]
        with np.errstate(all="ignore"):
            if op == "unary":
                return [UNARY[node.static[0]](a) for a in spread[0]], valid
            if op == "binary":
                return [BINARY[node.static[0]](a, b) for a, b in zip(*spread, strict=True)], valid
            if op == "where":
                cond = spread[0][0] != 0
                return [np.where(cond, a, b) for a, b in zip(spread[1], spread[2], strict=True)], valid
        raise DesignError(f"reference: unknown expression op {op!r}", where=node.label())


def evaluate(design, points, attributes=None):
    """Reference evaluation: (sdf (N,), {name: values}, {name: defined}) in float64."""
    requests = attribute_requests(design, attributes)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    sdf, values = Reference(requests).geometry(root_node(design), p, 0.0, [r.key for r in requests])
    out_values, out_defined = {}, {}
    for r in requests:
        vals, defined = values.get(r.key, (np.zeros((len(p), r.width)), np.zeros(len(p), bool)))
        out_values[r.name] = vals[:, 0] if r.type == "scalar" else vals
        out_defined[r.name] = np.asarray(defined, bool) & np.ones(len(p), bool)
    return sdf, out_values, out_defined


def nodes_containing(root: Node, point) -> list[Node]:
    """Primitive (leaf) nodes whose solid contains ``point``, innermost first (for error messages)."""
    found: list[Node] = []
    ref = Reference([])

    def visit(node: Node, p: np.ndarray) -> None:
        if is_primitive(node.op) or not node.children:
            if ref.geometry(node, p, 0.0, [])[0][0] <= 0:
                found.append(node)
            return
        if node.op == "translate":
            p = p - np.array(node.params)
        elif node.op == "orthogonal":
            p = p @ np.array(node.params).reshape(3, 3)
        elif node.op == "scale":
            p = p / node.params[0]
        count = node.static[0] if node.op in ("union", "intersection", "difference") else 1
        for child in node.children[:count]:
            visit(child, p)

    visit(root, np.asarray(point, dtype=np.float64).reshape(1, 3))
    return found
