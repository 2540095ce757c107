"""The design graph: one immutable, content-hashed node type.

A :class:`Node` is ``(op, static, params, children)``:

* ``op`` — an op code name from :data:`OPS` (stable and append-only, so saved designs keep their meaning);
* ``static`` — structural arguments (names, counts, resolver kinds) that change the generated code;
* ``params`` — numbers (mm, degrees already turned into matrices, field constants). They are kernel inputs:
  changing them changes the content key but not the structure key, so nothing recompiles;
* ``children`` — child nodes (geometry or field expressions).

Geometry nodes and field-expression nodes share this type. ``key`` identifies the design (file identity,
JSON round trip); ``structure_key`` identifies the generated kernel.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wfab.errors import DesignError

from .extensions import load_builtin_extensions

# Op codes. Append only: the index is part of the saved-design format.
OPS: tuple[str, ...] = (
    # geometry primitives
    "sphere", "box", "rounded_box", "cylinder", "cone", "capsule", "torus", "ellipsoid", "plane",
    "gyroid", "schwarz_p", "diamond",
    # geometry transforms and booleans
    "translate", "orthogonal", "scale", "union", "intersection", "difference", "offset", "shell",
    # attributes on geometry
    "attribute",
    # field expressions
    "const", "coord", "distance", "unary", "binary", "where", "compose", "component", "arg",
    # translation and sampled fields (later stages)
    "attr_ref", "translate_attrs", "lookup1d", "lookup2d", "sampled",
    "lookupnd",
)
OP_INDEX = {name: i for i, name in enumerate(OPS)}
_REGISTERED_OPS: set[str] = set()  # ops added by extensions (primitives), keyed by name, not index


def register_op(name: str) -> None:
    """Make ``name`` a valid op code (built-ins keep their index; extension ops are keyed by name)."""
    if name not in OP_INDEX:
        _REGISTERED_OPS.add(name)


def is_op(name: str) -> bool:
    if name in OP_INDEX or name in _REGISTERED_OPS:
        return True
    load_builtin_extensions()
    return name in _REGISTERED_OPS


def op_code(name: str) -> int | str:
    """What the content key records for an op: its saved-design index, or its name for extension ops."""
    return OP_INDEX.get(name, name)


_ROOT = Path(__file__).resolve().parents[2]
_PACKAGE_DIRS = tuple(str(_ROOT / name) + "/" for name in ("wfab", "kernels", "compilers", "viewer"))


def _creation_site() -> str:
    """The user's file:line that created a node (first frame outside the wfab package)."""
    frame = sys._getframe(2)
    while frame is not None:
        filename = frame.f_code.co_filename
        if not filename.startswith("<") and not filename.startswith(_PACKAGE_DIRS):
            return f"{Path(filename).name}:{frame.f_lineno}"
        frame = frame.f_back
    return "<unknown>"


@dataclass(frozen=True, eq=False)
class Node:
    """An immutable node of the design graph (geometry or field expression).

    Attributes:
        op: Op code name (one of :data:`OPS`).
        static: Structural arguments (strings, ints, tuples of them).
        params: Numeric arguments (float), fed to kernels at launch.
        children: Child nodes.
        name: Optional user-facing name (not part of the content key).
        site: ``file:line`` where the node was created (not part of the content key).
    """

    op: str
    static: tuple = ()
    params: tuple[float, ...] = ()
    children: tuple[Node, ...] = ()
    name: str = ""
    site: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if not is_op(self.op):
            raise DesignError(f"unknown op code {self.op!r}",
                              hint=f"known ops: {', '.join([*OPS, *sorted(_REGISTERED_OPS)])}")
        object.__setattr__(self, "params", tuple(float(p) for p in self.params))
        if not self.site:
            object.__setattr__(self, "site", _creation_site())

    # -- identity -------------------------------------------------------------------------------------
    @property
    def key(self) -> str:
        """Content key: op, static arguments, numbers and children. Identifies the design."""
        return _cached(self, "_key", lambda: _digest(self, with_params=True))

    @property
    def structure_key(self) -> str:
        """Structure key: as :attr:`key` but without the numbers. Identifies the generated kernel."""
        return _cached(self, "_structure_key", lambda: _digest(self, with_params=False))

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Node) and other.key == self.key

    def label(self) -> str:
        """Short human label: ``box#3f2a1c (design.py:12)``."""
        title = self.name or self.op
        return f"{title}#{self.key[:6]} ({self.site})"

    def walk(self):
        """Yield every distinct node of the graph once, children before parents."""
        seen: set[int] = set()
        stack = [(self, False)]
        while stack:
            node, expanded = stack.pop()
            if id(node) in seen:
                continue
            if expanded:
                seen.add(id(node))
                yield node
            else:
                stack.append((node, True))
                stack.extend((child, False) for child in reversed(node.children) if id(child) not in seen)


def _cached(node: Node, slot: str, compute) -> Any:
    value = node.__dict__.get(slot)
    if value is None:
        value = compute()
        object.__setattr__(node, slot, value)
    return value


def _canonical_static(value: Any) -> Any:
    if isinstance(value, tuple | list):
        return [_canonical_static(v) for v in value]
    if isinstance(value, float):
        return repr(value)
    return value


def _digest(node: Node, with_params: bool) -> str:
    child_keys = [c.key if with_params else c.structure_key for c in node.children]
    record = [op_code(node.op), _canonical_static(node.static), child_keys]
    record.append([repr(p) for p in node.params] if with_params else len(node.params))
    text = json.dumps(record, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:32]
