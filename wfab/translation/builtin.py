"""The built-in model library, built from the calibration data in ``wfab/translation/calibration/data`` (replaceable).

Tags name the material system (``j750``/``inkjet``, ``foaming-tpu``, ``foaming-pla``, ``radiomatrix``,
``ct``); colour conversions carry ``any`` (eligible in every workflow). References are the independent
float64 implementations of :mod:`wfab.translation.calibration` (and colour-science for colour), returning fractions
in wfab's component order (material names sorted). Policy ``error`` is mirrored by references as
``undefined`` (the kernel marks the sample; :func:`wfab.translation.model.check_defined` raises).
"""

from __future__ import annotations

import numpy as np

from wfab.design import attributes
from wfab.design.fields import Field, clamp, fractions, max_, pow_, vec3, vec4, where
from wfab.translation.builtin_mechanics import mechanics_models
from wfab.translation.builtin_radiodensity import ct_models
from wfab.translation.keys import (
    DENSITY,
    FLOW,
    FRACTIONS,
    LAB,
    LINEAR_RGB,
    MODULUS,
    RGB,
    RGBA,
    SHORE,
    TEMPERATURE,
    TOUGHNESS,
    srgb_encode,
)
from wfab.translation.kinds import ExpressionModel, Lookup1DModel, Lookup2DModel
from wfab.translation.model import TranslationModel

from .calibration import foaming, modulus_toughness, shore_j750
from .calibration.table_files import polynomial_fit_to_json

attributes.declare_attribute("color_linear_rgb", "vec3", "linear-light sRGB primaries 0..1", (0.0, 1.0),
                             "colour in linear light")
attributes.declare_attribute("color_lab", "vec3", "CIELAB (D65, 2 deg)", (-200.0, 200.0), "colour as L*, a*, b*")


def _kernel_policy(policy: str) -> str:
    return "undefined" if policy == "error" else policy


# -- J750 Shore -> fractions ---------------------------------------------------------------------------
def j750_shore_model(fit=None, policy: str = "error") -> ExpressionModel:
    """Shore A -> (Agilus30, Vero) by the published bridged-polynomial fit (range enforced)."""
    fit = fit or shore_j750.load_j750_shore_fit()
    low, high = fit.input_range

    def fractions_of(shore: Field) -> Field:
        t = (clamp(shore, low, high) - low) / (high - low)
        bridge = fit.coefficients[-1]
        for coefficient in reversed(fit.coefficients[:-1]):
            bridge = bridge * t + coefficient
        agilus = clamp(fit.base[0] + fit.base[1] * t + t * (1.0 - t) * bridge, *fit.output_clamp)
        return fractions(agilus30=agilus, vero=1.0 - agilus)

    def reference(inputs):
        agilus, vero, defined = shore_j750.j750_shore_to_fractions(inputs[SHORE], _kernel_policy(policy), fit=fit)
        return {FRACTIONS: np.stack([agilus, vero], -1)}, defined

    return ExpressionModel(shore_j750.MODEL_NAME, (SHORE,), (FRACTIONS,), fractions_of, reference,
                           version=shore_j750.MODEL_VERSION, parameters=polynomial_fit_to_json(fit),
                           tags=("j750", "inkjet"), ranges={SHORE: fit.input_range}, policy=policy,
                           materials={FRACTIONS: ("agilus30", "vero")}, units={SHORE: "Shore A"},
                           description="J750 Shore A -> Agilus30/Vero fractions (published fit)")


# -- foaming filaments -----------------------------------------------------------------------------------
def foaming_table_model(name: str, table_name: str, input_key: str, output_key: str, tag: str) -> Lookup1DModel:
    """One foaming calibration table as a model (clamped outside its range, as calibrated)."""
    table = foaming.load_foaming_table(table_name)

    def reference(inputs):
        values, defined = foaming.evaluate_table(table, inputs[input_key], _kernel_policy(table.out_of_range))
        return {output_key: values}, defined

    return Lookup1DModel(name, table, input_key, (output_key,), reference=reference, version=foaming.MODEL_VERSION,
                         tags=(tag,), description=f"{tag}: {table.x_name} -> {table.y_names[0]} ({table.name})")


