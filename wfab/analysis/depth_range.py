"""How deep a field of ``wf.D`` keeps depending on the depth: interval analysis of field expressions.

A graded attribute such as ``clamp(45 - 8 D, 45, 85)`` stops changing 5 mm below the surface. Where the
body's distance is expensive (meshes), the distance need then be exact only that deep: beyond it any
value as deep gives the same attribute. :func:`saturation_depth` finds the smallest such depth ``B`` by
bisection on a sound test: with ``D`` in ``(-inf, -B]`` and ``X, Y, Z`` in the body's box, every
component of the expression must be independent of ``D``. Each subexpression is abstracted as an
interval plus a flag "may depend on D"; a component whose interval is a single point is independent
whatever it reads, and ``min``/``max``/comparisons/``where`` whose outcome the intervals decide take the
deciding operand's flag. Operations the analysis does not know are treated as depending on ``D`` with
an unbounded range, so the answer can only be too cautious (None: depends on D at every depth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wfab.design.ir import Node

INF = math.inf
BISECTIONS = 48
RELATIVE_MARGIN = 1.0e-3  # the depth returned is widened by this fraction (float32 evaluation in kernels)


@dataclass(frozen=True)
class Span:
    """A value's possible range and whether it may still vary with ``D``."""

    lo: float
    hi: float
    depends: bool

    @property
    def fixed(self) -> bool:
        """The value is the same for every ``D`` in the range analysed (a point, or independent of D)."""
        return not self.depends or self.lo == self.hi


UNKNOWN = Span(-INF, INF, True)
ANY = Span(-INF, INF, False)


def saturation_depth(field: Node, box: tuple | None, limit: float) -> float | None:
    """The smallest depth (mm, in the field's units of ``D``) beyond which ``field`` no longer depends on
    ``D``, widened by :data:`RELATIVE_MARGIN`; None when it still depends on it at ``limit`` mm.

    Args:
        field: The expression attached to a body (``distance`` nodes read the body's signed distance).
        box: ``(lo, hi)`` of the body in the field's frame (bounds ``X, Y, Z``), or None (unbounded).
        limit: The deepest depth worth considering (e.g. half the body's smallest extent).
    """
    if not _fixed_at(field, box, limit):
        return None
    if _fixed_at(field, box, 0.0):
        return 0.0
    shallow, deep = 0.0, float(limit)
    for _ in range(BISECTIONS):
        middle = 0.5 * (shallow + deep)
        if _fixed_at(field, box, middle):
            deep = middle
        else:
            shallow = middle
    return min(deep * (1.0 + RELATIVE_MARGIN) + 1.0e-6, float(limit))


def _fixed_at(field: Node, box, depth: float) -> bool:
    spans = Analysis(box, depth).spans(field)
    return all(span.fixed for span in spans)


class Analysis:
    """Interval evaluation of one expression with ``D <= -depth`` (memoised per node)."""

    def __init__(self, box, depth: float):
        self.box = box
        self.depth = depth
        self._memo: dict[int, list[Span]] = {}

    def spans(self, node: Node) -> list[Span]:
        if id(node) not in self._memo:
            self._memo[id(node)] = self._spans(node)
        return self._memo[id(node)]

    def _spans(self, node: Node) -> list[Span]:
        op = node.op
        if op == "const":
            return [Span(v, v, False) for v in node.params]
        if op == "coord":
            if self.box is None:
                return [ANY]
            axis = node.static[0]
            return [Span(float(self.box[0][axis]), float(self.box[1][axis]), False)]
        if op == "distance":
            return [Span(-INF, -self.depth, True)]
        if op == "compose":
            return [self.spans(child)[0] for child in node.children]
        if op == "component":
            return [self.spans(node.children[0])[node.static[0]]]
        parts = [self.spans(child) for child in node.children]
        if op == "unary":
            return [unary_span(node.static[0], a) for a in parts[0]]
        if op == "binary":
            return [binary_span(node.static[0], a, b) for a, b in _spread(parts)]
        if op == "where":
            return [where_span(c, a, b) for c, a, b in _spread(parts)]
        width = _width(node)
        if op == "sampled" or not _reads_depth(node):
            return [ANY] * width  # data and tables of D-free inputs do not vary with D
        if all(span.fixed for part in parts for span in part):
            return [ANY] * width  # any other op of fixed inputs is fixed
        return [UNKNOWN] * width


def _width(node: Node) -> int:
    from wfab.design.fields import field_width

    return field_width(node)


def _reads_depth(node: Node) -> bool:
    return any(n.op in ("distance", "arg", "attr_ref") for n in node.walk())


def _spread(parts: list[list[Span]]):
    width = max(len(p) for p in parts)
    return zip(*[p * width if len(p) == 1 else p for p in parts], strict=True)


def _span(values, depends: bool) -> Span:
    finite = [v for v in values if not math.isnan(v)]
    if len(finite) < len(values):
        return Span(-INF, INF, depends)
    return Span(min(finite), max(finite), depends)


