"""20 — a CT scan as an object: bone from an iso-level, coloured by radiodensity.
Shows: wf.volume on a DICOM file (pydicom's CT_small.dcm), .threshold(HU) geometry, a field of the HU values.
Run: wfab info examples/20_ct_color.py ; wfab sample examples/20_ct_color.py --at -116,-137,-75.7
"""

from pydicom.data import get_testdata_file

import wfab as wf
from wfab.sampled.sources import volume

ct = volume(get_testdata_file("CT_small.dcm"))  # attribute "radiodensity" (HU), placed in DICOM patient mm
hu = ct.field("radiodensity")
bone = wf.clamp((hu - 100.0) / 900.0, 0.0, 1.0)  # 0 at soft tissue, 1 at dense bone
design = ct.threshold(100.0).with_attribute(
    "color_rgba", wf.vec4(0.55 + 0.45 * bone, 0.35 + 0.55 * bone, 0.3 + 0.5 * bone, 1.0))
