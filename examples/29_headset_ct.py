"""29 — the paper's headset CT (Fig. Vision Pro): normalised radiodensity mapped to colour and opacity.
Shows: a procedural stand-in for the industrial scan (which cannot ship) — visor shell, lenses, circuit boards,
wires, a motor and lead screw — with the paper's 183 x 95 x 178 mm box (3.20e10 samples). Run: wfab compile.
"""

import runpy
from pathlib import Path

import numpy as np

import wfab as wf

PAPER_BOX_MM = (183.0, 95.0, 178.0)
sampled_box = runpy.run_path(str(Path(__file__).with_name("24_vdb_fire.py")))["sampled_box"]


def headset(size):
    """Radiodensity normalised to [0, 1]: air 0, plastic 0.2, glass 0.5, boards 0.7, copper and steel 1."""
    def make(x, y, z):
        u, v, w = x / size[0], y / size[1], z / size[2]  # each in [-0.5, 0.5]
        shell = np.abs(np.sqrt((u / 0.48) ** 2 + (w / 0.3) ** 2) - 0.9) < 0.05
        value = np.where(shell & (np.abs(v) < 0.45), 0.2, 0.0)
        lenses = (np.hypot(np.abs(u) - 0.22, w) < 0.12) & (np.abs(v + 0.25) < 0.06)
        value = np.where(lenses, 0.5, value)
        boards = (np.abs(u) < 0.38) & (np.abs(w - 0.12) < 0.08) & (np.abs(v) < 0.01)
        value = np.where(boards, 0.7, value)
        wires = (np.abs(v - 0.15) < 0.01) & (np.abs(w - 0.2 - 0.05 * np.sin(20 * u)) < 0.008) & (np.abs(u) < 0.45)
        screw = (np.hypot(v - 0.05, w + 0.05) < 0.015) & (np.abs(u) < 0.2)
        motor = np.hypot(v - 0.05, w + 0.05) < 0.05
        return {"radiodensity": np.where(wires | screw | (motor & (np.abs(u - 0.25) < 0.04)), 1.0, value)}
    return make


def stand_in(scale: float = 1.0) -> wf.Shape:
    """The headset at ``scale`` times the paper's box: grey plastic, blue glass, green boards, copper metal."""
    size = tuple(scale * s for s in PAPER_BOX_MM)
    ct = sampled_box(size, max(0.5, scale), headset(size))["radiodensity"]
    level = wf.clamp(ct.field(), 0.0, 1.0)
    red = wf.where(level > 0.85, 0.85, wf.where(level > 0.6, 0.1, 0.6 - 0.5 * level))
    green = wf.where(level > 0.85, 0.45, wf.where(level > 0.6, 0.6, 0.6 - 0.2 * level))
    blue = wf.where(level > 0.85, 0.2, wf.where(level > 0.6, 0.2, 0.6 + 0.4 * level))
    return ct.with_attribute("color_rgba", wf.vec4(red, green, blue, wf.clamp(2.0 * level - 0.2, 0.0, 1.0)))


design = stand_in(scale=0.125)  # reduced for quick looks and the test suite; the benchmark uses scale 1
