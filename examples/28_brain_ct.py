"""28 — the paper's brain CT (Fig. brain): radiodensity sampled over a 154 x 111 x 110 mm head, mapped to RGBA.
Shows: a procedural stand-in for the patient scan (which cannot ship) — skull, brain, ventricles and a tumour
with an enhancing rim, in Hounsfield units — with the paper's box (1.95e10 samples). Run: [--coarse] via wfab.
"""

import runpy
from pathlib import Path

import numpy as np

import wfab as wf

PAPER_BOX_MM = (154.0, 111.0, 110.0)
sampled_box = runpy.run_path(str(Path(__file__).with_name("24_vdb_fire.py")))["sampled_box"]


def head(size):
    """HU of a head along x: air -1000, skull 1000, brain 35, ventricles 5, tumour 60 with an 80 HU rim."""
    def make(x, y, z):
        a, b, c = 0.48 * size[0], 0.48 * size[1], 0.48 * size[2]
        r = np.sqrt((x / a) ** 2 + (y / b) ** 2 + (z / c) ** 2)
        hu = np.where(r < 1.0, 1000.0, -1000.0)
        hu = np.where(r < 0.92, 35.0 + 8.0 * np.sin(x / 3.0) * np.sin(z / 4.0), hu)  # grey/white texture
        ventricles = ((np.abs(y) - 0.08 * size[1]) / (0.05 * size[1])) ** 2 + (x / (0.2 * size[0])) ** 2 \
            + (z / (0.12 * size[2])) ** 2 < 1.0
        hu = np.where(ventricles, 5.0, hu)
        tumour = np.sqrt((x - 0.2 * size[0]) ** 2 + (y + 0.18 * size[1]) ** 2 + (z - 0.1 * size[2]) ** 2)
        hu = np.where(tumour < 0.09 * size[2], 60.0, hu)
        return {"radiodensity": np.where(np.abs(tumour - 0.09 * size[2]) < 1.5, 80.0, hu)}
    return make


def stand_in(scale: float = 1.0) -> wf.Shape:
    """The head at ``scale`` times the paper's box: clear air, translucent bone, tissue coloured by HU."""
    size = tuple(scale * s for s in PAPER_BOX_MM)
    ct = sampled_box(size, max(0.5, scale), head(size))["radiodensity"]
    hu = ct.field()
    tissue = wf.clamp((hu - 0.0) / 80.0, 0.0, 1.0)  # 0 at CSF, 1 at the tumour rim
    bone = wf.clamp((hu - 200.0) / 800.0, 0.0, 1.0)
    alpha = wf.where(hu < -500.0, 0.0, wf.where(hu > 200.0, 0.15 + 0.2 * bone, 0.05 + 0.9 * tissue * tissue))
    return ct.with_attribute("color_rgba", wf.vec4(0.9 * tissue + bone * 0.1, 0.7 - 0.5 * tissue + 0.3 * bone,
                                                   0.6 - 0.5 * tissue + 0.4 * bone, alpha))


design = stand_in(scale=0.15)  # reduced for quick looks and the test suite; the benchmark uses scale 1