def foaming_models() -> list[TranslationModel]:
    """TPU: Shore or density -> temperature -> flow; LW-PLA: density -> temperature -> flow."""
    return [
        foaming_table_model("tpu_shore_temperature", "tpu_shore_to_temperature", SHORE, TEMPERATURE, "foaming-tpu"),
        foaming_table_model("tpu_density_temperature", "tpu_density_to_temperature", DENSITY, TEMPERATURE,
                            "foaming-tpu"),
        foaming_table_model("tpu_temperature_flow", "tpu_temperature_to_flow", TEMPERATURE, FLOW, "foaming-tpu"),
        foaming_table_model("lwpla_density_temperature", "lwpla_density_to_temperature", DENSITY, TEMPERATURE,
                            "foaming-pla"),
        foaming_table_model("lwpla_temperature_flow", "lwpla_temperature_to_flow", TEMPERATURE, FLOW, "foaming-pla"),
    ]


# -- J750 modulus + toughness -> fractions ---------------------------------------------------------------
SOFT_RIGID_LIQUID = ("agilus30", "vero", "liquid")
SORTED_FROM_TABLE = [0, 2, 1]  # table (soft, rigid, liquid) -> sorted (agilus30, liquid, vero)


def j750_modulus_toughness_model(table=None, policy: str = "error") -> Lookup2DModel:
    """(E, toughness) -> (Agilus30, Vero, liquid) from the inverted Smith et al. table (validity mask)."""
    table = table or modulus_toughness.load_modulus_toughness_table()

    def reference(inputs):
        modulus, toughness = inputs[MODULUS], inputs[TOUGHNESS]
        if policy == "clamp":
            modulus = np.clip(modulus, table.x_axis.start, table.x_axis.stop)
            toughness = np.clip(toughness, table.y_axis.start, table.y_axis.stop)
        result, defined = modulus_toughness.modulus_toughness_to_fractions(modulus, toughness, "undefined",
                                                                           table=table)
        return {FRACTIONS: result[..., SORTED_FROM_TABLE]}, defined

    def check(inputs, points=None):
        modulus_toughness.modulus_toughness_to_fractions(inputs[MODULUS], inputs[TOUGHNESS], "error", table=table,
                                                         points=points)

    return Lookup2DModel(modulus_toughness.MODEL_NAME, table, (MODULUS, TOUGHNESS), FRACTIONS, reference=reference,
                         check=check, version=modulus_toughness.MODEL_VERSION, tags=("j750", "inkjet"),
                         policy=policy, materials={FRACTIONS: SOFT_RIGID_LIQUID},
                         description="J750 modulus + toughness -> Agilus30/Vero/liquid (Smith et al. 2024)")


# -- colour ------------------------------------------------------------------------------------------
RGB_TO_XYZ = ((0.4124, 0.3576, 0.1805), (0.2126, 0.7152, 0.0722), (0.0193, 0.1192, 0.9505))
XYZ_TO_RGB = ((3.2406, -1.5372, -0.4986), (-0.9689, 1.8758, 0.0415), (0.0557, -0.2040, 1.0570))
D65_WHITE = (0.3127 / 0.3290, 1.0, (1.0 - 0.3127 - 0.3290) / 0.3290)
LAB_EPSILON = 6.0 / 29.0


def srgb_decode(value: Field) -> Field:
    """sRGB transfer function, encoded -> linear (IEC 61966-2-1)."""
    return where(value <= 0.04045, value / 12.92, pow_((max_(value, 0.0) + 0.055) / 1.055, 2.4))


def _matrix(rows, value: Field) -> list[Field]:
    return [row[0] * value[0] + row[1] * value[1] + row[2] * value[2] for row in rows]


def _lab_f(t: Field) -> Field:
    cube = LAB_EPSILON**3
    return where(t > cube, pow_(max_(t, 0.0), 1.0 / 3.0), t / (3.0 * LAB_EPSILON**2) + 4.0 / 29.0)


