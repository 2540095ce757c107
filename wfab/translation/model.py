"""Translation models and the translation node: derive attributes from attributes, pointwise, in-kernel.

A translation node keeps its child's geometry and attributes and adds the model's outputs::

    Node("translate_attrs", (model_id, out_keys, in_keys, policy, ranged), ranges, (child, out_1, ...))

``out_keys``/``in_keys`` are ``name:type`` keys; each ``out_i`` is a field expression over ``attr_ref`` nodes
(``Node("attr_ref", (name, width, kind, materials, type))``), the child's input attributes at the same
point. ``ranged[i]`` is 1 when input ``i`` has a calibrated range, whose ``(low, high)`` are the node's
params (in input order). The outputs are lowered into the same kernel as the rest of the design (no extra
pass) and evaluated by the numpy reference from the same IR.

Semantics: an output is defined where every input is defined, inside its range (policies ``error`` and
``undefined``; ``clamp`` clamps the input instead) and where the model's own validity holds (e.g. a table's
cell mask). Where the child already defines an output key, the child's authored value wins; the
translated value fills where the child lacks it. Policy ``error`` cannot raise inside a kernel: the
sample is left undefined and :func:`raise_if_out_of_range` (called by :func:`check_defined` when a consumer
finds undefined samples) re-evaluates the point with the numpy reference and raises
:class:`~wfab.errors.OutOfRangeError` naming the value, the range, the model and the point (mm).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from wfab.analysis.catalog import attribute_catalog
from wfab.analysis.reference import Reference
from wfab.analysis.requests import AttrRequest, attribute_requests
from wfab.design.attach import check_field_type
from wfab.design.attributes import TYPE_KIND, TYPES
from wfab.design.extensions import register_expression_op, register_geometry_op
from wfab.design.fields import Field
from wfab.design.geometry import Shape, root_node
from wfab.design.ir import Node
from wfab.errors import DesignError, OutOfRangeError
from wfab.kernels.codegen import Lowering
from wfab.translation import table_ops  # noqa: F401  (registers lookup1d / lookup2d)

from .calibration.model_info import RANGE_POLICIES, apply_range_policy, parameters_hash

Key = str  # "name:type"


def split_key(key: Key) -> tuple[str, str]:
    """``"name:type"`` -> ``(name, type)``."""
    name, _, type_ = key.partition(":")
    if type_ not in TYPES:
        raise DesignError(f"model attribute {key!r} needs a type", hint=f"write it as 'name:{'|'.join(TYPES)}'")
    return name, type_


class TranslationModel:
    """A pointwise model deriving output attributes from input attributes (the resolver's graph edges).

    Subclasses implement :meth:`build` (the IR of the outputs over the input fields) and may override
    :meth:`reference` (an independent float64 evaluation) and :meth:`check` (out-of-range diagnosis).

    Args:
        name: Stable model name, e.g. ``"j750_shore"``.
        inputs: Input attribute keys (``"shore_hardness:scalar"``), in argument order.
        outputs: Output attribute keys.
        version: Bumped whenever the formula changes.
        parameters: JSON-able numbers the model is built from, hashed into :attr:`cache_id`.
        tags: Workflow tags (material systems, e.g. ``"j750"``; ``"any"`` for every workflow).
        cost: Tie-breaker between chains of equal length (lower wins).
        ranges: ``{input key: (low, high)}`` calibrated ranges.
        policy: Default out-of-range policy: ``error``, ``clamp`` or ``undefined``.
        materials: ``{fractions output key: material names}`` in the model's declared order.
        description: One line for ``wfab models``.
        units: ``{attribute key: units}`` for display.
    """

    def __init__(self, name: str, inputs: Sequence[Key], outputs: Sequence[Key], *, version: int = 1,
                 parameters: object = None, tags: Sequence[str] = (), cost: float = 1.0,
                 ranges: Mapping[Key, tuple[float, float]] | None = None, policy: str = "clamp",
                 materials: Mapping[Key, Sequence[str]] | None = None, description: str = "",
                 units: Mapping[Key, str] | None = None):
        self.name, self.version, self.parameters = name, int(version), parameters
        self.inputs, self.outputs = tuple(inputs), tuple(outputs)
        for key in (*self.inputs, *self.outputs):
            split_key(key)
        self.tags, self.cost, self.description = tuple(tags), float(cost), description
        self.ranges = {k: (float(lo), float(hi)) for k, (lo, hi) in (ranges or {}).items()}
        self.materials = {k: tuple(m) for k, m in (materials or {}).items()}
        self.units = dict(units or {})
        self.policy = check_policy(policy, name)

    @property
    def label(self) -> str:
        """``name@version`` as chains print it."""
        return f"{self.name}@{self.version}"

    @property
    def cache_id(self) -> str:
        """``name@version:parameter-hash``: identifies the generated code's numbers."""
        return f"{self.label}:{parameters_hash(self.parameters)}"

    def build(self, inputs: Mapping[Key, Field]) -> Mapping[Key, Field]:
        """The output fields (one per output key) over the input fields."""
        raise NotImplementedError

    def reference(self, inputs: Mapping[Key, np.ndarray]) -> tuple[dict[Key, np.ndarray], np.ndarray]:
        """Float64 outputs ``{key: (N,) or (N, w)}`` and defined ``(N,)`` for input arrays.

        The default evaluates the model's own IR with the numpy reference evaluator; built-in models
        override it with an independent implementation (``wfab.translation.calibration``).
        """
        return evaluate_model_ir(self, inputs, self.policy)

    def check(self, inputs: Mapping[Key, np.ndarray], points: np.ndarray | None = None) -> None:
        """Raise :class:`OutOfRangeError` for the first input outside its calibrated range."""
        for key, (low, high) in self.ranges.items():
            apply_range_policy(inputs[key], low, high, "error", quantity=split_key(key)[0],
                               units=self.units.get(key, ""), model=self.cache_id, points=points)

    def describe(self) -> str:
        """``inputs -> outputs`` in one line."""
        return f"{' + '.join(self.inputs)} -> {', '.join(self.output_text(k) for k in self.outputs)}"

    def output_text(self, key: Key) -> str:
        """An output as chains print it: ``volume_fractions(agilus30, vero)``."""
        name = split_key(key)[0]
        return f"{name}({', '.join(self.materials[key])})" if key in self.materials else name


def check_policy(policy: str, where: str) -> str:
    """``policy`` if it is a known out-of-range policy."""
    if policy not in RANGE_POLICIES:
        raise DesignError(f"unknown out-of-range policy {policy!r}", where,
                          f"use one of {', '.join(RANGE_POLICIES)}")
    return policy


# -- building the node ---------------------------------------------------------------------------------
def attr_ref(key: Key, materials: Sequence[str] = ()) -> Field:
    """Field reading the translation child's attribute ``key`` at the same point."""
    name, type_ = split_key(key)
    width = len(materials) if type_ == "fractions" else TYPES[type_]
    if type_ == "fractions" and not materials:
        raise DesignError(f"fractions input {key!r} needs its materials", hint="the design must define it")
    return Field(Node("attr_ref", (name, width, TYPE_KIND[type_], tuple(materials), type_), site="wfab"))


def translate(design: Shape, model: TranslationModel, policy: str | None = None) -> Shape:
    """``design`` with ``model``'s outputs added (authored values win where the design has them).

    Args:
        design: The shape carrying the model's input attributes (somewhere).
        model: The translation model.
        policy: Out-of-range policy for this use (default: the model's).
    """
    root = design.node if isinstance(design, Shape) else design
    policy = check_policy(policy or model.policy, model.name)
    catalog = attribute_catalog(root)
    refs = {key: attr_ref(key, sorted(catalog[key].materials) if key in catalog else ()) for key in model.inputs}
    built = model.build(refs)
    outputs = []
    for key in model.outputs:
        if key not in built:
            raise DesignError(f"model {model.name} did not build output {key!r}", hint="return every output key")
        check_field_type(split_key(key)[0], split_key(key)[1], built[key])
        outputs.append(built[key].node)
    ranged = tuple(int(key in model.ranges) for key in model.inputs)
    ranges = [bound for key in model.inputs if key in model.ranges for bound in model.ranges[key]]
    static = (model.cache_id, model.outputs, model.inputs, policy, ranged)
    return Shape(Node("translate_attrs", static, ranges, (root, *outputs), name=model.name))


def evaluate_model_ir(model: TranslationModel, inputs: Mapping[Key, np.ndarray], policy: str):
    """Evaluate ``model``'s IR on input arrays with the numpy reference (policy applied as in kernels)."""
    arrays = [np.asarray(inputs[key], dtype=np.float64) for key in model.inputs]
    count = len(arrays[0])
    materials = {key: tuple(sorted(model.materials.get(key, ()))) for key in model.outputs}
    refs = {key: attr_ref(key) for key in model.inputs}
    built = model.build(refs)
    requests = [_request(key, materials.get(key, ())) for key in model.outputs]
    reference = Reference(requests)
    comps, ok = _apply_ranges(model, [[a] if a.ndim == 1 else list(a.T) for a in arrays], policy, np)
    reference._wfab_translation_inputs = [model.inputs]
    outputs, defined = {}, np.ones(count, bool)
    for key in model.outputs:
        vals, valid = reference.expression(built[key].node, None, None, tuple(comps))
        vals, good = reference.attach(key, built[key].node, vals, valid, np.broadcast_to(ok, (count,)).copy())
        outputs[key] = vals[:, 0] if split_key(key)[1] == "scalar" else vals
        defined &= good
    return outputs, defined


def _request(key: Key, materials: Sequence[str]):
    name, type_ = split_key(key)
    width = len(materials) if type_ == "fractions" else TYPES[type_]
    return AttrRequest(name, type_, width, tuple(materials))


def _apply_ranges(model_or_node, comps: list[list], policy: str, backend):
    """Clamp ranged scalar inputs; returns (comps, in-range flag) for numpy (``backend=np``)."""
    ranges = _node_ranges(model_or_node)
    ok = True
    out = []
    for comp, bounds in zip(comps, ranges, strict=True):
        if bounds is None:
            out.append(comp)
            continue
        low, high = bounds
        value = np.asarray(comp[0], dtype=np.float64)
        if policy != "clamp":
            ok = ok & (value >= low) & (value <= high)
        out.append([np.clip(value, low, high)])
    return out, ok


def _node_ranges(model_or_node) -> list:
    if isinstance(model_or_node, Node):
        ranged, params = model_or_node.static[4], list(model_or_node.params)
        result = []
        for flag in ranged:
            result.append((params.pop(0), params.pop(0)) if flag else None)
        return result
    return [model_or_node.ranges.get(key) for key in model_or_node.inputs]


# -- Warp lowering -------------------------------------------------------------------------------------
def _input_stack(evaluator) -> list:
    if not hasattr(evaluator, "_wfab_translation_inputs"):
        evaluator._wfab_translation_inputs = []
    return evaluator._wfab_translation_inputs


def _lower_attr_ref(lowering, node: Node, p: str, d: str, args: tuple):
    return list(args[_ref_index(lowering, node)]), None


def _ref_index(evaluator, node: Node) -> int:
    key = f"{node.static[0]}:{node.static[4]}"
    stack = _input_stack(evaluator)
    if not stack or key not in stack[-1]:
        raise DesignError(f"attr_ref {key!r} used outside a translation that reads it", where=node.label())
    return stack[-1].index(key)


def _ensure_requests(evaluator, root: Node, keys: Sequence[Key]) -> None:
    """Add internal requests for translation inputs the consumer did not ask for."""
    missing = [key for key in keys if key not in evaluator.requests]
    if not missing:
        return
    catalog = attribute_catalog(root)
    for key in missing:
        materials = sorted(catalog[key].materials) if key in catalog else ()
        evaluator.requests[key] = _request(key, materials)


def _split_keys(node: Node, keys, provides) -> tuple[list, list, tuple]:
    """(outputs to translate, keys to take from the child, keys to ask the child for)."""
    out_keys, in_keys = node.static[1], node.static[2]
    wanted = [key for key in keys if key in out_keys]
    passthrough = [key for key in keys if key not in out_keys or provides(node.children[0], key)]
    child_keys = tuple(dict.fromkeys([*passthrough, *(in_keys if wanted else ())]))
    return wanted, passthrough, child_keys


def _lower_translate(lowering, node: Node, p: str, margin: str, keys: tuple):
    _ensure_requests(lowering, node.children[0], node.static[2])
    wanted, passthrough, child_keys = _split_keys(node, keys, lowering.provides)
    sdf, values = lowering.geometry(node.children[0], p, margin, child_keys)
    result = {key: values[key] for key in passthrough if key in values}
    if not wanted:
        return sdf, result
    inputs = [values.get(key) or lowering.undefined(key) for key in node.static[2]]
    comps, inside = _lower_ranges(lowering, node, inputs)
    _input_stack(lowering).append(node.static[2])
    try:
        for key in wanted:
            expr = node.children[1 + node.static[1].index(key)]
            out, valid = lowering.expression(expr, p, sdf, args=tuple(comps))
            value = lowering.attach_value(key, expr, out, valid, inside)
            result[key] = lowering._priority([values[key], value]) if key in values else value
    finally:
        _input_stack(lowering).pop()
    return sdf, result


def _lower_ranges(lowering, node: Node, inputs: list) -> tuple[list[list[str]], str]:
    policy = node.static[3]
    bounds = iter(lowering.load_params(node))
    flags = [value.defined for value in inputs]
    comps = []
    for value, ranged in zip(inputs, node.static[4], strict=True):
        if not ranged:
            comps.append(value.comps)
            continue
        low, high = next(bounds), next(bounds)
        if policy != "clamp":
            flags.append(lowering.emit(f"{value.comps[0]} >= {low} and {value.comps[0]} <= {high}", "ok"))
        comps.append([lowering.emit(f"wp.clamp({value.comps[0]}, {low}, {high})")])
    return comps, " and ".join(flags) or "True"


# -- numpy reference -----------------------------------------------------------------------------------
def _reference_attr_ref(reference, node: Node, p, d, args):
    return list(args[_ref_index(reference, node)]), True


def _reference_translate(reference, node: Node, p, margin, keys):
    _ensure_requests(reference, node.children[0], node.static[2])
    wanted, passthrough, child_keys = _split_keys(node, keys, _subtree_provides)
    sdf, values = reference.geometry(node.children[0], p, margin, list(child_keys))
    result = {key: values[key] for key in passthrough if key in values}
    if not wanted:
        return sdf, result
    count = len(sdf)
    inputs = [values.get(key) or (np.zeros((count, reference.requests[key].width)), np.zeros(count, bool))
              for key in node.static[2]]
    comps, ok = _apply_ranges(node, [list(vals.T) for vals, _ in inputs], node.static[3], np)
    inside = np.broadcast_to(ok, (count,)) & np.logical_and.reduce([d for _, d in inputs])
    _strict_check(reference, node, inputs, inside)
    _input_stack(reference).append(node.static[2])
    try:
        for key in wanted:
            expr = node.children[1 + node.static[1].index(key)]
            out, valid = reference.expression(expr, p, sdf, tuple(comps))
            value = reference.attach(key, expr, out, valid, inside.copy())
            result[key] = reference.resolve(key, "priority", None, [values[key], value]) if key in values else value
    finally:
        _input_stack(reference).pop()
    return sdf, result


def _subtree_provides(node: Node, key: Key) -> bool:
    return Lowering([]).provides(node, key)


def _strict_check(reference, node: Node, inputs: list, inside: np.ndarray) -> None:
    """In diagnosis mode, raise OutOfRangeError for an input that policy ``error`` rejects."""
    points = getattr(reference, "_wfab_strict_points", None)
    if points is None or node.static[3] != "error":
        return
    defined = np.logical_and.reduce([d for _, d in inputs])
    if not defined.any():
        return
    arrays = {key: vals[defined][:, 0] if vals.shape[1] == 1 else vals[defined]
              for key, (vals, _) in zip(node.static[2], inputs, strict=True)}
    model = _registered_model(node.static[0])
    if model is not None:
        model.check(arrays, points=points[defined])
    for key, bounds in zip(node.static[2], _node_ranges(node), strict=True):
        if bounds is not None:
            apply_range_policy(arrays[key], *bounds, "error", quantity=split_key(key)[0], units="",
                               model=node.static[0], points=points[defined])


_MODEL_FINDER: list = []  # the model library's lookup (wfab.translation.library sets it; it imports this module)


def set_model_finder(find) -> None:
    """Let strict-range diagnosis look registered models up by name (called by :mod:`wfab.translation.library`)."""
    _MODEL_FINDER[:] = [find]


def _registered_model(model_id: str) -> TranslationModel | None:
    name = model_id.split("@")[0]
    model = _MODEL_FINDER[0](name) if _MODEL_FINDER else None
    return model if model is not None and model.cache_id == model_id else None


register_expression_op("attr_ref", _lower_attr_ref, _reference_attr_ref)
register_geometry_op("translate_attrs", _lower_translate, _reference_translate)


# -- diagnosis of undefined samples ----------------------------------------------------------------------
def raise_if_out_of_range(design, name: str, point) -> None:
    """Re-evaluate ``point`` (mm) with the numpy reference; raise OutOfRangeError if a translation with
    policy ``error`` rejects an input there (naming the value, the range, the model and the point)."""
    root = root_node(design)
    if not any(node.op == "translate_attrs" for node in root.walk()):
        return
    requests = attribute_requests(root, [name])
    reference = Reference(requests)
    points = np.asarray(point, dtype=np.float64).reshape(-1, 3)
    reference._wfab_strict_points = points
    reference.geometry(root, points, 0.0, [r.key for r in requests])


__all__ = ["OutOfRangeError", "TranslationModel", "attr_ref", "raise_if_out_of_range",
           "translate"]
