# 14 — a two-filament mixing gradient: cyan to magenta along x, through a Marlin mixing hotend (M163/M164).
# Shows: volume fractions realised as a per-move mix on one nozzle, and the same design as VeroCyan/VeroMagenta inkjet.
# Run: wfab compile examples/14_mixing_gradient.py --target mex --printer mixing_2in1 -o mix.gcode [--coarse]
"""60 x 20 x 6 mm: fractions linear from all cyan to all magenta between x = -20 and +20 mm (geometry and
fractions only, so the extrusion prints at the profile's nozzle temperature with flow 1)."""

import wfab as wf

cyan = wf.fractions(verocyan=1.0, veromagenta=0.0)
magenta = wf.fractions(verocyan=0.0, veromagenta=1.0)
design = wf.box((60, 20, 6)).with_attribute("volume_fractions", wf.linear(cyan, magenta, (-20, 0, 0), (20, 0, 0)))
