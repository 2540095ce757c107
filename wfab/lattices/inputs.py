"""Lattice thickness and level as fields of the body's attributes: ``wf.lattices.attribute(name)``.

``thickness=wf.lattices.thickness_for_density(wf.lattices.attribute("relative_density"), "gyroid", cell=8)``
reads the scalar attribute ``relative_density`` that the lattice's body defines (authored, or translated
there, e.g. ``wf.translate(body.with_attribute("modulus", E), wf.lattices.gibson_ashby_model("gyroid", 26))``).
A placeholder is an ``arg`` node named by its attribute; :func:`bind_inputs` numbers them in the lattice's
static inputs, and the lowering passes the body's values as the expression's arguments (0 where undefined).
"""

from __future__ import annotations

import numpy as np

from wfab.analysis.requests import AttrRequest
from wfab.design.fields import Field
from wfab.design.ir import Node

UNBOUND = -1


def attribute(name: str) -> Field:
    """Field: the scalar attribute ``name`` of the lattice's body, for thickness and level fields."""
    return Field(Node("arg", (UNBOUND, 1, "scalar", (), str(name))))


def _is_input(node: Node) -> bool:
    return node.op == "arg" and len(node.static) == 5


def input_names(*nodes: Node) -> tuple[str, ...]:
    """The attribute names the fields read, sorted."""
    return tuple(sorted({n.static[4] for node in nodes for n in node.walk() if _is_input(n)}))


def bind_inputs(node: Node, names: tuple[str, ...]) -> Node:
    """``node`` with every attribute placeholder numbered by its name's place in ``names``."""
    if _is_input(node):
        return Node("arg", (names.index(node.static[4]), *node.static[1:]), (), (), site=node.site)
    if not node.children:
        return node
    children = tuple(bind_inputs(c, names) for c in node.children)
    return Node(node.op, node.static, node.params, children, name=node.name, site=node.site)


def _keys(names) -> list[str]:
    return [f"{name}:scalar" for name in names]


def _ensure(requests: dict, names) -> None:
    for name, key in zip(names, _keys(names), strict=True):
        requests.setdefault(key, AttrRequest(name, "scalar", 1))


def lower_body(lowering, body: Node, p: str, margin: str, names) -> tuple[str, tuple]:
    """The body's distance and, as expression arguments, its values of ``names`` (0 where undefined)."""
    _ensure(lowering.requests, names)
    sdf, values = lowering.geometry(body, p, margin, tuple(_keys(names)))
    args = []
    for key in _keys(names):
        value = values.get(key) or lowering.undefined(key)
        args.append([lowering.emit(f"wp.where({value.defined}, {value.comps[0]}, 0.0)")])
    return sdf, tuple(args)


def reference_body(reference, body: Node, p: np.ndarray, margin, names) -> tuple[np.ndarray, tuple]:
    """numpy twin of :func:`lower_body`."""
    _ensure(reference.requests, names)
    sdf, values = reference.geometry(body, p, margin, _keys(names))
    args = []
    for key in _keys(names):
        vals, defined = values.get(key, (np.zeros((len(p), 1)), np.zeros(len(p), bool)))
        args.append([np.where(defined, vals[:, 0], 0.0)])
    return sdf, tuple(args)
