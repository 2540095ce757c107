"""``wf.lattice``: a lattice of a registered family inside a body, its cell size, thickness and level fields.

Example (mm)::

    part = wf.box((60, 30, 20))
    infill = wf.lattice(part, "gyroid", cell=8.0, thickness=0.6 + 0.02 * (wf.X + 30), skin=1.2)
    strut = wf.lattice(part, "octet", cell=10.0, thickness=1.0 + 0.5 * wf.smoothstep(-3, 0, wf.D))
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wfab.analysis.catalog import attribute_catalog
from wfab.analysis.reference import Reference
from wfab.design.fields import as_field
from wfab.design.geometry import Shape, root_node
from wfab.design.ir import Node
from wfab.design.primitives import primitive_node

from ..errors import DesignError
from .family import NETWORK, SHEET, STRUTS, TPMS, family
from .inputs import bind_inputs, input_names
from .op import OP

QUADRATURE = range(2, 9)
_CELL_FORBIDDEN = {"distance": "D", "attr_ref": "attributes", "arg": "attributes",
                   "sampled": "sampled volumes"}


def lattice(body: Shape, family_name: str, *, cell=8.0, thickness=None, level=0.0, mode: str | None = None,
            skin: float = 0.0, origin: Sequence[float] | None = None, quadrature: int = 3) -> Shape:
    """The lattice of ``family_name`` inside ``body`` (mm).

    Args:
        body: The solid to fill; the lattice is trimmed by it.
        family_name: ``gyroid``, ``schwarz_p``, ``diamond``, ``neovius``, ``lidinoid`` (TPMS) or
            ``simple_cubic``, ``bcc``, ``fcc``, ``octet``, ``kelvin`` (struts).
        cell: Cell size (mm): a number or a field of x, y, z (graded cells stay connected: a smooth map).
        thickness: Wall thickness of a sheet, or strut diameter (mm): a number or a field of x, y, z, D and
            the body's attributes (``wf.lattices.attribute(name)``).
        level: The iso-value of a TPMS (the network's solid is ``f <= level``; a sheet's mid-surface), a
            number or a field like ``thickness``.
        mode: ``sheet`` (default for TPMS) or ``network``; strut families are ``struts``.
        skin: Solid skin thickness (mm) along the body's surface; 0 leaves the lattice open at the surface.
        origin: Where the cell map starts (mm; default: the centre of the body's bounds).
        quadrature: Gauss-Legendre nodes per axis for a graded cell size (2..8; 3 integrates a cell size
            that varies like a cubic over the distance from the origin exactly).
    """
    fam = family(family_name)
    mode = mode or (SHEET if fam.kind == TPMS else STRUTS)
    where = f"wf.lattice({family_name!r})"
    _check(fam, mode, thickness, skin, quadrature, where)
    cell_node = _cell_field(cell, where)
    graded = any(n.op == "coord" for n in cell_node.walk())
    if graded:
        _check_positive_cells(cell_node, body, where)
    wall, iso = as_field(0.0 if thickness is None else thickness).node, as_field(level).node
    inputs = input_names(wall, iso)
    _check_carried(body, inputs, where)
    static = (family_name, mode, int(quadrature), "graded" if graded else "uniform", inputs)
    children = (root_node(body), cell_node, bind_inputs(wall, inputs), bind_inputs(iso, inputs))
    return Shape(Node(OP, static, (*_origin(body, origin, where), float(skin)), children))


def uniform(family_name: str, cell: float, thickness: float | None = None, level: float | None = None,
            mode: str | None = None) -> Shape:
    """The unbounded constant-parameter primitive of a family (``gyroid_sheet``, ``gyroid_network``,
    ``octet_struts``...), to intersect with a body: ``wf.box(40) & wf.lattices.uniform("kelvin", 6, 0.8)``."""
    fam = family(family_name)
    mode = mode or (SHEET if fam.kind == TPMS else STRUTS)
    where = f"wf.lattices.uniform({family_name!r})"
    _check(fam, mode, thickness if mode != NETWORK else 0.0, 0.0, 3, where)
    value = (0.0 if level is None else level) if mode == NETWORK else thickness
    return Shape(primitive_node(f"{family_name}_{mode}", (cell, value)))


def _check(fam, mode: str, thickness, skin: float, quadrature: int, where: str) -> None:
    if mode not in fam.modes:
        raise DesignError(f"lattice mode {mode!r} does not apply to {fam.name}", where=where,
                          hint=f"modes of this family: {', '.join(fam.modes)}")
    if thickness is None and mode != NETWORK:
        raise DesignError(f"a {mode} lattice needs a thickness (mm)", where=where,
                          hint="give thickness=0.8 or a field, e.g. from wf.lattices.thickness_for_density")
    if int(quadrature) not in QUADRATURE:
        raise DesignError(f"quadrature must be 2..8 nodes, got {quadrature}", where=where)
    if not (np.isfinite(skin) and skin >= 0):
        raise DesignError(f"skin must be a thickness >= 0 mm, got {skin}", where=where)


def _check_carried(body: Shape, inputs: tuple[str, ...], where: str) -> None:
    dropped = sorted(attribute_catalog(root_node(body)))
    if dropped and not inputs:  # attributes a lattice reads may come through translations of others
        raise DesignError(f"the body carries attributes ({', '.join(dropped)}) the lattice does not read; a lattice "
                          "keeps only geometry", where=where,
                          hint="attach them to the lattice: wf.lattice(body, ...).with_attribute(...)")


def _cell_field(cell, where: str) -> Node:
    node = as_field(cell).node
    for part in node.walk():
        if part.op in _CELL_FORBIDDEN:
            raise DesignError(f"the cell size may depend on x, y and z only, not on {_CELL_FORBIDDEN[part.op]}",
                              where=where, hint="grade thickness or level by D instead; cell sizes of D "
                              "would need the body's distance along every quadrature line")
    if node.op == "const" and not node.params[0] > 0:
        raise DesignError(f"the cell size must be positive (mm), got {node.params[0]}", where=where)
    return node


def _check_positive_cells(cell: Node, body: Shape, where: str) -> None:
    """The cell size on a 12^3 grid over the body's bounds must be positive (a cell of 0 mm divides by 0)."""
    bounds = Shape(root_node(body)).bounds()
    if bounds is None:
        return
    axes = [np.linspace(lo, hi, 12) for lo, hi in zip(*bounds, strict=True)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    sizes = np.broadcast_to(np.asarray(Reference([]).expression(cell, points, None)[0][0], float), len(points))
    bad = ~(sizes > 0)
    if bad.any():
        at = points[np.argmax(bad)]
        raise DesignError(f"the cell size is {sizes[np.argmax(bad)]:g} mm at ({at[0]:g}, {at[1]:g}, {at[2]:g}) mm",
                          where=where, hint="cell sizes must stay positive over the body, e.g. wf.max(c, 1.0)")


def _origin(body: Shape, origin, where: str) -> tuple[float, float, float]:
    if origin is not None:
        values = tuple(float(v) for v in origin)
        if len(values) != 3 or not all(np.isfinite(values)):
            raise DesignError(f"origin must be three finite numbers (mm), got {origin!r}", where=where)
        return values  # type: ignore[return-value]
    bounds = Shape(root_node(body)).bounds()
    if bounds is None:
        return (0.0, 0.0, 0.0)
    return tuple(float(v) for v in 0.5 * (bounds[0] + bounds[1]))  # type: ignore[return-value]