def _lab_f_inverse(f: Field) -> Field:
    return where(f > LAB_EPSILON, f * f * f, 3.0 * LAB_EPSILON**2 * (f - 4.0 / 29.0))


def linear_to_lab(linear: Field) -> Field:
    """Linear sRGB -> CIELAB (D65)."""
    x, y, z = (_lab_f(c / w) for c, w in zip(_matrix(RGB_TO_XYZ, linear), D65_WHITE, strict=True))
    return vec3(116.0 * y - 16.0, 500.0 * (x - y), 200.0 * (y - z))


def lab_to_linear(lab: Field) -> Field:
    """CIELAB (D65) -> linear sRGB."""
    fy = (lab[0] + 16.0) / 116.0
    fx, fz = fy + lab[1] / 500.0, fy - lab[2] / 200.0
    xyz = vec3(*(_lab_f_inverse(f) * w for f, w in zip((fx, fy, fz), D65_WHITE, strict=True)))
    return vec3(*_matrix(XYZ_TO_RGB, xyz))


def _colour_lab(colour, values, inverse: bool):
    space = colour.RGB_COLOURSPACES["sRGB"]
    white = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]
    if inverse:
        return colour.Lab_to_XYZ(values, white) @ np.asarray(space.matrix_XYZ_to_RGB).T
    return colour.XYZ_to_Lab(values @ np.asarray(space.matrix_RGB_to_XYZ).T, white)


COLOUR_CONVERSIONS = {
    "rgb_to_rgba": lambda colour, v: np.concatenate([v, np.ones(v.shape[:-1] + (1,))], -1),
    "rgba_to_rgb": lambda colour, v: v[..., :3],
    "srgb_to_linear": lambda colour, v: colour.cctf_decoding(v, function="sRGB"),
    "linear_to_srgb": lambda colour, v: colour.cctf_encoding(v, function="sRGB"),
    "linear_to_lab": lambda colour, v: _colour_lab(colour, v, inverse=False),
    "lab_to_linear": lambda colour, v: _colour_lab(colour, v, inverse=True),
}


def _colour_reference(name: str, key_in: str, key_out: str):
    """colour-science reference of a colour model."""
    def reference(inputs):
        import colour

        values = np.asarray(inputs[key_in], dtype=np.float64)
        return {key_out: COLOUR_CONVERSIONS[name](colour, values)}, np.all(np.isfinite(values), axis=-1)
    return reference


def colour_models() -> list[TranslationModel]:
    """RGB <-> RGBA and sRGB <-> linear <-> CIELAB, closed form (checked against colour-science)."""
    common = {"tags": ("any", "color")}
    specs = [
        ("rgb_to_rgba", RGB, RGBA, lambda c: vec4(c[0], c[1], c[2], 1.0), "opaque RGBA from RGB"),
        ("rgba_to_rgb", RGBA, RGB, lambda c: vec3(c[0], c[1], c[2]), "drop alpha"),
        ("srgb_to_linear", RGB, LINEAR_RGB, lambda c: vec3(*(srgb_decode(c[i]) for i in range(3))), "sRGB decode"),
        ("linear_to_srgb", LINEAR_RGB, RGB, lambda c: vec3(*(srgb_encode(c[i]) for i in range(3))), "sRGB encode"),
        ("linear_to_lab", LINEAR_RGB, LAB, linear_to_lab, "linear sRGB -> CIELAB D65"),
        ("lab_to_linear", LAB, LINEAR_RGB, lab_to_linear, "CIELAB D65 -> linear sRGB"),
    ]
    return [ExpressionModel(name, (src,), (dst,), fn, _colour_reference(name, src, dst), description=text, **common)
            for name, src, dst, fn, text in specs]


__all__ = ["builtin_models", "colour_models", "foaming_models", "j750_modulus_toughness_model", "j750_shore_model"]


def builtin_models() -> list[TranslationModel]:
    """Every built-in model (registered by :mod:`wfab.translation.library` on first use)."""
    return [j750_shore_model(), *foaming_models(), j750_modulus_toughness_model(), *colour_models(), *ct_models(),
            *mechanics_models()]
