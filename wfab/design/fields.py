"""Field expressions: typed, traceable evaluators over x, y, z (mm) and d (the carrying node's distance).

A :class:`Field` wraps an expression :class:`~wfab.design.ir.Node`. Fields are built with Python operators
(``(X + 10) / 20``), with the functions below, or traced from a decorated Python function
(:func:`field`). There is no string DSL. Every number becomes a kernel input.

Value kinds: ``scalar`` (width 1), ``vec`` (width 2..4, e.g. vec3 and RGBA) and ``fractions`` (a vector
over named materials, non-negative and normalised to sum 1 where the attribute is attached).
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable, Sequence

from wfab.errors import AttributeTypeError, DesignError

from .ir import Node

UNARY_FUNCS = ("neg", "abs", "sin", "cos", "tan", "asin", "acos", "atan", "exp", "log", "log10", "sqrt",
               "floor", "ceil", "sign", "not")
BINARY_FUNCS = ("add", "sub", "mul", "div", "pow", "min", "max", "atan2", "mod", "lt", "le", "gt", "ge",
                "and", "or")


class Field:
    """A typed field expression. Immutable; operators build new fields."""

    __slots__ = ("node",)

    def __init__(self, node: Node):
        self.node = node

    # -- typing ---------------------------------------------------------------------------------------
    @property
    def kind(self) -> str:
        """``scalar``, ``vec`` or ``fractions``."""
        return field_kind(self.node)

    @property
    def width(self) -> int:
        """Number of float components."""
        return field_width(self.node)

    @property
    def materials(self) -> tuple[str, ...]:
        """Material names of a fractions field (empty otherwise)."""
        return tuple(self.node.static[1]) if self.kind == "fractions" else ()

    def __getitem__(self, index: int) -> Field:
        if not 0 <= index < self.width:
            raise AttributeTypeError(f"component {index} out of range for a width-{self.width} field",
                                     where=self.node.label())
        return Field(Node("component", (index,), (), (self.node,)))

    def __bool__(self) -> bool:
        raise DesignError("a field has no truth value while the design is being built",
                          where=self.node.label(),
                          hint="use wf.where(cond, a, b) instead of if/else, and wf.min/wf.max for comparisons")

    def __repr__(self) -> str:
        return f"Field({self.kind}[{self.width}], {self.node.op}#{self.node.key[:6]})"

    # -- arithmetic -----------------------------------------------------------------------------------
    def __add__(self, other): return binary("add", self, other)
    def __radd__(self, other): return binary("add", other, self)
    def __sub__(self, other): return binary("sub", self, other)
    def __rsub__(self, other): return binary("sub", other, self)
    def __mul__(self, other): return binary("mul", self, other)
    def __rmul__(self, other): return binary("mul", other, self)
    def __truediv__(self, other): return binary("div", self, other)
    def __rtruediv__(self, other): return binary("div", other, self)
    def __pow__(self, other): return binary("pow", self, other)
    def __rpow__(self, other): return binary("pow", other, self)
    def __mod__(self, other): return binary("mod", self, other)
    def __neg__(self): return unary("neg", self)
    def __abs__(self): return unary("abs", self)
    def __lt__(self, other): return binary("lt", self, other)
    def __le__(self, other): return binary("le", self, other)
    def __gt__(self, other): return binary("gt", self, other)
    def __ge__(self, other): return binary("ge", self, other)
    def __and__(self, other): return binary("and", self, other)
    def __or__(self, other): return binary("or", self, other)
    def __invert__(self): return unary("not", self)


FieldLike = Field | float | int | Sequence


def as_field(value: FieldLike) -> Field:
    """Turn a number, a sequence of numbers/fields or a field into a :class:`Field`."""
    if isinstance(value, Field):
        return value
    if isinstance(value, bool):
        return constant(float(value))
    if isinstance(value, int | float):
        if not math.isfinite(value):
            raise DesignError(f"field constant {value!r} is not finite", hint="use a finite number")
        return constant(value)
    if isinstance(value, Sequence) and not isinstance(value, str):
        return vector(*value)
    raise AttributeTypeError(f"cannot use {type(value).__name__} {value!r} as a field",
                             hint="use numbers, wf.X/wf.Y/wf.Z/wf.D expressions or wf.vec3/wf.vec4")


def constant(value: float) -> Field:
    """A scalar constant (a kernel input)."""
    return Field(Node("const", (), (float(value),)))


def vector(*components: FieldLike) -> Field:
    """A vector field from scalar components (width 2 to 4)."""
    fields = [as_field(c) for c in components]
    if not 2 <= len(fields) <= 4 or any(f.width != 1 for f in fields):
        raise AttributeTypeError(f"a vector takes 2 to 4 scalar components, got {len(fields)}",
                                 hint="for more components use wf.fractions(name=value, ...)")
    return Field(Node("compose", ("vec",), (), tuple(f.node for f in fields)))


def vec3(x: FieldLike, y: FieldLike, z: FieldLike) -> Field:
    """A 3-vector field."""
    return vector(x, y, z)


def vec4(r: FieldLike, g: FieldLike, b: FieldLike, a: FieldLike) -> Field:
    """A 4-vector field (RGBA: straight alpha, components 0..1)."""
    return vector(r, g, b, a)


def fractions(**amounts: FieldLike) -> Field:
    """A material-fraction field over named materials: ``wf.fractions(vero=0.2, agilus30=0.8)``.

    Names are case-insensitive and stored lower-case in sorted order. Where the attribute is attached,
    components are clamped to be non-negative and divided by their sum, so they sum to one.
    """
    if not amounts:
        raise AttributeTypeError("wf.fractions() needs at least one material", hint="wf.fractions(vero=1.0)")
    lowered: dict[str, Field] = {}
    for name, amount in amounts.items():
        key = name.lower()
        if key in lowered:
            raise DesignError(f"material {name!r} given twice in wf.fractions()")
        part = as_field(amount)
        if part.width != 1:
            raise AttributeTypeError(f"fraction of {name!r} must be a scalar field", hint="e.g. vero=wf.X/100")
        if part.node.op == "const" and part.node.params[0] < 0:
            raise DesignError(f"fraction of {name!r} is negative ({part.node.params[0]})",
                              hint="fractions are non-negative")
        lowered[key] = part
    names = tuple(sorted(lowered))
    return Field(Node("compose", ("fractions", names), (), tuple(lowered[n].node for n in names)))


def field_width(node: Node) -> int:
    """Width (float components) of an expression node."""
    op = node.op
    if op == "compose":
        return len(node.children)
    if op in ("const", "coord", "distance", "component", "lookup1d"):
        return 1
    if op in ("unary", "binary", "where"):
        return max(field_width(c) for c in node.children)
    if op in ("arg", "attr_ref", "sampled", "lookup2d", "lookupnd"):
        return int(node.static[1])
    raise DesignError(f"{op!r} is not a field expression", where=node.label())


def field_kind(node: Node) -> str:
    """Kind of an expression node: ``scalar``, ``vec`` or ``fractions``."""
    if node.op == "compose":
        return "fractions" if node.static[0] == "fractions" else "vec"
    if node.op in ("binary", "unary", "where"):
        kinds = {field_kind(c) for c in node.children}
        return "fractions" if "fractions" in kinds else ("vec" if "vec" in kinds else "scalar")
    if node.op in ("arg", "attr_ref", "sampled", "lookup2d", "lookupnd"):
        return node.static[2]
    return "scalar"


def _fraction_materials(node: Node) -> tuple[str, ...] | None:
    if node.op == "compose" and node.static[0] == "fractions":
        return tuple(node.static[1])
    if node.op in ("arg", "attr_ref") and node.static[2] == "fractions":
        return tuple(node.static[3])
    for child in node.children:
        found = _fraction_materials(child)
        if found is not None:
            return found
    return None


def fraction_materials(field_: Field) -> tuple[str, ...]:
    """Material names of a fractions expression (from its first fractions constructor)."""
    return _fraction_materials(field_.node) or ()


def _check_widths(op: str, fields: Sequence[Field]) -> None:
    widths = {f.width for f in fields} - {1}
    if len(widths) > 1:
        raise AttributeTypeError(f"{op}: cannot combine fields of widths {sorted(widths)}",
                                 where=fields[0].node.label(),
                                 hint="scalars broadcast; vectors must have the same width")
    fraction_sets = {fraction_materials(f) for f in fields if f.kind == "fractions"}
    if len(fraction_sets) > 1:
        raise AttributeTypeError(f"{op}: fractions over different materials {sorted(fraction_sets)}",
                                 hint="build both with the same material names")


def unary(name: str, value: FieldLike) -> Field:
    """Apply a unary function (one of :data:`UNARY_FUNCS`) componentwise."""
    if name not in UNARY_FUNCS:
        raise DesignError(f"unknown function {name!r}", hint=f"known: {', '.join(UNARY_FUNCS)}")
    return Field(Node("unary", (name,), (), (as_field(value).node,)))


def binary(name: str, a: FieldLike, b: FieldLike) -> Field:
    """Apply a binary function (one of :data:`BINARY_FUNCS`) componentwise, broadcasting scalars."""
    if name not in BINARY_FUNCS:
        raise DesignError(f"unknown function {name!r}", hint=f"known: {', '.join(BINARY_FUNCS)}")
    fa, fb = as_field(a), as_field(b)
    _check_widths(name, (fa, fb))
    return Field(Node("binary", (name,), (), (fa.node, fb.node)))


def where(condition: FieldLike, if_true: FieldLike, if_false: FieldLike) -> Field:
    """``if_true`` where ``condition`` is non-zero, else ``if_false`` (componentwise)."""
    cond, a, b = as_field(condition), as_field(if_true), as_field(if_false)
    if cond.width != 1:
        raise AttributeTypeError("where(): the condition must be a scalar field")
    _check_widths("where", (a, b))
    return Field(Node("where", (), (), (cond.node, a.node, b.node)))


# Coordinates and the carrying node's signed distance.
X = Field(Node("coord", (0,), (), (), site="wfab"))
Y = Field(Node("coord", (1,), (), (), site="wfab"))
Z = Field(Node("coord", (2,), (), (), site="wfab"))
D = Field(Node("distance", (), (), (), site="wfab"))


def field(function: Callable | None = None):
    """Decorator: trace a Python function of ``(x, y, z[, d])`` into a field.

    Example:
        >>> @wf.field
        ... def ripple(x, y, z, d):
        ...     return 70 + 10 * wf.sin(x / 5)
    """
    def trace(fn: Callable) -> Field:
        arity = len(inspect.signature(fn).parameters)
        if arity not in (3, 4):
            raise DesignError(f"@wf.field function {fn.__name__} must take (x, y, z) or (x, y, z, d)")
        result = fn(X, Y, Z, D) if arity == 4 else fn(X, Y, Z)
        return as_field(result)
    return trace(function) if function is not None else trace


def trace_function(fn: Callable, arg_kinds: Sequence[tuple[int, str, tuple[str, ...]]]) -> Field:
    """Trace ``fn`` over symbolic arguments of the given (width, kind, materials) into a field."""
    args = [Field(Node("arg", (i, w, k, tuple(m)), (), (), site="wfab")) for i, (w, k, m) in enumerate(arg_kinds)]
    try:
        return as_field(fn(*args))
    except DesignError:
        raise
    except Exception as exc:  # the user's function failed on symbolic values
        raise DesignError(f"could not trace {getattr(fn, '__name__', fn)!r}: {exc}",
                          hint="use wf.* math functions on the arguments, no Python control flow") from exc


# -- math functions (componentwise, broadcasting) ------------------------------------------------------
def _unary_fn(name: str) -> Callable[[FieldLike], Field]:
    @functools.wraps(unary)
    def apply(value: FieldLike) -> Field:
        return unary(name, value)
    apply.__name__ = name
    apply.__doc__ = f"Componentwise {name}."
    return apply


abs_ = _unary_fn("abs")
sin, cos, tan = _unary_fn("sin"), _unary_fn("cos"), _unary_fn("tan")
asin, acos, atan = _unary_fn("asin"), _unary_fn("acos"), _unary_fn("atan")
exp, log, log10, sqrt = _unary_fn("exp"), _unary_fn("log"), _unary_fn("log10"), _unary_fn("sqrt")
floor, ceil, sign = _unary_fn("floor"), _unary_fn("ceil"), _unary_fn("sign")


def min_(a: FieldLike, b: FieldLike, *more: FieldLike) -> Field:
    """Componentwise minimum of two or more fields."""
    result = binary("min", a, b)
    for extra in more:
        result = binary("min", result, extra)
    return result


def max_(a: FieldLike, b: FieldLike, *more: FieldLike) -> Field:
    """Componentwise maximum of two or more fields."""
    result = binary("max", a, b)
    for extra in more:
        result = binary("max", result, extra)
    return result


def pow_(base: FieldLike, exponent: FieldLike) -> Field:
    """``base ** exponent`` componentwise."""
    return binary("pow", base, exponent)


def atan2(y: FieldLike, x: FieldLike) -> Field:
    """Four-quadrant arctangent (radians)."""
    return binary("atan2", y, x)


def clamp(value: FieldLike, low: FieldLike, high: FieldLike) -> Field:
    """``value`` limited to ``[low, high]``."""
    return min_(max_(value, low), high)


def lerp(a: FieldLike, b: FieldLike, t: FieldLike) -> Field:
    """Linear interpolation ``a + (b - a) * t`` (t is not clamped)."""
    fa, fb = as_field(a), as_field(b)
    return fa + (fb - fa) * as_field(t)


def smoothstep(edge0: FieldLike, edge1: FieldLike, value: FieldLike) -> Field:
    """Hermite step from 0 at ``edge0`` to 1 at ``edge1``."""
    t = clamp((as_field(value) - edge0) / (as_field(edge1) - edge0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def fract(value: FieldLike) -> Field:
    """Fractional part ``x - floor(x)``."""
    v = as_field(value)
    return v - floor(v)


def length(value: FieldLike) -> Field:
    """Euclidean length of a vector field."""
    v = as_field(value)
    total = v[0] * v[0]
    for i in range(1, v.width):
        total = total + v[i] * v[i]
    return sqrt(total)
