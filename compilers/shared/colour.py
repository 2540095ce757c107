"""Colour maths every target shares (colour-science): sRGB <-> linear light, CIELAB (D65), CIEDE2000."""

from __future__ import annotations

import colour
import numpy as np

D65 = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]

__all__ = ["D65", "delta_e00", "linear_to_lab", "linear_to_srgb", "srgb_to_lab", "srgb_to_linear"]


def srgb_to_lab(srgb: np.ndarray) -> np.ndarray:
    """sRGB (..., 3), floats 0..1, to CIELAB (D65) via colour-science."""
    xyz = colour.sRGB_to_XYZ(np.asarray(srgb, dtype=np.float64), illuminant=D65)
    return colour.XYZ_to_Lab(xyz, illuminant=D65)


def linear_to_lab(linear_rgb: np.ndarray) -> np.ndarray:
    """Linear sRGB (..., 3) to CIELAB (D65)."""
    xyz = colour.sRGB_to_XYZ(np.asarray(linear_rgb, dtype=np.float64), illuminant=D65,
                             apply_cctf_decoding=False)
    return colour.XYZ_to_Lab(xyz, illuminant=D65)


def srgb_to_linear(srgb: np.ndarray) -> np.ndarray:
    """Decode sRGB (..., 3) to linear light with the sRGB transfer function."""
    return colour.cctf_decoding(np.asarray(srgb, dtype=np.float64), function="sRGB")


def linear_to_srgb(linear_rgb: np.ndarray) -> np.ndarray:
    """Encode linear light (..., 3) to sRGB with the sRGB transfer function."""
    return colour.cctf_encoding(np.clip(np.asarray(linear_rgb, dtype=np.float64), 0.0, 1.0),
                                function="sRGB")


def delta_e00(lab_a: np.ndarray, lab_b: np.ndarray) -> np.ndarray:
    """CIEDE2000 colour difference between two CIELAB arrays (..., 3)."""
    return colour.delta_E(lab_a, lab_b, method="CIE 2000")
