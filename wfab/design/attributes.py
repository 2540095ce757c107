"""The attribute registry: standard names with their type, units and valid range.

An attribute is identified by name and type (``"shore_hardness:scalar"``): the same name with a different
type is a different attribute. Standard names carry their type here; any other name may be used with a
declared type (``declare_attribute`` or ``with_attribute(..., type=...)``).
"""

from __future__ import annotations

from dataclasses import dataclass

from wfab.errors import AttributeTypeError

from .extensions import load_builtin_extensions

TYPES: dict[str, int | None] = {"scalar": 1, "vec3": 3, "rgba": 4, "fractions": None}
TYPE_KIND = {"scalar": "scalar", "vec3": "vec", "rgba": "vec", "fractions": "fractions"}


@dataclass(frozen=True)
class AttributeSpec:
    """A declared attribute.

    Attributes:
        name: Semantic name, e.g. ``shore_hardness``.
        type: One of ``scalar``, ``vec3``, ``rgba``, ``fractions``.
        units: Units for display (``Shore A``, ``MPa``, ...).
        valid_range: (low, high) of meaningful values, or None.
        description: One line for ``wfab explain`` and the docs.
    """

    name: str
    type: str
    units: str = ""
    valid_range: tuple[float, float] | None = None
    description: str = ""

    @property
    def key(self) -> str:
        return f"{self.name}:{self.type}"


_REGISTRY: dict[str, AttributeSpec] = {}


def declare_attribute(name: str, type: str, units: str = "", valid_range: tuple[float, float] | None = None,
                      description: str = "") -> AttributeSpec:
    """Declare (or re-declare identically) an attribute name with its type."""
    if type not in TYPES:
        raise AttributeTypeError(f"unknown attribute type {type!r} for {name!r}",
                                 hint=f"types: {', '.join(TYPES)}")
    if not name.isidentifier():
        raise AttributeTypeError(f"attribute name {name!r} is not an identifier", hint="use snake_case names")
    spec = AttributeSpec(name, type, units, valid_range, description)
    _REGISTRY[name] = spec
    return spec


def lookup(name: str) -> AttributeSpec | None:
    """The registered spec of ``name``, or None."""
    if name not in _REGISTRY:
        load_builtin_extensions()
    return _REGISTRY.get(name)


def registered() -> list[AttributeSpec]:
    """All registered attributes, sorted by name."""
    load_builtin_extensions()
    return sorted(_REGISTRY.values(), key=lambda s: s.name)


def key_type(text: str, what: str = "attribute") -> tuple[str, str]:
    """(name, type) of ``name`` or ``name:type``; a bare name must be a registered standard name."""
    name, type_ = parse_key(text)
    if type_ is None:
        spec = lookup(name)
        if spec is None:
            raise AttributeTypeError(f"{what} {name!r}: the attribute type is unknown (not a standard name)",
                                     hint=f"write it as '{name}:scalar' (or vec3, rgba, fractions)")
        type_ = spec.type
    return name, type_


def parse_key(text: str) -> tuple[str, str | None]:
    """Split ``"name:type"`` (or a bare ``"name"``) into (name, type or None)."""
    name, _, type_ = text.partition(":")
    if type_ and type_ not in TYPES:
        raise AttributeTypeError(f"unknown attribute type {type_!r} in {text!r}", hint=f"types: {', '.join(TYPES)}")
    return name, (type_ or None)


for _spec in (
    ("shore_hardness", "scalar", "Shore A", (0.0, 100.0), "indentation hardness"),
    ("color_rgba", "rgba", "sRGB 0..1, straight alpha", (0.0, 1.0), "colour with opacity"),
    ("color_rgb", "vec3", "sRGB 0..1", (0.0, 1.0), "colour"),
    ("volume_fractions", "fractions", "fraction", (0.0, 1.0), "material volume fractions (sum 1)"),
    ("modulus", "scalar", "MPa", (0.0, 1e6), "Young's modulus"),
    ("toughness", "scalar", "MJ/m^3", (0.0, 1e3), "toughness (energy to failure per volume)"),
    ("radiodensity", "scalar", "HU", (-1024.0, 30000.0), "CT radiodensity"),
    ("density", "scalar", "g/cm^3", (0.0, 30.0), "mass density"),
    ("temperature", "scalar", "degC", (-273.15, 1000.0), "process (nozzle) temperature"),
    ("flow_rate", "scalar", "multiplier", (0.0, 10.0), "extrusion flow multiplier"),
    ("infill_density", "scalar", "%", (0.0, 100.0), "slicer infill density"),
):
    declare_attribute(*_spec)
