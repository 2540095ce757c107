"""Colour maths every target shares (colour-science): sRGB <-> linear light, CIELAB (D65), CIEDE2000.

colour-science takes over a second to import, so it is imported on first use, not when a compiler registers
(``wfab --help`` and every CLI start would pay for it).
"""

from __future__ import annotations

import functools
from types import ModuleType

import numpy as np

D65 = np.array([0.3127, 0.3290])  # CIE 1931 2° D65 chromaticity, as colour-science's CCS_ILLUMINANTS gives it


@functools.cache
def _colour() -> ModuleType:
    import colour  # deferred: see the module docstring

    return colour


__all__ = ["D65", "delta_e00", "linear_to_lab", "linear_to_srgb", "srgb_to_lab", "srgb_to_linear"]


def srgb_to_lab(srgb: np.ndarray) -> np.ndarray:
    """sRGB (..., 3), floats 0..1, to CIELAB (D65) via colour-science."""
    xyz = _colour().sRGB_to_XYZ(np.asarray(srgb, dtype=np.float64), illuminant=D65)
    return _colour().XYZ_to_Lab(xyz, illuminant=D65)


def linear_to_lab(linear_rgb: np.ndarray) -> np.ndarray:
    """Linear sRGB (..., 3) to CIELAB (D65)."""
    xyz = _colour().sRGB_to_XYZ(np.asarray(linear_rgb, dtype=np.float64), illuminant=D65,
                                     apply_cctf_decoding=False)
    return _colour().XYZ_to_Lab(xyz, illuminant=D65)


def srgb_to_linear(srgb: np.ndarray) -> np.ndarray:
    """Decode sRGB (..., 3) to linear light with the sRGB transfer function."""
    return _colour().cctf_decoding(np.asarray(srgb, dtype=np.float64), function="sRGB")


def linear_to_srgb(linear_rgb: np.ndarray) -> np.ndarray:
    """Encode linear light (..., 3) to sRGB with the sRGB transfer function."""
    return _colour().cctf_encoding(np.clip(np.asarray(linear_rgb, dtype=np.float64), 0.0, 1.0),
                                        function="sRGB")


def delta_e00(lab_a: np.ndarray, lab_b: np.ndarray) -> np.ndarray:
    """CIEDE2000 colour difference between two CIELAB arrays (..., 3)."""
    return _colour().delta_E(lab_a, lab_b, method="CIE 2000")
