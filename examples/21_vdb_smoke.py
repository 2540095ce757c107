"""21 — a smoke/fire volume: density and temperature grids mapped to RGBA.
Shows: several sampled attributes on one box (as the grids of one OpenVDB/NanoVDB file would give), fields of them.
Run: wfab info examples/21_vdb_smoke.py ; (from a file: wf.volume("smoke.vdb") gives one attribute per grid)
"""

import numpy as np

import wfab as wf
from wfab.sampled.sources import volume

n, pitch = 24, 1.0  # --coarse size: 24^3 voxels of 1 mm
axis = (np.arange(n) - (n - 1) / 2) * pitch
z, y, x = np.meshgrid(axis, axis, axis, indexing="ij")
plume = np.exp(-(x**2 + y**2) / (2 * (3 + 0.3 * (z + 12)) ** 2))
density = volume((plume * (z > -11)).astype(np.float32), attribute="density", spacing=pitch, origin=(axis[0],) * 3)
temperature = volume((300 + 900 * plume * np.exp(-(z + 12) / 10)).astype(np.float32), attribute="temperature",
                     spacing=pitch, origin=(axis[0],) * 3)
heat = wf.clamp((temperature.field() - 300.0) / 900.0, 0.0, 1.0)  # blackbody-like ramp: red, orange, yellow
design = density.with_attribute("temperature", temperature.field()).with_attribute(
    "color_rgba", wf.vec4(wf.clamp(2.0 * heat, 0.0, 1.0), wf.clamp(2.0 * heat - 0.6, 0.0, 1.0),
                          wf.clamp(3.0 * heat - 2.0, 0.0, 1.0), wf.clamp(density.field(), 0.0, 1.0)))
