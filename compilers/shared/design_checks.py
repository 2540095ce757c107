"""Design checks every compile runs before planning (:func:`wfab.compilers.base.compile_design`): a design
that holds nothing, and meshes that are open.

* **Empty**: the design's box has no volume (an intersection of parts whose boxes do not overlap, a flat
  mesh), or a coarse probe of the design's signed distance (the numpy reference, exact for meshes) finds
  every probe cell farther from the surface than the cell reaches. Refused with :class:`EmptyDesignError`
  unless ``allow_empty``; an empty intersection inside a non-empty design is a warning (it adds nothing).
* **Open meshes**: edges that border one triangle only. A mesh that encloses no volume (a single
  triangle, a sheet) is refused with :class:`OpenMeshError` unless ``allow_open_mesh``; a closed-enough
  mesh with holes is a warning (the winding-number sign closes small holes, check the result).

Warnings are returned as sentences (the compile puts them in its notes) and raised as :class:`DesignWarning`.
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np

from wfab.design.bounds import shape_bounds
from wfab.design.geometry import root_node
from wfab.design.ir import Node
from wfab.errors import DesignError

PROBE_CELLS = 16  # per axis, over the design's box
_FLAT_MM = 1e-9
_NO_VOLUME_SHARE = 1e-6  # |enclosed volume| below this share of the mesh's box volume: encloses nothing
ALLOW_EMPTY_HINT = "pass --allow-empty (wf.compile(..., allow_empty=True)) to write the empty output anyway"
ALLOW_OPEN_HINT = "pass --allow-open-mesh (wf.compile(..., allow_open_mesh=True)) to compile it as it is"


class EmptyDesignError(DesignError):
    """The design holds no material: the output would be empty."""


class OpenMeshError(DesignError):
    """A mesh in the design is open and encloses no volume."""


class DesignWarning(UserWarning):
    """Something in the design is suspicious but compiles (an empty part, a mesh with holes)."""


def check_design(design, allow_empty: bool = False, allow_open_mesh: bool = False) -> list[str]:
    """Refuse an empty design or an open mesh that encloses nothing; returns the warnings (also warned)."""
    root = root_node(design)
    found = [*mesh_warnings(root, allow_open_mesh), *emptiness_warnings(root, allow_empty)]
    for message in found:
        warnings.warn(message, DesignWarning, stacklevel=2)
    return found


# -- empty designs -------------------------------------------------------------------------------------
def emptiness_warnings(root: Node, allow_empty: bool) -> list[str]:
    box = shape_bounds(root)
    if box is None:
        return []  # unbounded: the targets say so themselves
    empty_parts = [describe_empty_intersection(node) for node in root.walk() if node.op == "intersection"]
    empty_parts = [text for text in empty_parts if text]
    lo, hi = box
    why = ""
    if np.any(hi - lo <= _FLAT_MM):
        flat = ", ".join(axis for axis, size in zip("xyz", hi - lo, strict=True) if size <= _FLAT_MM)
        why = empty_parts[0] if empty_parts else f"its box has no thickness along {flat}"
    else:
        why = probe_says_empty(root, lo, hi)
    if not why:
        return [f"{text}; it adds nothing to the design" for text in empty_parts]
    message = f"the design is empty: {why}"
    if allow_empty:
        return [f"{message} (written as asked)"]
    raise EmptyDesignError(message, root.label(), f"check the placement of the parts; {ALLOW_EMPTY_HINT}")


def describe_empty_intersection(node: Node) -> str:
    """Why an intersection is empty (its parts' boxes do not overlap), or "" when they do."""
    boxes = [(child, shape_bounds(child)) for child in node.children[:node.static[0]]]
    bounded = [(child, box) for child, box in boxes if box is not None]
    for (a, box_a), (b, box_b) in itertools.combinations(bounded, 2):
        gap = np.maximum(box_a[0] - box_b[1], box_b[0] - box_a[1])
        if np.any(gap >= -_FLAT_MM):
            axis = int(np.argmax(gap))
            return (f"the intersection {node.label()} is empty: the boxes of {a.label()} and {b.label()} do not "
                    f"overlap ({gap[axis]:.3g} mm apart along {'xyz'[axis]})")
    return ""


def probe_says_empty(root: Node, lo: np.ndarray, hi: np.ndarray) -> str:
    """Sample the signed distance at the centres of a coarse grid of cells over the box; the design is empty
    when every centre is outside by more than its cell's half diagonal (signed distances are lower bounds
    of the distance, so no cell holds an inside point). "" when something may be inside."""
    from wfab.analysis.reference import evaluate

    cell = (hi - lo) / PROBE_CELLS
    axes = [lo[a] + cell[a] * (np.arange(PROBE_CELLS) + 0.5) for a in range(3)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    try:
        sdf = evaluate(root, points, [])[0]
    except Exception:  # noqa: BLE001 - an op without a numpy twin: no probe, the targets compile as before
        return ""
    reach = 0.5 * float(np.linalg.norm(cell))
    nearest = float(np.min(sdf))
    if not np.all(np.isfinite(sdf)) or nearest <= reach:
        return ""
    return (f"no point of its box {np.round(lo, 3).tolist()}..{np.round(hi, 3).tolist()} mm is inside (probed on "
            f"{PROBE_CELLS}^3 cells; the surface is nowhere nearer than {nearest:.3g} mm)")


# -- open meshes ---------------------------------------------------------------------------------------
def mesh_warnings(root: Node, allow_open_mesh: bool) -> list[str]:
    from wfab.sampled.op import data_for

    found = []
    for node in root.walk():
        if node.op != "sampled" or node.static[0] != "mesh":
            continue
        mesh = data_for(node.static[2], node)
        openness = describe_open_mesh(mesh.vertices, mesh.faces)
        if not openness:
            continue
        name = mesh.source or node.label()
        if not encloses_volume(mesh.vertices, mesh.faces):
            message = f"the mesh {name} is open and encloses no volume: {openness}"
            if allow_open_mesh:
                found.append(f"{message} (compiled as asked)")
                continue
            raise OpenMeshError(message, node.label(), "export a closed (watertight) mesh or close it (MeshLab, "
                                f"trimesh.repair.fill_holes); {ALLOW_OPEN_HINT}")
        kind = "has holes" if "one triangle only" in openness else "is not manifold"
        found.append(f"the mesh {name} {kind}: {openness}; the winding-number sign closes small holes and "
                     "counts overlaps once, check the result or repair the mesh")
    return found


def describe_open_mesh(vertices: np.ndarray, faces: np.ndarray) -> str:
    """Open edges of a triangle mesh as a phrase ("" when every edge borders exactly two triangles)."""
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges[:, 0] * (int(faces.max(initial=0)) + 1) + edges[:, 1], return_counts=True)
    open_edges, crowded = int(np.sum(counts == 1)), int(np.sum(counts > 2))
    if open_edges == 0 and crowded == 0:
        return ""
    parts = [f"{open_edges} of its {len(counts)} edges border one triangle only"] if open_edges else []
    if crowded:
        parts.append(f"{crowded} edges border more than two")
    return f"{', '.join(parts)} ({len(faces)} triangle{'s' if len(faces) != 1 else ''})"


def encloses_volume(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Whether the triangles enclose a volume: the divergence-theorem volume against the mesh's box."""
    v = np.asarray(vertices, np.float64)
    tri = v[np.asarray(faces, np.int64).reshape(-1, 3)]
    extent = np.ptp(v, axis=0) if len(v) else np.zeros(3)
    box_volume = float(np.prod(extent))
    if box_volume <= 0.0:
        return False
    centre = v.mean(axis=0)
    a, b, c = (tri[:, n] - centre for n in range(3))
    volume = abs(float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum())) / 6.0
    return volume > _NO_VOLUME_SHARE * box_volume
