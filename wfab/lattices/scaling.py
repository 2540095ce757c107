"""Intent -> lattice: a requested modulus or relative density turned into thickness or level (mm).

Gibson-Ashby scaling ``E / Es = C rho^n`` per family and mode, coefficients with their provenance in
``data/gibson_ashby.json`` (a user's calibration file of the same shape replaces them), then the family's
measured density table (:mod:`wfab.lattices.tables`) inverted: ``thickness = cell * ratio(rho)`` for sheets
and struts, ``level(rho)`` for networks. Everything is a field, so ``modulus(x, y, z)`` becomes
``thickness(x, y, z)`` in the same kernel::

    stiff = wf.lattices.lattice_for_modulus(body, "gyroid", modulus=20 + 2 * wf.X, solid_modulus=2300, cell=8)
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wfab.design.attributes import declare_attribute
from wfab.design.fields import Field, as_field, clamp
from wfab.design.geometry import Shape
from wfab.translation.calibration.tables import Table1D
from wfab.translation.kinds import ExpressionModel
from wfab.translation.table_ops import lookup1d

from ..errors import DesignError
from .design import lattice
from .family import NETWORK, SHEET, STRUTS, TPMS, family
from .tables import density_table

COEFFICIENTS = Path(__file__).with_name("data") / "gibson_ashby.json"
declare_attribute("relative_density", "scalar", "fraction", (0.0, 1.0), "lattice solid volume fraction")


@dataclass(frozen=True)
class GibsonAshby:
    """``E / Es = C rho^n`` for one family and mode, valid on ``density_range``."""

    C: float
    n: float
    density_range: tuple[float, float]
    basis: str
    quality: str
    source: str

    def modulus_ratio(self, density):
        return self.C * np.asarray(density, float) ** self.n

    def density(self, modulus_ratio):
        return (np.asarray(modulus_ratio, float) / self.C) ** (1.0 / self.n)


def load_coefficients(path: str | Path = COEFFICIENTS) -> dict[str, GibsonAshby]:
    """``{"<family>_<mode>": GibsonAshby}`` from a coefficient file (the shipped one by default)."""
    try:
        entries = json.loads(Path(path).read_text())["coefficients"]
        return {key: GibsonAshby(float(e["C"]), float(e["n"]), tuple(e["density_range"]), e["basis"],
                                 e["quality"], e["source"]) for key, e in entries.items()}
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise DesignError(f"cannot read Gibson-Ashby coefficients: {exc}", where=str(path),
                          hint="the file needs coefficients: {family_mode: {C, n, density_range, basis, quality, "
                          "source}}") from exc


def coefficients(name: str, mode: str | None = None, path: str | Path = COEFFICIENTS) -> GibsonAshby:
    """The scaling law of family ``name`` in ``mode`` (default: sheet or struts)."""
    mode = _mode(name, mode)
    table = load_coefficients(path)
    if f"{name}_{mode}" not in table:
        raise DesignError(f"no Gibson-Ashby coefficients for the {mode} lattice of {name!r}", where=str(path))
    return table[f"{name}_{mode}"]


def _mode(name: str, mode: str | None) -> str:
    return mode or (SHEET if family(name).kind == TPMS else STRUTS)


def relative_density_for_modulus(modulus, name: str, solid_modulus: float, mode: str | None = None,
                                 path: str | Path = COEFFICIENTS) -> Field:
    """Field: the relative density giving ``modulus`` (MPa, a field) from a solid of ``solid_modulus`` MPa,
    clamped to the law's density range."""
    law = coefficients(name, mode, path)
    if not solid_modulus > 0:
        raise DesignError(f"solid_modulus must be a positive modulus (MPa), got {solid_modulus}")
    ratio = as_field(modulus) / float(solid_modulus)
    low, high = law.density_range
    return clamp((ratio / law.C) ** (1.0 / law.n), low, high)


