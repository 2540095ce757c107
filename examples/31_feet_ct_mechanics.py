"""31 — the paper's paired-feet CT to mechanics (Fig. feet C): HU -> modulus + toughness -> J750 fractions.
Shows: example 30's scan (the same procedural stand-in, 159 x 131 x 169 mm, 3.66e10 samples) lowered through
a tissue mapping and the resolver's j750_modulus_toughness table: rigid bones, soft skin and heel pad.
"""

import runpy
from pathlib import Path

import wfab as wf

ct_volume = runpy.run_path(str(Path(__file__).with_name("30_feet_ct_color.py")))["ct_volume"]


def stand_in(scale: float = 1.0) -> wf.Shape:
    """The scan's soft tissue and bone (HU above -300) as geometry, stiffness rising with radiodensity."""
    ct = ct_volume(scale)
    stiffness = wf.clamp((ct.field() - 100.0) / 900.0, 0.0, 1.0)  # 0 for skin and fat, 1 for cortical bone
    return (ct.threshold(-300.0)
            .with_attribute("modulus", wf.pow(10.0, 1.0 + stiffness))   # 10 -> 100 MPa
            .with_attribute("toughness", 1.0 + stiffness))              # 1 -> 2 MJ/m^3


design = stand_in(scale=0.125)  # reduced for quick looks and the test suite; the benchmark uses scale 1
workflow = "j750"
