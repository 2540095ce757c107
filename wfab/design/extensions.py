"""Extension points: later stages (translation models, sampled volumes, meshes) register how their ops
lower to Warp code and how the numpy reference evaluates them, without editing the core walkers.

A geometry lowerer is ``fn(lowering, node, p, margin, keys) -> (sdf_var, {key: Value})``; an expression
lowerer is ``fn(lowering, node, p, d, args) -> (component_vars, valid_var_or_None)``. Reference evaluators
mirror them on numpy arrays.

The built-in extensions (translation models and tables, sampled data, lattices) live in later stages and are
imported by name the first time an op, a primitive or an attribute is looked up, as entry points are: so
``import wfab`` stays light, and a design read from a file or unpickled on a cluster worker finds every op.
"""

from __future__ import annotations

import importlib
import threading
from collections.abc import Callable

BUILTIN_EXTENSIONS = ("wfab.translation.library", "wfab.translation.table_nd", "wfab.sampled.sources",
                      "wfab.lattices")
_LOADING = threading.RLock()
_LOADED: list[str] = []

_GEOMETRY_LOWERERS: dict[str, Callable] = {}
_EXPRESSION_LOWERERS: dict[str, Callable] = {}
_GEOMETRY_REFERENCE: dict[str, Callable] = {}
_EXPRESSION_REFERENCE: dict[str, Callable] = {}
_KERNEL_INPUTS: dict[str, Callable] = {}
_GEOMETRY_BOUNDS: dict[str, Callable] = {}


def load_builtin_extensions() -> None:
    """Import the built-in extensions once (each registers its ops, primitives and attributes)."""
    if len(_LOADED) == len(BUILTIN_EXTENSIONS):
        return
    with _LOADING:
        for name in BUILTIN_EXTENSIONS:
            if name not in _LOADED:
                _LOADED.append(name)  # first: an import that looks an op up again must not recurse
                importlib.import_module(name)


def register_geometry_op(op: str, lowerer: Callable, reference: Callable, bounds: Callable | None = None) -> None:
    """Register the Warp lowering and numpy reference of a geometry op (and optionally its bounds:
    ``bounds(node, shape_bounds) -> (lo, hi) | None``, ``shape_bounds`` giving a child's)."""
    _GEOMETRY_LOWERERS[op] = lowerer
    _GEOMETRY_REFERENCE[op] = reference
    if bounds is not None:
        _GEOMETRY_BOUNDS[op] = bounds


def geometry_bounds() -> dict[str, Callable]:
    load_builtin_extensions()
    return dict(_GEOMETRY_BOUNDS)


def register_expression_op(op: str, lowerer: Callable, reference: Callable) -> None:
    """Register the Warp lowering and numpy reference of an expression op."""
    _EXPRESSION_LOWERERS[op] = lowerer
    _EXPRESSION_REFERENCE[op] = reference


def geometry_lowerers() -> dict[str, Callable]:
    load_builtin_extensions()
    return dict(_GEOMETRY_LOWERERS)


def expression_lowerers() -> dict[str, Callable]:
    load_builtin_extensions()
    return dict(_EXPRESSION_LOWERERS)


def geometry_references() -> dict[str, Callable]:
    load_builtin_extensions()
    return dict(_GEOMETRY_REFERENCE)


def expression_references() -> dict[str, Callable]:
    load_builtin_extensions()
    return dict(_EXPRESSION_REFERENCE)
