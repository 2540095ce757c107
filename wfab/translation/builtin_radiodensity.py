"""Built-in radiodensity (HU) models: transfer functions to RGBA, HU -> mechanics, HU -> RadioMatrix.

* ``hu_rgba_<preset>`` (bone, soft_tissue, lung): window/level control-point tables (linear RGB, alpha),
  encoded to sRGB for ``color_rgba``. Soft tissue is the default (cost 1); the others cost 1.1, so a
  workflow tag (``hu-bone``, ``hu-lung``) or an explicit :func:`wfab.translate` selects them.
* ``hu_to_modulus_toughness``: apparent density by linear CT calibration, then Morgan et al. 2003
  ``E = a rho^b`` and toughness ``0.5 E eps_y^2`` (parameters and sources in ``hu_mechanics.json``).
* ``radiomatrix_hu``: RadioMatrix / TissueMatrix / base fractions from per-kV HU anchors.
"""

from __future__ import annotations

import numpy as np

from wfab.design.fields import clamp, fractions, pow_, vec4
from wfab.translation.keys import FRACTIONS, HU, MODULUS, RGBA, TOUGHNESS, srgb_encode
from wfab.translation.kinds import ExpressionModel, Lookup1DModel
from wfab.translation.model import TranslationModel

from .calibration import radiodensity
from .calibration.table_files import table1d_to_json


def hu_rgba_model(preset: str = "soft_tissue", cost: float | None = None) -> Lookup1DModel:
    """HU -> sRGB-encoded RGBA through a transfer function (preset name or a ``wfab.table1d`` path)."""
    table = radiodensity.load_transfer_function(preset)
    label = preset if preset in radiodensity.RGBA_PRESETS else table.name

    def post(columns):
        return {RGBA: vec4(*(srgb_encode(c) for c in columns[:3]), columns[3])}

    def reference(inputs):
        import colour

        rgba = radiodensity.hu_to_rgba(inputs[HU], table)
        rgb = colour.cctf_encoding(rgba[..., :3], function="sRGB")
        return {RGBA: np.concatenate([rgb, rgba[..., 3:]], -1)}, np.isfinite(inputs[HU])

    return Lookup1DModel(f"hu_rgba_{label}", table, HU, (RGBA,), post=post, reference=reference,
                         version=radiodensity.MODEL_VERSION, parameters=table1d_to_json(table),
                         tags=("ct", f"hu-{label.replace('_', '-')}"), policy="clamp",
                         cost=cost if cost is not None else (1.0 if preset == "soft_tissue" else 1.1),
                         description=f"HU -> RGBA, {label} window/level transfer function")


def hu_mechanics_model(parameters=None, policy: str = "error") -> ExpressionModel:
    """HU -> (modulus MPa, toughness MJ/m3): Morgan et al. 2003 power law over a linear CT calibration."""
    parameters = parameters or radiodensity.load_hu_mechanics()

    def mechanics(hu):
        density = parameters.intercept + parameters.slope * hu
        modulus = parameters.coefficient * pow_(density, parameters.exponent)
        return modulus, 0.5 * parameters.yield_strain**2 * modulus

    def reference(inputs):
        modulus, toughness, defined = radiodensity.hu_to_modulus_toughness(
            inputs[HU], "undefined" if policy == "error" else policy, parameters=parameters)
        return {MODULUS: modulus, TOUGHNESS: toughness}, defined

    return ExpressionModel("hu_to_modulus_toughness", (HU,), (MODULUS, TOUGHNESS), mechanics, reference,
                           version=radiodensity.MODEL_VERSION, parameters=parameters.document,
                           tags=("ct", "bone-mechanics"), ranges={HU: parameters.hu_range}, policy=policy,
                           units={HU: "HU"}, description="HU -> modulus + toughness (Morgan et al. 2003)")


def radiomatrix_model(kv: float = 120.0, base_material: str = "base", policy: str = "error") -> ExpressionModel:
    """HU at tube voltage ``kv`` -> RadioMatrix / TissueMatrix / base volume fractions."""
    anchor = radiodensity.load_hu_anchors()[float(kv)]

    def mix(hu):
        radio = clamp((hu - anchor.radiomatrix_intercept) / anchor.radiomatrix_slope / 100.0, 0.0, 1.0)
        tissue = clamp((hu - anchor.tissuematrix_intercept) / anchor.tissuematrix_slope / 100.0, 0.0, 1.0)
        return fractions(radiomatrix=radio, tissuematrix=tissue, **{base_material: 1.0 - radio - tissue})

    names = ("radiomatrix", "tissuematrix", base_material)
    order = np.argsort(names)

    def reference(inputs):
        *parts, defined = radiodensity.hu_to_radiomatrix_fractions(
            inputs[HU], float(kv), "undefined" if policy == "error" else policy)
        return {FRACTIONS: np.stack(parts, -1)[..., order]}, defined

    return ExpressionModel("radiomatrix_hu", (HU,), (FRACTIONS,), mix, reference, version=radiodensity.MODEL_VERSION,
                           parameters={"anchor": vars(anchor), "base": base_material},
                           tags=("radiomatrix", "inkjet"), ranges={HU: anchor.hu_range}, policy=policy,
                           materials={FRACTIONS: names}, units={HU: "HU"},
                           description=f"HU -> RadioMatrix/TissueMatrix/{base_material} at {kv:g} kV")


def ct_models() -> list[TranslationModel]:
    """The built-in HU models."""
    return [*(hu_rgba_model(preset) for preset in radiodensity.RGBA_PRESETS), hu_mechanics_model(),
            radiomatrix_model()]