def inverse_density_table(name: str, mode: str | None = None) -> Table1D:
    """The family's density table inverted: relative density -> thickness / cell (or level for networks)."""
    mode = _mode(name, mode)
    x, density = density_table(name, mode)
    keep = np.concatenate([[True], np.diff(density) > 1e-6])
    density, x = density[keep], x[keep]
    keep = np.concatenate([np.diff(density) > 1e-6, [True]])  # drop a saturated tail
    return Table1D(f"{name}_{mode}_density_inverse", density[keep], x[keep], "fraction",
                   "level" if mode == NETWORK else "mm/mm", provenance={"source": "wfab.lattices.tables"},
                   x_name="relative_density", y_names=("level" if mode == NETWORK else "thickness_ratio",))


def thickness_for_density(density, name: str, cell=8.0, mode: str | None = None) -> Field:
    """Field: wall or strut thickness (mm) giving relative ``density`` with cells of ``cell`` mm; for a
    network lattice, the level."""
    mode = _mode(name, mode)
    value = lookup1d(inverse_density_table(name, mode), as_field(density))
    return value if mode == NETWORK else value * as_field(cell)


def lattice_for_density(body: Shape, name: str, density, cell=8.0, mode: str | None = None, **options) -> Shape:
    """``wf.lattice`` of family ``name`` whose relative density follows the field ``density``."""
    mode = _mode(name, mode)
    geometry = thickness_for_density(density, name, cell, mode)
    if mode == NETWORK:
        return lattice(body, name, cell=cell, level=geometry, mode=mode, **options)
    return lattice(body, name, cell=cell, thickness=geometry, mode=mode, **options)


def lattice_for_modulus(body: Shape, name: str, modulus, solid_modulus: float, cell=8.0, mode: str | None = None,
                        path: str | Path = COEFFICIENTS, **options) -> Shape:
    """``wf.lattice`` whose effective modulus follows the field ``modulus`` (MPa), by Gibson-Ashby scaling."""
    density = relative_density_for_modulus(modulus, name, solid_modulus, mode, path)
    return lattice_for_density(body, name, density, cell, mode, **options)


SHORE_RANGE = (20.0, 95.0)


def modulus_for_shore(shore) -> Field:
    """Field: the Young's modulus (MPa) of a solid of Shore A hardness ``shore`` (Gent 1958; clamped to
    20..95 A), the stiffness a Shore-like request asks of the lattice."""
    hardness = clamp(as_field(shore), *SHORE_RANGE)
    return 0.0981 * (56.0 + 7.62336 * hardness) / (0.137505 * (254.0 - 2.54 * hardness))


def lattice_for_shore(body: Shape, name: str, shore, solid_modulus: float, cell=8.0, mode: str | None = None,
                      path: str | Path = COEFFICIENTS, **options) -> Shape:
    """``wf.lattice`` that feels like Shore A ``shore`` (a field): Gent's modulus, then Gibson-Ashby."""
    return lattice_for_modulus(body, name, modulus_for_shore(shore), solid_modulus, cell, mode, path, **options)


def gibson_ashby_model(name: str, solid_modulus: float, mode: str | None = None,
                       path: str | Path = COEFFICIENTS) -> ExpressionModel:
    """A translation model ``modulus -> relative_density`` for the resolver (register it with wf.models)."""
    mode = _mode(name, mode)
    law = coefficients(name, mode, path)
    return ExpressionModel(
        f"gibson_ashby_{name}_{mode}", ["modulus:scalar"], ["relative_density:scalar"],
        lambda modulus: relative_density_for_modulus(modulus, name, solid_modulus, mode, path),
        parameters={"C": law.C, "n": law.n, "solid_modulus": float(solid_modulus), "range": list(law.density_range)},
        tags=["lattice"], units={"modulus:scalar": "MPa", "relative_density:scalar": "fraction"},
        description=f"Gibson-Ashby E/Es = {law.C:.4g} rho^{law.n:g} ({law.quality}: {law.source[:60]}...)")
