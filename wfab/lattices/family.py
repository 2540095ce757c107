"""Lattice families: what one family file declares, the registry, and the distance bound they state.

A family file (``wfab/lattices/gyroid.py``, ``bcc.py``, ...) defines its Warp function and numpy twin and
calls :func:`register_family`, which also registers its constant-parameter geometry primitives
(``gyroid_sheet(cell, thickness)``, ``gyroid_network(cell, level)``, ``bcc_struts(cell, thickness)``) in the
primitive registry, so the design language, the kernels and the reference know them.

Distances (mm). A TPMS family's distance to ``f = level`` is a lower bound of the true distance ``delta``
that is tight near the surface: the larger of ``|f - level| / L`` (``L`` bounds ``|grad f|``) and the
second-order ``2 v / (g + sqrt(g^2 + 2 H v))`` (``v = |f - level|``, ``g = |grad f|``, ``H`` bounds the
Hessian), both exact consequences of Taylor's theorem, so ``|phi| <= delta`` everywhere (a grid kernel may
skip work by it, a sphere tracer step by it). How far below: where ``delta`` is within ``d_i`` cells,
``delta - |phi| <= e_i`` cells (``errors = ((d_i, e_i), ...)``), checked by
``tests/kernels/test_lattice_distance.py`` against a brute-force distance to the surface for levels within
40 % of ``f``'s range either side of 0. Strut families are exact distances to their capsule unions (cell
units times the cell size). Under a graded cell size the Hessian of the cell map itself is left out of ``H``
(first order in the relative gradient of the cell size; see :mod:`wfab.lattices.cellmap`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType

from wfab.design.primitives import UNBOUNDED, Primitive, register_primitive

from ..errors import DesignError
from .reference import NETWORK, SHEET, STRUT, STRUTS, TPMS, uniform_reference


@dataclass(frozen=True)
class LatticeFamily:
    """One lattice family.

    Attributes:
        name: Family name (``gyroid``, ``kelvin``...).
        kind: ``tpms`` or ``strut``.
        warp_module: Module holding the family's ``@wp.func`` (``<name>_fg(u) -> vec4`` for TPMS: value and
            gradient in cell coordinates; ``<name>_struts(u) -> float`` for struts: distance in cell units).
        reference: numpy twin: TPMS ``u (N, 3) -> (f (N,), grad (N, 3))``; struts ``u -> distance (N,)``.
        lipschitz: TPMS: an upper bound of ``|grad_u f|`` over space (makes the conservative distance).
        hessian: TPMS: an upper bound of the spectral norm of f's Hessian in cell coordinates.
        errors: The stated bound as ``((distance, error), ...)`` in cells: where the true distance is within
            ``distance``, the normalised one is within ``error`` of it (see the module docstring).
        level_range: TPMS: the range of ``f`` (levels beyond it are all-solid or empty).
        segments: Struts: the segments (cell units) inside the folding chamber, for the record and tests.
        description: One line for listings.
    """

    name: str
    kind: str
    warp_module: ModuleType
    reference: Callable
    lipschitz: float = 0.0
    hessian: float = 0.0
    errors: tuple[tuple[float, float], ...] = ()
    level_range: tuple[float, float] = (0.0, 0.0)
    segments: tuple = ()
    description: str = ""

    @property
    def modes(self) -> tuple[str, ...]:
        return (SHEET, NETWORK) if self.kind == TPMS else (STRUTS,)

    def warp_call(self, u: str) -> str:
        return f"{self.name}_fg({u})" if self.kind == TPMS else f"{self.name}_struts({u})"


_FAMILIES: dict[str, LatticeFamily] = {}


def register_family(family: LatticeFamily) -> LatticeFamily:
    """Register ``family`` and its constant-parameter primitives (``<name>_sheet``/``_network`` or ``_struts``)."""
    if family.name in _FAMILIES:
        raise DesignError(f"a lattice family named {family.name!r} is registered already")
    if family.kind not in (TPMS, STRUT):
        raise DesignError(f"lattice family kind must be {TPMS!r} or {STRUT!r}, got {family.kind!r}",
                          where=f"family {family.name!r}")
    _FAMILIES[family.name] = family
    for mode in family.modes:
        register_primitive(_primitive(family, mode))
    return family


def family(name: str) -> LatticeFamily:
    """The registered lattice family ``name``."""
    if name not in _FAMILIES:
        raise DesignError(f"{name!r} is not a lattice family", hint=f"families: {', '.join(_FAMILIES)}")
    return _FAMILIES[name]


def families(kind: str | None = None) -> list[str]:
    return [n for n, f in _FAMILIES.items() if kind is None or f.kind == kind]


def _primitive(fam: LatticeFamily, mode: str) -> Primitive:
    second = "level" if mode == NETWORK else "thickness"
    op = f"{fam.name}_{mode}"
    template = f"lattice_uniform_{mode}({fam.warp_call('{p} / {0}')}, {{0}}, {{1}}, {fam.hessian!r}, {fam.lipschitz!r})"
    if fam.kind == STRUT:
        template = f"{fam.name}_struts({{p}} / {{0}}) * {{0}} - 0.5 * {{1}}"
    return Primitive(op, ("cell", second), template, lambda p, c, v: uniform_reference(fam, mode, p, c, v),
                     UNBOUNDED, warp_module=fam.warp_module)

