"""Attaching attribute fields to shapes (``shape.with_attribute``)."""

from __future__ import annotations

from wfab.design import attributes
from wfab.errors import AttributeTypeError

from .fields import Field, as_field
from .ir import Node


def resolve_type(name: str, declared: str | None) -> str:
    """The attribute type of ``name``: the declared one, else the registry's."""
    base, explicit = attributes.parse_key(name)
    if explicit and declared and explicit != declared:
        raise AttributeTypeError(f"attribute {name!r} given type {declared!r} twice differently")
    type_ = explicit or declared
    if type_ is None:
        spec = attributes.lookup(base)
        if spec is None:
            raise AttributeTypeError(
                f"attribute {base!r} is not a standard name and has no declared type",
                hint=f"pass type=... ({', '.join(attributes.TYPES)}) or wf.declare_attribute({base!r}, 'scalar')")
        type_ = spec.type
    if type_ not in attributes.TYPES:
        raise AttributeTypeError(f"unknown attribute type {type_!r} for {base!r}",
                                 hint=f"types: {', '.join(attributes.TYPES)}")
    return type_


def check_field_type(name: str, type_: str, field: Field) -> None:
    """Raise when ``field`` cannot carry an attribute of ``type_``."""
    expected = attributes.TYPES[type_]
    if type_ == "fractions":
        if field.kind != "fractions":
            raise AttributeTypeError(f"attribute {name!r} is material fractions but got a {field.kind} field",
                                     where=field.node.label(), hint="build it with wf.fractions(vero=..., ...)")
    elif field.width != expected or field.kind == "fractions":
        raise AttributeTypeError(
            f"attribute {name!r} is {type_} (width {expected}) but got a {field.kind} field of width {field.width}",
            where=field.node.label(),
            hint="use wf.vec3(...) for vec3, wf.vec4(...) for rgba, a number or expression for scalar")


def attach_attribute(shape, name: str, value, type_: str | None):
    """The node of ``shape`` carrying ``value`` as attribute ``name`` over its domain."""
    base, _ = attributes.parse_key(name)
    type_ = resolve_type(name, type_)
    field = as_field(value)
    check_field_type(base, type_, field)
    return Node("attribute", (base, type_), (), (shape.node, field.node))
