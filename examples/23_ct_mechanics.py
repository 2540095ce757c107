"""23 — a CT scan to a multi-material mechanical print: radiodensity -> modulus + toughness -> J750 fractions.
Shows: a user-level tissue mapping (HU → targets inside the J750's reachable range), then the resolver's
j750_modulus_toughness table lowering it to Agilus30 / Vero / liquid.
Run: wfab compile examples/23_ct_mechanics.py --target inkjet --workflow j750 -o out/ct --coarse
"""

from pydicom.data import get_testdata_file

import wfab as wf
from wfab.sampled.sources import volume

ct = volume(get_testdata_file("CT_small.dcm"))  # HU, in DICOM patient mm
hu = ct.field("radiodensity")
stiffness = wf.clamp((hu - 100.0) / 900.0, 0.0, 1.0)  # 0 at the soft-tissue edge, 1 at dense bone
design = (ct.threshold(100.0)
          .with_attribute("modulus", wf.pow(10.0, 1.0 + stiffness))   # 10 -> 100 MPa
          .with_attribute("toughness", 1.0 + stiffness))              # 1 -> 2 MJ/m^3

workflow = "j750"  # radiodensity could also go straight to RadioMatrix fractions; this picks the J750 route
