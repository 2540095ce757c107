"""Lowering: design graph + requested attributes -> straight-line kernel IR (Warp statements).

The lowered program is a list of SSA assignments over the query point ``p`` and the parameter array
``params``; every number in the design is a ``params[i]`` load, so editing a value never changes the code.
Vector attributes are scalarised (one float variable per component); every attribute carries a ``bool``
defined flag. See ``wfab.analysis.reference`` for the numpy twin of these semantics.

Domain rule: an attribute attached at node N is defined where ``phi_N <= margin``. The margin is 0 at the
root and grows by the blend radius under smooth booleans and by the offset/shell amount under those ops,
so blended material keeps the attributes of the parts it joins.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field
from types import ModuleType

from wfab.analysis.requests import AttrRequest
from wfab.design.conflict_rules import conflict_rule_for
from wfab.design.ir import Node
from wfab.design.primitives import is_primitive, primitive
from wfab.errors import DesignError

UNARY_WARP = {"neg": "(-{0})", "abs": "wp.abs({0})", "sin": "wp.sin({0})", "cos": "wp.cos({0})",
              "tan": "wp.tan({0})", "asin": "wp.asin({0})", "acos": "wp.acos({0})", "atan": "wp.atan({0})",
              "exp": "wp.exp({0})", "log": "wp.log({0})", "log10": "wp.log10({0})", "sqrt": "wp.sqrt({0})",
              "floor": "wp.floor({0})", "ceil": "wp.ceil({0})", "sign": "wp.sign({0})",
              "not": "flag({0} == 0.0)"}
BINARY_WARP = {"add": "({0} + {1})", "sub": "({0} - {1})", "mul": "({0} * {1})", "div": "({0} / {1})",
               "pow": "wp.pow({0}, {1})", "min": "wp.min({0}, {1})", "max": "wp.max({0}, {1})",
               "atan2": "wp.atan2({0}, {1})", "mod": "wp.mod({0}, {1})",
               "lt": "flag({0} < {1})", "le": "flag({0} <= {1})", "gt": "flag({0} > {1})",
               "ge": "flag({0} >= {1})", "and": "flag({0} != 0.0 and {1} != 0.0)",
               "or": "flag({0} != 0.0 or {1} != 0.0)"}
@dataclass
class Value:
    """A lowered attribute value: component variables and a bool defined flag."""

    comps: list[str]
    defined: str


@dataclass
class Program:
    """Lowered straight-line code for one design and attribute request."""

    lines: list[str]
    sdf: str
    outputs: dict[str, Value]
    params: list[float]
    requests: list[AttrRequest]
    extra_args: list[tuple[str, str]] = field(default_factory=list)
    input_providers: list = field(default_factory=list)
    imports: list[str] = field(default_factory=list)
    slab_providers: list = field(default_factory=list)
    slab_args: list[tuple[str, str]] = field(default_factory=list)


class Lowering:
    """Walks the design graph and emits SSA statements (one instance per program)."""

    def __init__(self, requests: list[AttrRequest], grid_mode: bool = False, sign_only: bool = False):
        self.requests = {r.key: r for r in requests}
        self.grid_mode = grid_mode
        # the consumer needs only the sign of the distance (inside/outside) and no field depends on it:
        # sampled geometry may then skip distance queries (e.g. meshes: column rays alone)
        self.sign_only = sign_only
        # world -> local of the node being lowered as (offset, scale): local = (world - offset) / scale,
        # None below a rotation or mirror (used by per-slab precomputations such as mesh column rays)
        self.frame: tuple[tuple[float, float, float], float] | None = ((0.0, 0.0, 0.0), 1.0)
        # how deep inside (mm, local units) the node being lowered needs true distances beyond the domain margin:
        # an inset (negative offset) moves the surface into the body, so band-limited distances (meshes) must
        # reach that far to keep the sign right
        self.reach = "0.0"
        self.slab_providers: list = []
        self.slab_args: list[tuple[str, str]] = []
        self.lines: list[str] = []
        self.params: list[float] = []
        self.extra_args: list[tuple[str, str]] = []
        self.input_providers: list = []
        self.imports: list[str] = []
        self._input_names: dict[str, str] = {}
        self._count = 0
        self._expr_memo: dict[tuple, tuple[list[str], str | None]] = {}
        self._provides: dict[tuple[int, str], bool] = {}
        from wfab.design.extensions import expression_lowerers, geometry_lowerers

        self.geometry_lowerers = geometry_lowerers()
        self.expression_lowerers = expression_lowerers()

    # -- helpers --------------------------------------------------------------------------------------
    def emit(self, expression: str, prefix: str = "v") -> str:
        self._count += 1
        name = f"{prefix}{self._count}"
        self.lines.append(f"{name} = {expression}")
        return name

    def load_params(self, node: Node) -> list[str]:
        names = []
        for value in node.params:
            names.append(self.emit(f"params[{len(self.params)}]", "c"))
            self.params.append(value)
        return names

    def add_input(self, identity: str, warp_type: str, provider) -> str:
        """A kernel argument for data that is not a number (sampled volumes, meshes, tables).

        Args:
            identity: Deduplication key (e.g. the data's content hash): one argument per distinct input.
            warp_type: The argument's annotation in Warp source, e.g. ``wp.array3d(dtype=wp.float32)``.
            provider: ``provider(device) -> value`` giving the launch value on a device (called once per device).

        Returns:
            The argument name to use in emitted statements.
        """
        if identity not in self._input_names:
            name = f"in{len(self._input_names)}"
            self._input_names[identity] = name
            self.extra_args.append((name, warp_type))
            self.input_providers.append(provider)
        return self._input_names[identity]

    def add_slab_input(self, identity: str, warp_type: str, provider) -> str | None:
        """A kernel argument recomputed for every grid slab (grid kernels only; None for point kernels).

        ``provider(device, origin, spacing, z0, shape_zyx)`` returns the slab's launch value; the emitted code
        may index it with the grid kernel's ``k, j, i`` (slab-local layer, row, column).
        """
        if not self.grid_mode:
            return None
        name = f"slab{len(self.slab_providers)}"
        self.slab_args.append((name, warp_type))
        self.slab_providers.append(provider)
        return name

    def add_import(self, module: ModuleType) -> None:
        """Make the ``@wp.func``s of ``module`` callable from emitted statements."""
        module = module.__name__
        if module not in self.imports:
            self.imports.append(module)

    def provides(self, node: Node, key: str) -> bool:
        """Whether ``node``'s subtree can define attribute ``key`` anywhere."""
        memo = (id(node), key)
        if memo not in self._provides:
            if node.op == "attribute":
                found = f"{node.static[0]}:{node.static[1]}" == key or self.provides(node.children[0], key)
            elif node.op == "translate_attrs":
                found = key in node.static[1] or self.provides(node.children[0], key)
            elif node.op in ("union", "intersection", "difference"):
                count = 1 if node.op == "difference" else node.static[0]
                found = any(self.provides(c, key) for c in node.children[:count])
            elif node.op in ("translate", "orthogonal", "scale", "offset", "shell"):
                found = self.provides(node.children[0], key)
            else:
                found = False
            self._provides[memo] = found
        return self._provides[memo]

    def undefined(self, key: str) -> Value:
        width = self.requests[key].width
        return Value(["0.0"] * width, "False")

    # -- geometry -------------------------------------------------------------------------------------
    def geometry(self, node: Node, p: str, margin: str, keys: tuple[str, ...]) -> tuple[str, dict[str, Value]]:
        """Lower a geometry node at point variable ``p``; returns (sdf var, {key: Value})."""
        keys = tuple(k for k in keys if self.provides(node, k))
        op = node.op
        if is_primitive(op):
            shape = primitive(op)
            if shape.warp_module is not None:
                self.add_import(shape.warp_module)
            return self.emit(shape.warp.format(*self.load_params(node), p=p), "d"), {}
        if op in self.geometry_lowerers:
            return self.geometry_lowerers[op](self, node, p, margin, keys)
        handler = getattr(self, f"_geom_{op}", None)
        if handler is None:
            raise DesignError(f"cannot lower geometry op {op!r}", where=node.label())
        return handler(node, p, margin, keys)

    def _in_frame(self, frame, node, p, margin, keys):
        outer, self.frame = self.frame, frame
        try:
            return self.geometry(node.children[0], p, margin, keys)
        finally:
            self.frame = outer

    def _geom_translate(self, node, p, margin, keys):
        t = self.load_params(node)
        local = self.emit(f"{p} - wp.vec3({t[0]}, {t[1]}, {t[2]})", "p")
        frame = None
        if self.frame is not None:
            (ox, oy, oz), scale = self.frame
            tx, ty, tz = node.params
            frame = ((ox + scale * tx, oy + scale * ty, oz + scale * tz), scale)
        return self._in_frame(frame, node, local, margin, keys)

    def _geom_orthogonal(self, node, p, margin, keys):
        m = self.load_params(node)  # row-major M, world = M @ local, so local = M^T @ world
        rows = [f"{m[c]} * {p}[0] + {m[3 + c]} * {p}[1] + {m[6 + c]} * {p}[2]" for c in range(3)]
        local = self.emit(f"wp.vec3({rows[0]}, {rows[1]}, {rows[2]})", "p")
        return self._in_frame(None, node, local, margin, keys)

    def _geom_scale(self, node, p, margin, keys):
        (s,) = self.load_params(node)
        local = self.emit(f"{p} / {s}", "p")
        child_margin = self.emit(f"{margin} / {s}", "m")
        frame = None if self.frame is None else (self.frame[0], self.frame[1] * node.params[0])
        with self._reaching(self.reach if self.reach == "0.0" else self.emit(f"{self.reach} / {s}", "m")):
            sdf, values = self._in_frame(frame, node, local, child_margin, keys)
        return self.emit(f"{s} * {sdf}", "d"), values

    def _geom_offset(self, node, p, margin, keys):
        (r,) = self.load_params(node)
        with self._reaching(self.emit(f"{self.reach} + wp.max(-{r}, 0.0)", "m")):
            sdf, values = self.geometry(node.children[0], p, self.emit(f"{margin} + wp.max({r}, 0.0)", "m"), keys)
        return self.emit(f"{sdf} - {r}", "d"), values

    @contextmanager
    def _reaching(self, reach: str):
        outer, self.reach = self.reach, reach
        try:
            yield
        finally:
            self.reach = outer

    def _geom_shell(self, node, p, margin, keys):
        (t,) = self.load_params(node)
        sdf, values = self.geometry(node.children[0], p, self.emit(f"{margin} + 0.5 * {t}", "m"), keys)
        return self.emit(f"wp.abs({sdf}) - 0.5 * {t}", "d"), values

    def _geom_attribute(self, node, p, margin, keys):
        name, type_ = node.static[0], node.static[1]
        key = f"{name}:{type_}"
        own = key in keys
        sdf, values = self.geometry(node.children[0], p, margin, tuple(k for k in keys if k != key))
        if own:
            comps, valid = self.expression(node.children[1], p, sdf)
            values[key] = self.attach_value(key, node.children[1], comps, valid, f"{sdf} <= {margin}")
        return sdf, values

    def attach_value(self, key: str, field_node: Node, comps: list[str], valid: str | None, inside: str) -> Value:
        """Finish an attached field: pad/normalise fractions, check finiteness, gate by the domain."""
        request = self.requests[key]
        finite = " and ".join(f"finite({c})" for c in comps) or "True"  # raw values: NaN/inf is undefined
        if request.type == "fractions":
            from wfab.design.fields import Field, fraction_materials

            own = fraction_materials(Field(field_node))
            by_name = dict(zip(own, comps, strict=True))
            comps = [self.emit(f"wp.max({by_name[m]}, 0.0)") if m in by_name else "0.0" for m in request.materials]
            total = self.emit(" + ".join(comps) if comps else "0.0")
            comps = [self.emit(f"{c} / wp.max({total}, 1.0e-30)") for c in comps]
            inside = f"{inside} and {total} > 0.0"
        condition = f"({inside}) and ({finite})" + (f" and {valid}" if valid else "")
        return Value(comps, self.emit(condition, "ok"))

    def _geom_union(self, node, p, margin, keys):
        return self._boolean(node, p, margin, keys)

    def _geom_intersection(self, node, p, margin, keys):
        return self._boolean(node, p, margin, keys)

    def _geom_difference(self, node, p, margin, keys):
        return self._boolean(node, p, margin, keys)

    def _boolean(self, node, p, margin, keys):
        count, smooth, table = node.static
        (k,) = self.load_params(node)
        child_margin = self.emit(f"{margin} + {k}", "m") if smooth else margin
        results = []
        for index, child in enumerate(node.children[:count]):
            wanted = keys if (node.op != "difference" or index == 0) else ()
            results.append(self.geometry(child, p, child_margin, wanted))
        sdf = self._combine_sdf(node.op, [r[0] for r in results], k if smooth else None)
        values = {}
        for key in keys:
            sources = results[:1] if node.op == "difference" else results
            candidates = [r[1][key] for r in sources if key in r[1]]
            name, type_ = key.split(":")
            kind, custom = conflict_rule_for(table, name, type_)
            custom_node = node.children[count + custom] if kind == "custom" else None
            value = self.resolve(key, kind, custom_node, candidates)
            if node.op != "union":
                value = Value(value.comps, self.emit(f"{value.defined} and {sdf} <= {margin}", "ok"))
            values[key] = value
        return sdf, values

    def _combine_sdf(self, op: str, sdfs: list[str], k: str | None) -> str:
        result = sdfs[0]
        for other in sdfs[1:]:
            if op == "difference":
                other = f"(-{other})"
            if k is None:
                result = self.emit(f"wp.{'min' if op == 'union' else 'max'}({result}, {other})", "d")
            else:
                fn = "smooth_min" if op == "union" else "smooth_max"
                result = self.emit(f"{fn}({result}, {other}, {k})", "d")
        return result

    # -- conflict resolution --------------------------------------------------------------------------
    def resolve(self, key: str, kind: str, custom_node: Node | None, candidates: list[Value]) -> Value:
        if not candidates:
            return self.undefined(key)
        if len(candidates) == 1:
            return candidates[0]
        fractions = self.requests[key].type == "fractions"
        if kind == "priority":
            return self._priority(candidates)
        if kind == "mean":
            value = self._mean(candidates)
        else:
            value = self._fold(kind, custom_node, candidates, fractions)
        return self._renormalise(value) if fractions else value

    def _priority(self, candidates: list[Value]) -> Value:
        comps, defined = list(candidates[-1].comps), candidates[-1].defined
        for cand in reversed(candidates[:-1]):
            pairs = zip(cand.comps, comps, strict=True)
            comps = [self.emit(f"wp.where({cand.defined}, {c}, {acc})") for c, acc in pairs]
            defined = self.emit(f"{cand.defined} or {defined}", "ok")
        return Value(comps, defined)

    def _mean(self, candidates: list[Value]) -> Value:
        width = len(candidates[0].comps)
        count = self.emit(" + ".join(f"flag({c.defined})" for c in candidates))
        comps = []
        for i in range(width):
            total = " + ".join(f"wp.where({c.defined}, {c.comps[i]}, 0.0)" for c in candidates)
            comps.append(self.emit(f"({total}) / wp.max({count}, 1.0)"))
        return Value(comps, self.emit(f"{count} > 0.0", "ok"))

    def _fold(self, kind: str, custom_node: Node | None, candidates: list[Value], fractions: bool) -> Value:
        acc = candidates[0]
        for cand in candidates[1:]:
            combined = self._combine_values(kind, custom_node, acc.comps, cand.comps, fractions)
            both = self.emit(f"{acc.defined} and {cand.defined}", "ok")
            comps = [self.emit(f"wp.where({both}, {m}, wp.where({cand.defined}, {c}, {a}))")
                     for m, c, a in zip(combined, cand.comps, acc.comps, strict=True)]
            acc = Value(comps, self.emit(f"{acc.defined} or {cand.defined}", "ok"))
        return acc

    def _combine_values(self, kind, custom_node, a: list[str], b: list[str], fractions: bool) -> list[str]:
        if kind in ("min", "max"):
            return [self.emit(f"wp.{kind}({x}, {y})") for x, y in zip(a, b, strict=True)]
        if kind == "sum":
            return [self.emit(f"{x} + {y}") for x, y in zip(a, b, strict=True)]
        if fractions:  # custom resolvers act per material component
            return [self.expression(custom_node, "p", "0.0", args=([x], [y]))[0][0] for x, y in zip(a, b, strict=True)]
        return self.expression(custom_node, "p", "0.0", args=(a, b))[0]

    def _renormalise(self, value: Value) -> Value:
        comps = [self.emit(f"wp.max({c}, 0.0)") for c in value.comps]
        total = self.emit(" + ".join(comps))
        return Value([self.emit(f"{c} / wp.max({total}, 1.0e-30)") for c in comps], value.defined)

    # -- field expressions ----------------------------------------------------------------------------
    def expression(self, node: Node, p: str, d: str, args: tuple = ()) -> tuple[list[str], str | None]:
        """Lower an expression at point ``p`` with carrying distance ``d``; returns (components, valid)."""
        # memo by object identity, never by value: equal numbers must not change the generated code
        memo = (id(node), p, d, tuple(tuple(a) for a in args))
        if memo not in self._expr_memo:
            self._expr_memo[memo] = self._expression(node, p, d, args)
        return self._expr_memo[memo]

    def _expression(self, node, p, d, args):
        op = node.op
        if op == "const":
            return self.load_params(node), None
        if op == "coord":
            return [self.emit(f"{p}[{node.static[0]}]")], None
        if op == "distance":
            return [d], None
        if op == "arg":
            return list(args[node.static[0]]), None
        if op in self.expression_lowerers:
            return self.expression_lowerers[op](self, node, p, d, args)
        parts = [self.expression(c, p, d, args) for c in node.children]
        valid = " and ".join(v for _, v in parts if v) or None
        if op == "compose":
            return [comps[0] for comps, _ in parts], valid
        if op == "component":
            return [parts[0][0][node.static[0]]], valid
        width = max(len(c) for c, _ in parts)
        spread = [c * width if len(c) == 1 else c for c, _ in parts]
        if op == "unary":
            template = UNARY_WARP[node.static[0]]
            return [self.emit(template.format(a)) for a in spread[0]], valid
        if op == "binary":
            template = BINARY_WARP[node.static[0]]
            return [self.emit(template.format(a, b)) for a, b in zip(*spread, strict=True)], valid
        if op == "where":
            cond = spread[0][0]
            pairs = zip(spread[1], spread[2], strict=True)
            return [self.emit(f"wp.where({cond} != 0.0, {a}, {b})") for a, b in pairs], valid
        raise DesignError(f"cannot lower expression op {op!r}", where=node.label())


DISTANCE_OPS = frozenset({"distance", "offset", "shell"})


def needs_distance(root: Node) -> bool:
    """Whether anything in the design uses distance magnitudes: fields of D, offsets, shells, blends."""
    for node in root.walk():
        if node.op in DISTANCE_OPS or (node.op in ("union", "intersection", "difference") and node.static[1]):
            return True
    return False


def lower(root: Node, requests: list[AttrRequest], grid_mode: bool = False, sign_only: bool = False) -> Program:
    """Lower a design for the requested attributes into a :class:`Program`.

    With ``grid_mode`` the statements may use per-slab inputs and the grid kernel's ``k, j, i``. With
    ``sign_only`` the consumer promises to use only the sign of the returned distance; it takes effect when
    no field or operator of the design depends on distance magnitudes.
    """
    lowering = Lowering(requests, grid_mode, sign_only and not needs_distance(root))
    sdf, values = lowering.geometry(root, "p", "0.0", tuple(r.key for r in requests))
    outputs = {r.key: values.get(r.key) or lowering.undefined(r.key) for r in requests}
    return Program(lowering.lines, sdf, outputs, lowering.params, list(requests), lowering.extra_args,
                   lowering.input_providers, lowering.imports, lowering.slab_providers, lowering.slab_args)
