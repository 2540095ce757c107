"""Isotropic elastic properties of printed materials, and homogenisation of a voxel mixture over an element.

``data/j750_mechanics.json`` gives each J750 material's modulus (MPa), Poisson ratio and density (g/cm^3) with
their provenance. An element holding volume fractions ``f_m`` of the materials has:

- ``voigt``: ``E = sum f_m E_m`` (iso-strain, an upper bound), ``reuss``: ``1 / E = sum f_m / E_m`` (iso-stress,
  a lower bound), ``hill``: their mean;
- ``calibrated``: the Smith et al. 2024 forward model of halftoned Agilus30/Vero/liquid mixtures
  (``log10 E`` a polynomial in the soft and rigid fractions; :mod:`wfab.translation.calibration.modulus_toughness`), the
  one measured on printed coupons; defined for Agilus30, Vero and at most 30 % liquid.

Density is always the volume average (exact); the Poisson ratio is the volume average (an approximation).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from wfab.errors import DesignError, DesignFileError
from wfab.translation.calibration.modulus_toughness import forward_modulus_toughness, load_forward_model

DATA_FILE = Path(__file__).parent / "data" / "j750_mechanics.json"
RULES = ("calibrated", "voigt", "reuss", "hill")
CALIBRATED_MATERIALS = {"agilus30": "soft", "vero": "rigid", "liquid": "liquid"}
G_PER_CM3_TO_TONNE_PER_MM3 = 1e-9


@dataclass(frozen=True)
class MaterialMechanics:
    """Per-material ``{name: (modulus MPa, poisson ratio, density g/cm^3)}`` with the sources."""

    properties: dict[str, tuple[float, float, float]]
    provenance: dict[str, str]
    source: str

    def lookup(self, names: list[str] | tuple[str, ...], where: str) -> np.ndarray:
        """``(len(names), 3)`` rows of (E, nu, rho); an unknown material raises naming the file."""
        missing = [n for n in names if n not in self.properties]
        if missing:
            raise DesignError(f"no elastic properties for material(s) {missing}", where,
                              f"add them to a copy of {self.source} and pass it as the mechanics file")
        return np.array([self.properties[n] for n in names], np.float64)


def load_mechanics(path: str | Path | None = None) -> MaterialMechanics:
    """The material property file (the built-in J750 one when ``path`` is None)."""
    return _load(str(path or DATA_FILE))


@lru_cache(maxsize=8)
def _load(path: str) -> MaterialMechanics:
    try:
        document = json.loads(Path(path).read_text())
        rows = {name.lower(): (float(v["modulus"]), float(v["poisson_ratio"]), float(v["density"]))
                for name, v in document["materials"].items()}
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise DesignFileError(f"cannot read material mechanics ({error})", path,
                              "give a JSON file with materials: {name: {modulus, poisson_ratio, density}}") from error
    return MaterialMechanics(rows, dict(document.get("provenance", {})), path)


def homogenise(fractions: np.ndarray, names: list[str] | tuple[str, ...], rule: str = "calibrated",
               mechanics: MaterialMechanics | None = None, clamp_liquid: bool = False) -> dict[str, np.ndarray]:
    """Element properties from per-element volume fractions ``(N, M)`` over materials ``names``.

    ``clamp_liquid``: for the calibrated rule, scale the solid fractions of elements beyond the model's liquid
    limit up to it (a halftone's local excess liquid) instead of raising.

    Returns:
        ``{"modulus", "poisson_ratio", "density"}`` arrays (N,), in MPa, 1 and g/cm^3.
    """
    if rule not in RULES:
        raise DesignError(f"unknown homogenisation rule {rule!r}", "homogenise", f"use one of {', '.join(RULES)}")
    mechanics = mechanics or load_mechanics()
    table = mechanics.lookup([n.lower() for n in names], "homogenise")
    fractions = np.asarray(fractions, np.float64)
    total = np.maximum(fractions.sum(axis=1, keepdims=True), 1e-300)
    share = fractions / total
    result = {"poisson_ratio": share @ table[:, 1], "density": share @ table[:, 2]}
    result["modulus"] = _modulus(share, [n.lower() for n in names], table[:, 0], rule, clamp_liquid)
    return result


def _modulus(share: np.ndarray, names: list[str], moduli: np.ndarray, rule: str, clamp_liquid: bool) -> np.ndarray:
    if rule == "calibrated":
        return calibrated_modulus(share, names, clamp_liquid)
    voigt = share @ moduli
    with np.errstate(divide="ignore"):
        reuss = np.where(share @ (moduli <= 0) > 0, 0.0, 1.0 / (share @ (1.0 / np.where(moduli > 0, moduli, 1.0))))
    return {"voigt": voigt, "reuss": reuss, "hill": 0.5 * (voigt + reuss)}[rule]


def calibrated_modulus(share: np.ndarray, names: list[str], clamp_liquid: bool = False) -> np.ndarray:
    """Smith et al. 2024 forward model: E (MPa) of halftoned Agilus30/Vero/liquid mixtures ``share`` (N, M)."""
    unknown = [n for n in names if n not in CALIBRATED_MATERIALS]
    if unknown:
        raise DesignError(f"the calibrated J750 mixture model covers agilus30, vero and liquid, not {unknown}",
                          "homogenise", "use rule voigt, reuss or hill with a mechanics file for these materials")
    column = {CALIBRATED_MATERIALS[n]: share[:, i] for i, n in enumerate(names)}
    zeros = np.zeros(len(share))
    soft, rigid = column.get("soft", zeros), column.get("rigid", zeros)
    liquid_max = load_forward_model().liquid_max
    solid = soft + rigid
    if clamp_liquid:
        scale = np.where(solid < 1.0 - liquid_max, (1.0 - liquid_max) / np.maximum(solid, 1e-12), 1.0)
        soft, rigid = np.where(solid > 0, soft * scale, 0.5 - 0.5 * liquid_max), np.where(
            solid > 0, rigid * scale, 0.5 - 0.5 * liquid_max)
    elif np.any(1.0 - solid > liquid_max + 1e-9):
        raise DesignError(f"an element holds more than {liquid_max:.0%} liquid, outside the calibrated mixtures",
                          "homogenise", "use rule reuss (the liquid carries no load) or less liquid")
    return forward_modulus_toughness(soft, rigid)[0]
