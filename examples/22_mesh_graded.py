"""22 — a triangle mesh with a graded attribute: soft skin, stiff core.
Shows: wf.mesh (exact signed distance through a Warp BVH), a field of wf.D (depth below the surface).
Run: wfab info examples/22_mesh_graded.py ; wfab sample examples/22_mesh_graded.py --at 0,0,0
"""

import trimesh

import wfab as wf
from wfab.sampled.sources import mesh

part = mesh(trimesh.creation.capsule(height=30.0, radius=8.0, count=[24, 24]))  # any STL/OBJ/PLY/3MF/GLB path too
design = part.with_attribute("shore_hardness", wf.clamp(45.0 - 8.0 * wf.D, 45.0, 85.0))  # D < 0 inside
