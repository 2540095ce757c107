"""Attribute keys the built-in translation models read and write, and the sRGB encoding they share."""

from __future__ import annotations

from wfab.design.fields import Field, max_, pow_, where

FRACTIONS = "volume_fractions:fractions"
SHORE = "shore_hardness:scalar"
TEMPERATURE, FLOW, DENSITY = "temperature:scalar", "flow_rate:scalar", "density:scalar"
MODULUS, TOUGHNESS, HU = "modulus:scalar", "toughness:scalar", "radiodensity:scalar"
RGB, RGBA = "color_rgb:vec3", "color_rgba:rgba"
LINEAR_RGB, LAB = "color_linear_rgb:vec3", "color_lab:vec3"


def srgb_encode(value: Field) -> Field:
    """sRGB transfer function, linear -> encoded."""
    return where(value <= 0.0031308, value * 12.92, 1.055 * pow_(max_(value, 0.0), 1.0 / 2.4) - 0.055)
