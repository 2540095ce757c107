"""Per-slab kernel inputs of meshes in grid kernels: the slab in the mesh's frame, the band the kernel will
use (read from the design's numbers), the per-tile candidate triangles and the face tables they need
(:mod:`wfab.kernels.mesh_tiles`). Used by the ``sampled`` op's mesh lowering (:mod:`wfab.sampled.op`)."""

from __future__ import annotations

import ast
import operator

from wfab.kernels import mesh_tiles

_ARITHMETIC = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}


def local_slab(frame, origin, spacing) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Voxel (0, 0, 0)'s centre and the pitch of a grid (corner ``origin``, mm) in the mesh's frame
    ``(offset, scale)``: local = (world - offset) / scale."""
    (ox, oy, oz), scale = frame
    centre = [o + 0.5 * s for o, s in zip(origin, spacing, strict=True)]
    local_origin = ((centre[0] - ox) / scale, (centre[1] - oy) / scale, (centre[2] - oz) / scale)
    return local_origin, tuple(s / scale for s in spacing)


def static_band(lowering, band: float, margin: str) -> float:
    """The band (mm) the kernel will use, ``band + max(margin, 0)``, from the design's numbers (margins read
    only those), a little wider for float32 rounding; 1e30 when the margin cannot be read."""
    definitions = dict(line.split(" = ", 1) for line in lowering.lines)
    margin_value = number_of(margin, definitions, lowering.params)
    if margin_value is None:
        return 1.0e30
    return min((float(band) + max(margin_value, 0.0)) * (1.0 + 1.0e-5) + 1.0e-6, 1.0e30)


def number_of(expression: str, definitions: dict[str, str], params: list[float]) -> float | None:
    """Value of an emitted expression made of numbers, ``params[i]``, names defined that way, ``+ - * /``
    and ``wp.max``/``wp.min``; None for anything else."""
    def value(tree):
        if isinstance(tree, ast.Constant) and isinstance(tree.value, int | float):
            return float(tree.value)
        if isinstance(tree, ast.Name) and tree.id in definitions:
            return value(ast.parse(definitions[tree.id], mode="eval").body)
        if isinstance(tree, ast.Subscript) and isinstance(tree.value, ast.Name) and tree.value.id == "params":
            return float(params[int(value(tree.slice))])
        if isinstance(tree, ast.UnaryOp) and isinstance(tree.op, ast.USub):
            return -value(tree.operand)
        if isinstance(tree, ast.BinOp) and type(tree.op) in _ARITHMETIC:
            return _ARITHMETIC[type(tree.op)](value(tree.left), value(tree.right))
        if (isinstance(tree, ast.Call) and isinstance(tree.func, ast.Attribute) and tree.func.attr in ("max", "min")
                and len(tree.args) == 2):
            return (max if tree.func.attr == "max" else min)(value(tree.args[0]), value(tree.args[1]))
        raise ValueError(ast.dump(tree))

    try:
        return value(ast.parse(expression, mode="eval").body)
    except (ValueError, SyntaxError, IndexError, ZeroDivisionError, RecursionError):
        return None


def tile_inputs(lowering, key: str, face_count: int, band: float, mesh_sdf) -> tuple[str, str] | None:
    """Slab inputs of the tile scan: candidate triangles per tile for distances below ``band`` and the tile
    size (None for meshes too large to list); ``mesh_sdf(device)`` gives the mesh's MeshSdf. Same frames as
    the column rays (translation and uniform scale)."""
    if face_count >= mesh_tiles.MAX_FACES:
        return None
    import warp as wp

    lowering.add_import(mesh_tiles)
    frame = lowering.frame

    def provide_tiles(device: str, origin, spacing, z0: int, shape):
        local_origin, local_spacing = local_slab(frame, origin, spacing)
        return mesh_sdf(device).tiles(local_origin, local_spacing, shape, z0, band)[0]

    def provide_dims(device: str, origin, spacing, z0: int, shape):
        return wp.vec3i(*mesh_tiles.tile_dims(local_slab(frame, origin, spacing)[1]))

    tiles = lowering.add_slab_input(f"tiles:{key}", "wp.array4d(dtype=wp.float32)", provide_tiles)
    dims = lowering.add_slab_input(f"tile_dims:{key}", "wp.vec3i", provide_dims)
    return tiles, dims


def tile_of_voxel(lowering, dims: str) -> str:
    """The tile indices ``tz, ty, tx`` of voxel ``(k, j, i)`` as three statements (so grid kernels that loop
    over columns and rows compute each once per thread, column or voxel), joined for a call."""
    return ", ".join(lowering.emit(f"{index} // {dims}[{axis}]", "t") for axis, index in enumerate("kji"))


def face_tables(lowering, key: str, mesh_sdf) -> str:
    """Kernel argument of the mesh's face tables for the tile scan (:class:`~wfab.kernels.mesh_tiles.MeshFaces`)."""
    return lowering.add_input(f"mesh_faces:{key}", "MeshFaces", lambda device: mesh_sdf(device).faces)
