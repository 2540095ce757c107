"""24 — the paper's fire volume (Fig. VDB A): density and temperature grids mapped to RGBA, stochastic inkjet.
Shows: a procedural stand-in for the simulation VDB (which cannot ship) with the paper's 100 x 42 x 43 mm box.
Run: wfab compile examples/24_vdb_fire.py --target inkjet -o out/fire --coarse ; bench/paper_table.py --rows fire
"""

import numpy as np

import wfab as wf
from wfab.sampled.sources import volume

PAPER_BOX_MM = (100.0, 42.0, 43.0)  # 1.86e9 samples on the J750's 600 x 300 dpi x 27 um grid


def sampled_box(size, pitch: float, make) -> dict:
    """Volumes filling the box ``size`` (mm, centred): ``make(x, y, z)`` returns {attribute: array [x, y, z]}.

    The grid has cells of about ``pitch`` mm whose outer faces are the box, so the volume's bounds are ``size``.
    """
    counts = [max(2, int(round(extent / pitch))) for extent in size]
    axes = [(np.arange(n) + 0.5) * (extent / n) - extent / 2 for extent, n in zip(size, counts, strict=True)]
    spacing = tuple(float(extent / n) for extent, n in zip(size, counts, strict=True))
    origin = tuple(float(axis[0]) for axis in axes)
    arrays = make(*np.meshgrid(*axes, indexing="ij"))
    return {name: volume(np.ascontiguousarray(array.transpose(2, 1, 0), dtype=np.float32), attribute=name,
                         spacing=spacing, origin=origin) for name, array in arrays.items()}


def blackbody(heat: wf.Field, alpha: wf.Field) -> wf.Field:
    """A red -> orange -> yellow -> white ramp of ``heat`` in [0, 1], with opacity ``alpha``."""
    ramp = wf.clamp(heat, 0.0, 1.0)
    return wf.vec4(wf.clamp(2.5 * ramp, 0.0, 1.0), wf.clamp(2.0 * ramp - 0.5, 0.0, 1.0),
                   wf.clamp(3.0 * ramp - 2.0, 0.0, 1.0), wf.clamp(alpha, 0.0, 1.0))


def flame(size):
    """Density and temperature (K) of a wind-swept flame sheet along x, as functions of cell centres."""
    def make(x, y, z):
        height = (z + size[2] / 2) / size[2]  # 0 at the base, 1 at the top
        sway = 0.18 * size[1] * np.sin(2 * np.pi * (x / size[0] * 2.0 + height))
        width = 0.32 * size[1] * (1.0 - 0.7 * height)
        sheet = np.exp(-((y - sway) ** 2) / (2 * width**2)) * np.clip(1.2 - height, 0.0, 1.0)
        tongues = 0.5 + 0.5 * np.sin(2 * np.pi * (5.0 * x / size[0] - 1.5 * height)) ** 2
        return {"density": sheet * tongues * (np.abs(x) < 0.48 * size[0]),
                "temperature": 300.0 + 1200.0 * sheet * np.exp(-2.5 * height)}
    return make


def stand_in(scale: float = 1.0) -> wf.Shape:
    """The fire at ``scale`` times the paper's box (1 in the benchmark): colour from temperature, alpha from density."""
    size = tuple(scale * s for s in PAPER_BOX_MM)
    grids = sampled_box(size, max(0.5, scale), flame(size))
    heat = (grids["temperature"].field() - 300.0) / 1200.0
    return grids["density"].with_attribute("color_rgba", blackbody(heat, 1.5 * grids["density"].field()))


design = stand_in(scale=0.3)  # 0.3 scale for quick looks and the test suite; the benchmark uses scale 1
