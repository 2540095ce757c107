"""The ``lattice`` geometry op: a family's lattice whose cell size, thickness and level are fields.

``Node("lattice", (family, mode, points, cell_kind, inputs), (ox, oy, oz, skin), (body, cell, thickness, level))``:
the lattice of ``family`` in ``mode`` (``sheet``, ``network`` or ``struts``) inside ``body``, with a solid skin
``skin`` mm thick (0: trimmed only). ``cell`` is a field of x, y, z (``cell_kind`` ``uniform`` when it is
constant, ``graded`` otherwise: see :mod:`wfab.lattices.cellmap`, ``points`` quadrature nodes, origin ``o``);
``thickness`` (wall or strut thickness, mm) and ``level`` (the iso-value of ``f``) are fields of x, y, z and
of ``D``, the body's signed distance, so a skin can be graded, and of the body's scalar attributes named in
``inputs`` (:mod:`wfab.lattices.inputs`). The lowering and the numpy reference below
share nothing but the IR.
"""

from __future__ import annotations

import numpy as np

from wfab.design.extensions import register_geometry_op
from wfab.design.ir import Node, register_op

from .cellmap import lower_cell_map, reference_cell_map
from .family import family
from .inputs import lower_body, reference_body
from .reference import SHEET, conform, lattice_reference, skips_lattice

OP = "lattice"


def lower_lattice(lowering, node: Node, p: str, margin: str, keys):
    name, mode, points, cell_kind, inputs = node.static
    fam = family(name)
    ox, oy, oz, skin = lowering.load_params(node)
    body, cell, thickness, level = node.children
    body_sdf, args = lower_body(lowering, body, p, margin, inputs)
    u, jac, size = lower_cell_map(lowering, cell, p, [ox, oy, oz], points, cell_kind == "graded")
    wall = lowering.expression(thickness, p, body_sdf, args)[0][0]
    iso = lowering.expression(level, p, body_sdf, args)[0][0]
    lowering.add_import(fam.warp_module)
    sheet = 1 if mode == SHEET else 0
    call = f"{name}_lattice({u}, {jac}, {size}, {wall}, {iso}, {sheet}, {body_sdf}, {skin})"
    return lowering.emit(call, "d"), {}


def reference_lattice(reference, node: Node, p: np.ndarray, margin, keys):
    name, mode, points, cell_kind, inputs = node.static
    fam = family(name)
    origin, skin = np.array(node.params[:3]), node.params[3]
    body, cell, thickness, level = node.children
    body_sdf, args = reference_body(reference, body, p, margin, inputs)
    u, jac, size = reference_cell_map(reference, cell, p, origin, points, cell_kind == "graded")
    wall = np.broadcast_to(reference.expression(thickness, p, body_sdf, args)[0][0], body_sdf.shape)
    iso = np.broadcast_to(reference.expression(level, p, body_sdf, args)[0][0], body_sdf.shape)
    lattice = lattice_reference(fam, mode, u, jac, size, wall, iso)
    return np.where(skips_lattice(body_sdf, skin), body_sdf, conform(body_sdf, lattice, skin)), {}


def lattice_bounds(node: Node, shape_bounds):
    """A lattice lies inside its body."""
    return shape_bounds(node.children[0])


register_op(OP)
register_geometry_op(OP, lower_lattice, reference_lattice, bounds=lattice_bounds)
