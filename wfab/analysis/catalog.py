"""Static analysis of a design: which attributes exist, where, and with which materials."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

from wfab.design import attributes
from wfab.design.fields import Field, fraction_materials
from wfab.design.ir import Node
from wfab.errors import AttributeTypeError, DesignError


@dataclass
class AttributeInfo:
    """An attribute present in a design: its carriers and (for fractions) the union of materials."""

    name: str
    type: str
    carriers: list[Node] = field(default_factory=list)
    materials: set[str] = field(default_factory=set)

    @property
    def key(self) -> str:
        return f"{self.name}:{self.type}"


def _geometry_nodes(root: Node):
    """Geometry nodes of the design (field expressions are not descended into)."""
    stack = [root]
    while stack:
        node = stack.pop()
        yield node
        if node.op == "attribute":
            stack.append(node.children[0])
        elif node.op in ("union", "intersection", "difference"):
            stack.extend(node.children[: node.static[0]])
        elif node.op == "translate_attrs":
            stack.append(node.children[0])
        elif node.op in ("translate", "orthogonal", "scale", "offset", "shell"):
            stack.append(node.children[0])


def attribute_catalog(root: Node) -> dict[str, AttributeInfo]:
    """Every attribute (``name:type`` key) the design defines somewhere, with its carrier nodes."""
    catalog: dict[str, AttributeInfo] = {}
    for node in _geometry_nodes(root):
        entries = []
        if node.op == "attribute":
            entries.append((node.static[0], node.static[1], node.children[1]))
        elif node.op == "translate_attrs":
            for key, out in zip(node.static[1], node.children[1:], strict=True):
                name, type_ = key.split(":")
                entries.append((name, type_, out))
        for name, type_, expr in entries:
            info = catalog.setdefault(f"{name}:{type_}", AttributeInfo(name, type_))
            info.carriers.append(node)
            if type_ == "fractions":
                info.materials.update(fraction_materials(Field(expr)))
    return catalog


def resolve_key(root: Node, requested: str, catalog: dict[str, AttributeInfo] | None = None) -> AttributeInfo:
    """The attribute a request names (``name`` or ``name:type``), checked against the design."""
    catalog = attribute_catalog(root) if catalog is None else catalog
    name, type_ = attributes.parse_key(requested)
    if type_ is not None:
        return catalog.get(f"{name}:{type_}") or AttributeInfo(name, type_)
    matches = [info for info in catalog.values() if info.name == name]
    if len(matches) == 1:
        return matches[0]
    spec = attributes.lookup(name)
    if len(matches) > 1:
        if spec is not None and f"{name}:{spec.type}" in catalog:
            return catalog[f"{name}:{spec.type}"]
        raise AttributeTypeError(f"attribute {name!r} exists with several types",
                                 hint=f"ask for one of {', '.join(sorted(m.key for m in matches))}")
    if spec is not None:
        return AttributeInfo(name, spec.type)
    available = ", ".join(sorted(catalog)) or "none"
    raise DesignError(f"the design has no attribute {name!r} and it is not a standard name",
                      hint=f"attributes in this design: {available}")


def carriers_by_key(root: Node) -> dict[str, list[Node]]:
    """``{key: [carrier nodes]}`` for explain and error messages."""
    result: dict[str, list[Node]] = defaultdict(list)
    for key, info in attribute_catalog(root).items():
        result[key].extend(info.carriers)
    return dict(result)
