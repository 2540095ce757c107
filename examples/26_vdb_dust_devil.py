"""26 — the paper's dust-devil volume (Fig. VDB C): density mapped to sand colour and opacity, stochastic inkjet.
Shows: a procedural stand-in for the simulation VDB with the paper's 58 x 38 x 38 mm box (8.57e8 samples).
Run: wfab compile examples/26_vdb_dust_devil.py --target inkjet -o out/dust-devil --coarse
"""

import runpy
from pathlib import Path

import numpy as np

import wfab as wf

PAPER_BOX_MM = (58.0, 38.0, 38.0)
here = Path(__file__)
sampled_box = runpy.run_path(str(here.with_name("24_vdb_fire.py")))["sampled_box"]
funnel = runpy.run_path(str(here.with_name("25_vdb_tornado.py")))["funnel"]


def dust(size):
    """The tornado's funnel made squat and wide, over a skirt of dust lifted from the ground."""
    column = funnel(size, base=0.12, top=0.55, wall=0.08)

    def make(x, y, z):
        skirt = np.exp(-((z + size[2] / 2) / (0.12 * size[2])) ** 2) * np.exp(-(x**2 + y**2) / (0.18 * size[0] ** 2))
        return {"density": np.clip(column(x, y, z)["density"] + skirt, 0.0, 1.0)}
    return make


def stand_in(scale: float = 1.0) -> wf.Shape:
    """The dust devil at ``scale`` times the paper's box: ochre sand, thinner (more transparent) at the top."""
    size = tuple(scale * s for s in PAPER_BOX_MM)
    density = sampled_box(size, max(0.25, 0.5 * scale), dust(size))["density"]
    grain = wf.clamp(density.field(), 0.0, 1.0)
    return density.with_attribute("color_rgba", wf.vec4(0.78 - 0.2 * grain, 0.6 - 0.2 * grain, 0.35 - 0.15 * grain,
                                                        wf.clamp(grain, 0.0, 1.0)))


design = stand_in(scale=0.4)  # reduced for quick looks and the test suite; the benchmark uses scale 1
