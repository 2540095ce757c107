"""25 — the paper's tornado volume (Fig. VDB B): a density grid mapped to colour and opacity, stochastic inkjet.
Shows: a procedural stand-in for the simulation VDB with the paper's 49 x 33 x 34 mm box (5.79e8 samples).
Run: wfab compile examples/25_vdb_tornado.py --target inkjet -o out/tornado --coarse
"""

import runpy
from pathlib import Path

import numpy as np

import wfab as wf

PAPER_BOX_MM = (49.0, 33.0, 34.0)
sampled_box = runpy.run_path(str(Path(__file__).with_name("24_vdb_fire.py")))["sampled_box"]


def funnel(size, base: float = 0.08, top: float = 0.45, wall: float = 0.05):
    """A hollow, twisting funnel: radius grows from ``base`` to ``top`` of the box height, a dense wall."""
    def make(x, y, z):
        height = (z + size[2] / 2) / size[2]
        lean = 0.15 * size[0] * np.sin(np.pi * height)
        radius = size[1] * (base + (top - base) * height**1.5)
        distance = np.hypot(x - lean, y) - radius
        swirl = 0.6 + 0.4 * np.sin(3.0 * np.arctan2(y, x - lean) + 12.0 * height)
        return {"density": np.exp(-(distance**2) / (2 * (wall * size[1] + 0.3 * radius) ** 2)) * swirl}
    return make


def stand_in(scale: float = 1.0) -> wf.Shape:
    """The tornado at ``scale`` times the paper's box: grey-brown debris, opacity following density."""
    size = tuple(scale * s for s in PAPER_BOX_MM)
    density = sampled_box(size, max(0.25, 0.5 * scale), funnel(size))["density"]
    shade = wf.clamp(density.field(), 0.0, 1.0)
    return density.with_attribute("color_rgba", wf.vec4(0.55 - 0.3 * shade, 0.5 - 0.3 * shade, 0.45 - 0.3 * shade,
                                                        wf.clamp(1.2 * shade, 0.0, 1.0)))


design = stand_in(scale=0.45)  # reduced for quick looks and the test suite; the benchmark uses scale 1
