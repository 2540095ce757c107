"""Conflict rules (the ``resolvers=`` of booleans): how several children's values of one attribute combine.

A rule applies only where more than one child defines the attribute. Kinds:

* ``priority`` (default): the first child, in the order given, that defines it;
* ``min`` / ``max``: componentwise extremum; ``mean``: average of the defined candidates;
* ``sum``: componentwise sum;
* a Python function ``f(a, b) -> value``: traced into the kernel and folded over the candidates in child
  order (``f(f(v1, v2), v3)``). For scalar, vec3 and rgba attributes ``a`` and ``b`` have the attribute's
  width; for fractions the function is applied per material component.

For material fractions, every resolver's result is renormalised to sum one (non-negative components).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from wfab.design import attributes
from wfab.errors import DesignError

from .fields import trace_function
from .ir import Node

KINDS = ("priority", "min", "max", "mean", "sum", "custom")


def _custom_node(pattern: str, fn: Callable) -> Node:
    name, type_ = attributes.key_type(pattern, "custom resolver for")
    width = 1 if type_ == "fractions" else attributes.TYPES[type_]
    kind = attributes.TYPE_KIND[type_] if type_ != "fractions" else "scalar"
    traced = trace_function(fn, [(width, kind, ()), (width, kind, ())])
    if traced.width != width:
        raise DesignError(f"custom resolver for {pattern!r} returns width {traced.width}, expected {width}")
    return traced.node


def conflict_rule_table(resolvers: Mapping[str, str | Callable]) -> tuple[tuple, list[Node]]:
    """Normalise a ``{attribute: kind or function}`` mapping into a static table and custom nodes."""
    table, custom = [], []
    for pattern in sorted(resolvers):
        spec = resolvers[pattern]
        attributes.parse_key(pattern)
        if callable(spec):
            custom.append(_custom_node(pattern, spec))
            table.append((pattern, "custom", len(custom) - 1))
        elif spec in KINDS and spec != "custom":
            table.append((pattern, spec, -1))
        else:
            raise DesignError(f"unknown resolver {spec!r} for attribute {pattern!r}",
                              hint=f"use one of {', '.join(KINDS[:-1])} or a function f(a, b)")
    return tuple(table), custom


def conflict_rule_for(static_table: tuple, name: str, type_: str) -> tuple[str, int]:
    """The (kind, custom index) a boolean node uses for attribute ``name:type``."""
    for pattern, kind, index in static_table:
        p_name, p_type = attributes.parse_key(pattern)
        if p_name == name and (p_type is None or p_type == type_):
            return kind, index
    return "priority", -1
