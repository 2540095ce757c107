# 11 — a tensile dog-bone whose regions carry different attributes: tabs as fractions, gauge as mechanics.
# Shows: region-wise resolution — the gauge's modulus + toughness go through the J750 table, the tabs keep
# their authored Vero; everything ends up as fractions over (agilus30, liquid, vero). Run: [--coarse]
"""Dog-bone specimen (mm): 60 x 10 x 4 gauge (E = 10 MPa, toughness 1 MJ/m3), 25 x 20 x 4 rigid tabs."""

import sys

import numpy as np

import wfab as wf

gauge = wf.box((60, 10, 4)).with_attribute("modulus", 10.0).with_attribute("toughness", 1.0).named("gauge")
tabs = [wf.box((25, 20, 4)).translate((dx, 0, 0)).with_attribute("volume_fractions", wf.fractions(vero=1.0))
        .named(name) for dx, name in ((-40, "left_tab"), (40, "right_tab"))]
design = wf.union(tabs[0], gauge, tabs[1], k=1.0)


def main(coarse: bool = False) -> None:
    """Print the chain per region and the fractions along the specimen's axis."""
    from wfab.translation.resolver import explain_chain, resolve

    print(explain_chain(design, {"volume_fractions"}, "j750"))
    resolved = resolve(design, {"volume_fractions"}, "j750")
    count = 5 if coarse else 13
    points = np.stack([np.linspace(-50, 50, count), np.zeros(count), np.zeros(count)], -1)
    result = wf.sample(resolved, points, ["volume_fractions"])
    print("   x mm  " + "  ".join(result.materials["volume_fractions"]))
    for x, row in zip(points[:, 0], result.values["volume_fractions"], strict=True):
        print(f"{x:7.1f}  " + "  ".join(f"{v:6.3f}" for v in row))


if __name__ == "__main__":
    main(coarse="--coarse" in sys.argv)
