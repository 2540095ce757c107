"""30 — the paper's paired-feet CT to colour (Fig. feet B): radiodensity over 159 x 131 x 169 mm mapped to RGBA.
Shows: a procedural stand-in for the patient scan (which cannot ship) — two feet and ankles with skin, fat,
tibia, heel and metatarsal bones in Hounsfield units — with the paper's box (3.66e10 samples). Example 31 prints it.
"""

import runpy
from pathlib import Path

import numpy as np

import wfab as wf

PAPER_BOX_MM = (159.0, 131.0, 169.0)
sampled_box = runpy.run_path(str(Path(__file__).with_name("24_vdb_fire.py")))["sampled_box"]


def one_foot(x, y, z, size):
    """HU of one foot centred at x = 0: an ankle column up z, a sole along +y, bones inside (air -1000)."""
    height = z + size[2] / 2
    ankle = (x / (0.11 * size[0])) ** 2 + ((y + 0.25 * size[1]) / (0.14 * size[1])) ** 2 < 1.0
    sole = (((x / (0.2 * size[0])) ** 2 + (y / (0.5 * size[1])) ** 2 < 1.0)
            & (height < 0.25 * size[2] * (1.0 - 0.6 * (y / size[1] + 0.5))))
    hu = np.where((ankle & (height < 0.98 * size[2])) | sole, -80.0 + 120.0 * (height > 3.0), -1000.0)  # fat, skin
    tibia = np.hypot(x, y + 0.25 * size[1]) < 0.035 * size[0]
    heel = np.sqrt(x**2 + (y + 0.3 * size[1]) ** 2 + (height - 0.1 * size[2]) ** 2) < 0.07 * size[1]
    rays = (np.abs(((x / (0.07 * size[0]) + 2.5) % 1.0) - 0.5) < 0.18) & (np.abs(x) < 0.15 * size[0]) \
        & (y > -0.05 * size[1]) & (y < 0.42 * size[1]) & (np.abs(height - 0.06 * size[2]) < 0.02 * size[2])
    return np.where(tibia | heel | rays, 1100.0, hu)


def feet(size):
    """Two feet side by side along x (left foot mirrored), as {"radiodensity": HU}."""
    def make(x, y, z):
        offset = 0.25 * size[0]
        return {"radiodensity": np.maximum(one_foot(x - offset, y, z, size), one_foot(-(x + offset), y, z, size))}
    return make


def ct_volume(scale: float = 1.0):
    """The sampled radiodensity at ``scale`` times the paper's box."""
    size = tuple(scale * s for s in PAPER_BOX_MM)
    return sampled_box(size, max(0.5, scale), feet(size))["radiodensity"]


def stand_in(scale: float = 1.0) -> wf.Shape:
    """Skin-toned soft tissue, ivory bone, clear air: the scan's box as the print's box."""
    ct = ct_volume(scale)
    hu = ct.field()
    bone = wf.clamp((hu - 100.0) / 900.0, 0.0, 1.0)
    alpha = wf.where(hu < -500.0, 0.0, 0.08 + 0.92 * bone)
    return ct.with_attribute("color_rgba", wf.vec4(0.85 + 0.1 * bone, 0.6 + 0.3 * bone, 0.5 + 0.35 * bone, alpha))


design = stand_in(scale=0.125)  # reduced for quick looks and the test suite; the benchmark uses scale 1
