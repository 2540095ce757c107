# 03 — the paper's Fig. 2: one attribute evaluator per panel, all as colour on 12 mm cubes in a row.
# Shows: Cartesian (a, b), spherical (c), distance-to-boundary D (d), periodic (e), sampled (f), cylindrical (g)
# and a stepped Cartesian recipe (h). Run: python examples/03_attribute_showcase.py [--coarse]
"""Eight 12 mm panels, 3 mm apart along x; every panel carries ``color_rgba`` from a different kind of field.

Panel (f) is sampled: a 16^3 procedural radiodensity-like grid (a bright core in a dim shell) interpolated by
``wf.volume``; example 20 does the same with a real CT file (pydicom's CT_small.dcm).
"""

import sys
from pathlib import Path

import numpy as np

import wfab as wf

SIDE, GAP = 12.0, 3.0
RED, BLUE, WHITE = wf.vec4(0.9, 0.1, 0.1, 1.0), wf.vec4(0.1, 0.2, 0.9, 1.0), wf.vec4(1.0, 1.0, 1.0, 1.0)


def sampled_panel() -> wf.Field:
    """(f): a procedural 16^3 grid over the panel, read back through trilinear interpolation."""
    axis = np.linspace(-SIDE / 2, SIDE / 2, 16)
    z, y, x = np.meshgrid(axis, axis, axis, indexing="ij")
    density = np.exp(-(x**2 + y**2 + z**2) / 15.0) + 0.3 * np.exp(-((np.hypot(x, y) - 4.0) ** 2) / 2.0)
    grid = wf.volume(density.astype(np.float32), attribute="density", spacing=float(axis[1] - axis[0]),
                     origin=(float(axis[0]),) * 3)
    level = wf.clamp(grid.field(), 0.0, 1.0)
    return wf.vec4(level, 0.4 * level, 1.0 - level, 1.0)


def panels() -> list[tuple[str, wf.Field]]:
    """(label, colour field in the panel's own frame, centred at the origin)."""
    half = SIDE / 2
    return [
        ("a cartesian x", wf.linear(RED, BLUE, (-half, 0, 0), (half, 0, 0))),
        ("b cartesian z", wf.linear(WHITE, RED, (0, 0, -half), (0, 0, half))),
        ("c spherical", wf.spherical(WHITE, BLUE, radius=half * 1.5)),
        ("d boundary distance", wf.lerp(RED, WHITE, wf.clamp(-wf.D / 4.0, 0.0, 1.0))),
        ("e periodic", wf.periodic(RED, WHITE, period=3.0, axis=(1, 1, 0))),
        ("f sampled", sampled_panel()),
        ("g cylindrical", wf.cylindrical(RED, BLUE)),
        ("h stepped recipe", wf.where(wf.X < 0.0, BLUE, WHITE)),
    ]


def showcase() -> wf.Shape:
    """The panels side by side, each translated after its field is attached (fields move with the body)."""
    bodies = []
    for index, (label, color) in enumerate(panels()):
        body = wf.box((SIDE, SIDE, SIDE)).with_attribute("color_rgba", color).named(label)
        bodies.append(body.translate(((index - 3.5) * (SIDE + GAP), 0.0, 0.0)))
    return wf.union(*bodies)


design = showcase()


def main(coarse: bool = False) -> None:
    """Compile the row to colour inkjet slices and print the colour fidelity report's mean ΔE00."""
    out = Path("prints") / "showcase"
    manifest = wf.compile(design, "inkjet", out, coarse=coarse, gcvf=False, force=True)
    fidelity = manifest.data["color_fidelity"]
    data = manifest.data
    print(f"wrote {out} ({data['voxels']['grid']:.3g} voxels) in {data['timings']['total_wall_s']:.1f} s"
          f", mean dE00 {fidelity['delta_e00_mean']:.2f} after a {fidelity['sigma_px'][0]:g} px blur")


if __name__ == "__main__":
    main(coarse="--coarse" in sys.argv)
