"""27 — the paper's explosion sequence (Fig. VDB E): five frames of density and temperature side by side, to RGBA.
Shows: a procedural stand-in for the simulation VDBs with the paper's 157 x 30 x 25 mm box (1.20e9 samples).
Run: wfab compile examples/27_vdb_explosion.py --target inkjet -o out/explosion --coarse
"""

import runpy
from pathlib import Path

import numpy as np

import wfab as wf

PAPER_BOX_MM = (157.0, 30.0, 25.0)
FRAMES = 5
fire = runpy.run_path(str(Path(__file__).with_name("24_vdb_fire.py")))


def fireballs(size):
    """Frame k (left to right) is a fireball of growing radius, hot and dense early, cooler and smokier later."""
    def make(x, y, z):
        density, temperature = np.zeros_like(x), np.full_like(x, 300.0)
        for k in range(FRAMES):
            t = (k + 1) / FRAMES
            centre = (k + 0.5) / FRAMES * size[0] - size[0] / 2
            radius = (0.15 + 0.3 * t) * size[2]
            r = np.sqrt((x - centre) ** 2 + y**2 + (z + (0.3 - 0.3 * t) * size[2] / 2) ** 2)
            puff = np.exp(-((r / radius) ** 4)) * (0.8 + 0.2 * np.sin(9.0 * np.arctan2(z, x - centre)))
            density = np.maximum(density, puff)
            temperature = np.maximum(temperature, 300.0 + 1500.0 * (1.0 - t) * puff)
        return {"density": density, "temperature": temperature}
    return make


def stand_in(scale: float = 1.0) -> wf.Shape:
    """The sequence at ``scale`` times the paper's box: fire's blackbody ramp, opacity from density."""
    size = tuple(scale * s for s in PAPER_BOX_MM)
    grids = fire["sampled_box"](size, max(0.5, scale), fireballs(size))
    heat = (grids["temperature"].field() - 300.0) / 1500.0
    return grids["density"].with_attribute("color_rgba", fire["blackbody"](heat, 1.3 * grids["density"].field()))


design = stand_in(scale=0.35)  # reduced for quick looks and the test suite; the benchmark uses scale 1