def _monotone(fn, a: Span, increasing: bool = True) -> Span:
    try:
        ends = [fn(a.lo), fn(a.hi)]
    except (ValueError, OverflowError, ZeroDivisionError):
        return Span(-INF, INF, a.depends)
    return _span(ends if increasing else ends[::-1], a.depends)


def unary_span(name: str, a: Span) -> Span:
    """Range of ``name(a)``."""
    if name == "neg":
        return Span(-a.hi, -a.lo, a.depends)
    if name == "abs":
        if a.lo >= 0:
            return a
        if a.hi <= 0:
            return Span(-a.hi, -a.lo, a.depends)
        return Span(0.0, max(-a.lo, a.hi), a.depends)
    if name in ("exp", "floor", "ceil", "atan", "sign"):
        fn = {"exp": _exp, "floor": math.floor, "ceil": math.ceil, "atan": math.atan,
              "sign": lambda v: float((v > 0) - (v < 0))}[name]
        return _monotone(fn, a)
    if name in ("sqrt", "log", "log10") and a.lo > 0:
        return _monotone({"sqrt": math.sqrt, "log": math.log, "log10": math.log10}[name], a)
    if name in ("sin", "cos"):
        return a if a.lo == a.hi else Span(-1.0, 1.0, a.depends)
    if name == "not":
        if a.lo > 0 or a.hi < 0:
            return Span(0.0, 0.0, False)
        return Span(1.0, 1.0, False) if a.lo == a.hi == 0 else Span(0.0, 1.0, a.depends)
    return Span(a.lo, a.hi, a.depends) if a.lo == a.hi else Span(-INF, INF, a.depends)


def _exp(value: float) -> float:
    return math.exp(value) if value < 700 else INF


def _products(a: Span, b: Span) -> list[float]:
    values = []
    for x in (a.lo, a.hi):
        for y in (b.lo, b.hi):
            values.append(0.0 if x == 0 or y == 0 else x * y)
    return values


def binary_span(name: str, a: Span, b: Span) -> Span:
    """Range of ``name(a, b)``; decided ``min``/``max``/comparisons keep only the deciding operand's flag."""
    depends = a.depends or b.depends
    if name == "add":
        return _span([a.lo + b.lo, a.hi + b.hi], depends)
    if name == "sub":
        return _span([a.lo - b.hi, a.hi - b.lo], depends)
    if name == "mul":
        if (a.lo == a.hi == 0) or (b.lo == b.hi == 0):
            return Span(0.0, 0.0, False)
        return _span(_products(a, b), depends)
    if name == "div" and (b.lo > 0 or b.hi < 0):
        inverse = Span(1.0 / b.hi if b.hi != 0 else -INF, 1.0 / b.lo if b.lo != 0 else INF, b.depends)
        return binary_span("mul", a, inverse)
    if name in ("min", "max"):
        return _min_max(name, a, b)
    if name in ("lt", "le", "gt", "ge"):
        return _compare(name, a, b)
    if name in ("and", "or"):
        return _logic(name, a, b)
    return Span(-INF, INF, depends) if not (a.fixed and b.fixed) else ANY


def _min_max(name: str, a: Span, b: Span) -> Span:
    low_first = a.hi <= b.lo  # a <= b everywhere
    high_first = b.hi <= a.lo
    if name == "min" and low_first or name == "max" and high_first:
        return a
    if name == "min" and high_first or name == "max" and low_first:
        return b
    pick = min if name == "min" else max
    return Span(pick(a.lo, b.lo), pick(a.hi, b.hi), a.depends or b.depends)


def _compare(name: str, a: Span, b: Span) -> Span:
    if name in ("gt", "ge"):
        name, a, b = {"gt": "lt", "ge": "le"}[name], b, a
    true = a.hi < b.lo if name == "lt" else a.hi <= b.lo
    false = a.lo >= b.hi if name == "lt" else a.lo > b.hi
    if true:
        return Span(1.0, 1.0, False)
    if false:
        return Span(0.0, 0.0, False)
    return Span(0.0, 1.0, a.depends or b.depends)


def _truth(a: Span) -> bool | None:
    if a.lo > 0 or a.hi < 0:
        return True
    return False if a.lo == a.hi == 0 else None


def _logic(name: str, a: Span, b: Span) -> Span:
    ta, tb = _truth(a), _truth(b)
    if name == "and" and (ta is False or tb is False) or name == "or" and (ta is True or tb is True):
        return Span(float(name == "or"), float(name == "or"), False)
    if ta is not None and tb is not None:
        value = float(ta and tb) if name == "and" else float(ta or tb)
        return Span(value, value, False)
    return Span(0.0, 1.0, a.depends or b.depends)


def where_span(condition: Span, if_true: Span, if_false: Span) -> Span:
    """Range of ``where(condition != 0, if_true, if_false)``."""
    truth = _truth(condition)
    if truth is True:
        return if_true
    if truth is False:
        return if_false
    depends = condition.depends or if_true.depends or if_false.depends
    return Span(min(if_true.lo, if_false.lo), max(if_true.hi, if_false.hi), depends)
