"""Attribute requests: which attributes a kernel (or the reference) evaluates, with their type, width and,
for fractions, the material order."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from wfab.analysis.catalog import attribute_catalog, resolve_key
from wfab.design import attributes
from wfab.design.geometry import root_node
from wfab.errors import AttributeTypeError, DesignError


@dataclass(frozen=True)
class AttrRequest:
    """One requested attribute: name, type, width, and the material order for fractions."""

    name: str
    type: str
    width: int
    materials: tuple[str, ...] = ()

    @property
    def key(self) -> str:
        return f"{self.name}:{self.type}"



def attribute_requests(design, names: Sequence[str] | str | None) -> list[AttrRequest]:
    """Turn attribute names into kernel :class:`AttrRequest` in the given order."""
    root = root_node(design)
    catalog = attribute_catalog(root)
    names = [names] if isinstance(names, str) else list(names or [])
    requests = []
    for requested in names:
        info = resolve_key(root, requested, catalog)
        if info.type == "fractions":
            materials = tuple(sorted(info.materials))
            if not materials:
                raise AttributeTypeError(f"fractions attribute {info.name!r} has no materials in this design",
                                         hint="attach it with wf.fractions(name=value, ...) somewhere")
            requests.append(AttrRequest(info.name, "fractions", len(materials), materials))
        else:
            requests.append(AttrRequest(info.name, info.type, attributes.TYPES[info.type]))
    if len({r.key for r in requests}) != len(requests):
        raise DesignError("an attribute was requested twice", hint=f"requested: {names}")
    return requests
