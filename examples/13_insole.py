# 13 — the paper's insole (290 x 105 x 31 mm): 65 A heel, 85 A arch and lateral midfoot, 75 A elsewhere, smooth.
# Shows: one Shore-hardness design cross-compiled to foaming-TPU extrusion (temperature + flow) and to inkjet.
# Run: wfab compile examples/13_insole.py --target mex --workflow foaming-tpu -o insole.gcode
"""A cupped insole: a foot-shaped prism with a scooped top, Shore A field blended between three zones."""

import wfab as wf

HEIGHT = 31.0
TALL = 3 * HEIGHT  # the outline is blended in plan only: tall parts, smooth union, then cut to height
heel = wf.cylinder(34.0, TALL).translate((-111.0, -4.0, 0.0))
forefoot = wf.cylinder(52.5, TALL).translate((92.0, 0.0, 0.0))
midfoot = wf.box((130.0, 62.0, TALL)).translate((-15.0, -10.0, 0.0))
footprint = wf.union(heel, forefoot, midfoot, k=25.0) & wf.box((400.0, 200.0, HEIGHT))
cup = wf.ellipsoid((175.0, 44.0, 23.5)).translate((-40.0, -2.0, HEIGHT / 2 + 8.0))
toe_drop = wf.box((140.0, 130.0, HEIGHT)).translate((115.0, 0.0, HEIGHT / 2 - 4.0))
body = footprint - cup - toe_drop


def _zone(cx: float, cy: float, inner: float, outer: float) -> wf.Field:
    """1 within ``inner`` mm of (cx, cy), 0 beyond ``outer``, smooth in between."""
    distance = wf.sqrt((wf.X - cx) ** 2 + (wf.Y - cy) ** 2)
    return 1.0 - wf.smoothstep(inner, outer, distance)


heel_zone = _zone(-111.0, -4.0, 22.0, 48.0)
arch_zone = wf.max(_zone(-20.0, 22.0, 14.0, 38.0), _zone(10.0, -30.0, 10.0, 30.0))
shore = 75.0 - 10.0 * heel_zone + 10.0 * arch_zone
design = body.with_attribute("shore_hardness", shore)
