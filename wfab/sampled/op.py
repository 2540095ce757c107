"""The ``sampled`` op: Warp lowering and numpy reference of sampled data in the design graph.

One op code, ``sampled``, serves as geometry and as a field expression (the walkers know which from
where the node sits); ``static[0]`` names the role. Numbers (placement affines, bounds, band widths,
outside values) are ``params``, so moving data never recompiles; the data themselves reach the kernel as
extra arguments (``Lowering.add_input``), keyed by a content hash kept in ``static`` so designs differ when
data differ while the generated code (which never mentions the hash) stays the same.

Geometry layouts (``params`` start with the world box ``lo, hi`` that :mod:`wfab.design.bounds` reads):

* ``("box",)``: the data's cell box. params: lo(3) hi(3) centre(3) face normals(9) half extents(3).
* ``("sdf", key)``: a sampled signed-distance volume (iso-level geometry) cut to the data box:
  ``max(trilinear sdf clamped to the grid, box sdf)``. params: box(21) world->index rows(12).
* ``("mesh", sign, key, band_mode)``: mesh signed distance. Point kernels: exact everywhere, unless
  ``band_mode`` is "fixed" (``exact_within``). Grid kernels: exact within ``band`` mm (and within the margin
  that offsets, shells and smooth booleans add), a lower bound beyond. params: lo(3) hi(3) band(1).
* ``("height", key)``: ``max(box sdf, (z - h(x, y)) * lipschitz)``. params: box(21) w2i(12) max_height(1)
  lipschitz(1).

Expression layouts (``static = (role, width, kind, (), policy, key)``; :mod:`wfab.design.fields` reads width and
kind): ``dense`` (params: w2i(12) outside(width)), ``vdb`` (w2i(12) index lo(3) hi(3) outside(width)),
``mesh_color`` and ``mesh_texture`` (no params).
"""

from __future__ import annotations

import hashlib
import threading

import numpy as np

from wfab.design.extensions import register_expression_op, register_geometry_op
from wfab.design.ir import Node
from wfab.errors import DesignError
from wfab.kernels import sampled_funcs
from wfab.sampled import mesh_slabs as mesh_grid

POLICIES = {"undefined": 0, "clamp": 1, "constant": 2}
SIGN_METHODS = {"winding": 0, "normal": 1, "parity": 2}
FUNCS = sampled_funcs  # the @wp.funcs sampled ops call
DENSE_LIMIT_BYTES = 2**31 - 1  # Warp arrays use 32-bit byte strides/offsets
_DATA: dict[str, object] = {}
_DEVICE: dict[tuple[str, str, str], object] = {}
_REFERENCE: dict[tuple[str, str], object] = {}
_LOCK = threading.RLock()


# -- data registry -------------------------------------------------------------------------------------
def content_hash(*arrays) -> str:
    """A short sha256 of arrays (values, dtype and shape) and strings."""
    digest = hashlib.sha256()
    for item in arrays:
        if isinstance(item, str):
            digest.update(item.encode())
            continue
        array = np.ascontiguousarray(item)
        digest.update(f"{array.dtype.str}{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()[:24]


def register_data(key: str, data: object) -> str:
    """Keep ``data`` (VolumeData, VdbGrid, MeshData) reachable from nodes naming ``key``."""
    with _LOCK:
        _DATA.setdefault(key, data)
    return key


def data_for(key: str, node: Node | None = None) -> object:
    """The data a sampled node names; DesignError when this process never loaded it."""
    with _LOCK:
        if key in _DATA:
            return _DATA[key]
    raise DesignError(f"sampled data {key} is not loaded in this process",
                      where=node.label() if node is not None else key,
                      hint="build the design with wf.volume/wf.mesh/wf.image_plate in this process")


def release_device_data() -> None:
    """Drop the per-device copies (arrays, wp.Volume, wp.Mesh) built for launches."""
    with _LOCK:
        _DEVICE.clear()


def _on_device(key: str, role: str, device: str, build):
    cache_key = (key, role, str(device))
    with _LOCK:
        if cache_key not in _DEVICE:
            _DEVICE[cache_key] = build(str(device))
        return _DEVICE[cache_key]


def _reference_data(key: str, role: str, build):
    with _LOCK:
        if (key, role) not in _REFERENCE:
            _REFERENCE[(key, role)] = build()
        return _REFERENCE[(key, role)]


# -- parameter layouts ---------------------------------------------------------------------------------
def box_params(affine: np.ndarray, lo_index, hi_index) -> tuple[float, ...]:
    """lo, hi, centre, face normals, half extents of the cell box ``[lo - 0.5, hi + 0.5]`` (index space)."""
    linear = np.asarray(affine, float)[:3, :3]
    lo_index, hi_index = np.asarray(lo_index, float) - 0.5, np.asarray(hi_index, float) + 0.5
    corners = np.array([[x, y, z] for x in (lo_index[0], hi_index[0]) for y in (lo_index[1], hi_index[1])
                        for z in (lo_index[2], hi_index[2])])
    world = corners @ linear.T + np.asarray(affine)[:3, 3]
    centre_index = (lo_index + hi_index) / 2
    centre = linear @ centre_index + np.asarray(affine)[:3, 3]
    inverse = np.linalg.inv(linear)
    normals = inverse / np.linalg.norm(inverse, axis=1, keepdims=True)  # row a: normal of faces of axis a
    half = (hi_index - lo_index) / 2 / np.linalg.norm(inverse, axis=1)  # slab half-thickness along normal
    return (*world.min(axis=0), *world.max(axis=0), *centre, *normals.ravel(), *half)


def world_to_index_rows(affine: np.ndarray) -> tuple[float, ...]:
    """The 3x4 rows of the inverse of a voxel->world affine (row-major, 12 numbers)."""
    return tuple(np.linalg.inv(np.asarray(affine, float))[:3, :].ravel())


def affine_from_rows(rows) -> np.ndarray:
    """The voxel->world affine whose inverse has these 12 world->index numbers."""
    inverse = np.eye(4)
    inverse[:3, :] = np.asarray(rows, float).reshape(3, 4)
    return np.linalg.inv(inverse)


# -- shared lowering helpers ---------------------------------------------------------------------------
def _vec(names: list[str]) -> str:
    return f"wp.vec{len(names)}({', '.join(names)})"


def _lower_box(lowering, values: list[str], p: str) -> str:
    centre, normals, half = values[6:9], values[9:18], values[18:21]
    args = [_vec(centre), _vec(normals[0:3]), _vec(normals[3:6]), _vec(normals[6:9]), _vec(half)]
    return lowering.emit(f"oriented_box_sdf({p}, {', '.join(args)})", "d")


def _lower_index_point(lowering, rows: list[str], p: str) -> str:
    vectors = [_vec(rows[4 * r:4 * r + 4]) for r in range(3)]
    return lowering.emit(f"affine_point({p}, {', '.join(vectors)})", "q")


def _dense_input(lowering, key: str, node: Node) -> str:
    def provide(device: str):
        return _on_device(key, "dense", device, lambda dev: _dense_array(data_for(key, node), dev))

    return lowering.add_input(f"dense:{key}", "wp.array4d(dtype=wp.float32)", provide)


def _dense_array(volume, device: str):
    import warp as wp

    data = volume.data if volume.data.ndim == 4 else volume.data[..., None]
    return wp.array(np.ascontiguousarray(data, np.float32), dtype=wp.float32, device=device)


# -- geometry ------------------------------------------------------------------------------------------
def lower_geometry(lowering, node: Node, p: str, margin: str, keys):
    """Geometry lowerer of the ``sampled`` op (see the module docstring for the layouts)."""
    lowering.add_import(FUNCS)
    role = node.static[0]
    values = lowering.load_params(node)
    if role == "box":
        return _lower_box(lowering, values, p), {}
    if role == "sdf":
        q = _lower_index_point(lowering, values[21:33], p)
        data = _dense_input(lowering, node.static[1], node)
        sampled = lowering.emit(f"dense_sample({data}, {q}, 0)", "d")
        return lowering.emit(f"wp.max({sampled}, {_lower_box(lowering, values, p)})", "d"), {}
    if role == "height":
        q = _lower_index_point(lowering, values[21:33], p)
        data = _dense_input(lowering, node.static[1], node)
        height = lowering.emit(f"{values[33]} * dense_sample({data}, {q}, 0)")
        above = lowering.emit(f"({p}[2] - {height}) * {values[34]}", "d")
        return lowering.emit(f"wp.max({above}, {_lower_box(lowering, values, p)})", "d"), {}
    if role == "mesh":
        return _lower_mesh(lowering, node, values, p, margin), {}
    raise DesignError(f"unknown sampled geometry role {role!r}", where=node.label())


def _lower_mesh(lowering, node: Node, values: list[str], p: str, margin: str) -> str:
    key = node.static[2]
    mesh = mesh_input(lowering, key, node)
    method = SIGN_METHODS[node.static[1]]
    if exact_at_points(lowering, node):
        return lowering.emit(f"mesh_signed_distance_exact({mesh}, {p}, {method})", "d")
    margin = lowering.emit(f"wp.max({margin}, 0.0) + {lowering.reach}", "m")  # an inset above reads deeper
    band = lowering.emit(f"{values[6]} + wp.max({margin}, 0.0)")
    lo, hi = _vec(values[0:3]), _vec(values[3:6])
    columns = _column_input(lowering, key, node)
    if columns is not None and lowering.sign_only:
        return lowering.emit(f"mesh_sign_from_columns({p}, {lo}, {hi}, {columns}[k, j, i])", "d")

    def on_device(device: str):
        return _mesh_sdf(key, node, device)

    tiles = None
    if columns is not None:
        band_value = mesh_grid.static_band(lowering, node.params[6], margin)
        tiles = mesh_grid.tile_inputs(lowering, key, len(data_for(key, node).faces), band_value, on_device)
    if tiles is not None:
        faces = mesh_grid.face_tables(lowering, key, on_device)
        tile = mesh_grid.tile_of_voxel(lowering, tiles[1])
        return lowering.emit(f"mesh_signed_distance_tiles({mesh}, {faces}, {p}, {lo}, {hi}, {band}, "
                             f"{columns}[k, j, i], {tiles[0]}, {tile})", "d")
    if columns is not None:
        return lowering.emit(f"mesh_signed_distance_columns({mesh}, {p}, {lo}, {hi}, {band}, {method}, "
                             f"{columns}[k, j, i])", "d")
    return lowering.emit(f"mesh_signed_distance({mesh}, {p}, {lo}, {hi}, {band}, {method})", "d")


def exact_at_points(lowering, node: Node) -> bool:
    """Point kernels give a mesh's exact distance everywhere (a BVH query per point is cheap) unless
    ``exact_within`` fixed a band; grid kernels keep the band (beyond it the magnitude is a lower bound)."""
    return not lowering.grid_mode and node.static[3] != "fixed"


def _column_input(lowering, key: str, node: Node) -> str | None:
    """Grid fast path: one +z ray per voxel column classifies the whole column (inside = 1), per slab.

    Only where the mesh's frame is the grid's up to translation and uniform scale (columns stay columns);
    under a rotation the per-voxel ray vote is used instead.
    """
    if not lowering.grid_mode or lowering.frame is None:
        return None
    frame = lowering.frame

    def provide(device: str, origin, spacing, z0: int, shape):
        local_origin, local_spacing = mesh_grid.local_slab(frame, origin, spacing)
        return _mesh_sdf(key, node, device).classify_columns(local_origin, local_spacing, shape, "winding", z0)

    return lowering.add_slab_input(f"columns:{key}", "wp.array3d(dtype=wp.int8)", provide)


def mesh_input(lowering, key: str, node: Node) -> str:
    """The kernel argument holding the mesh's id (the wp.Mesh stays alive in the device cache)."""
    def provide(device: str):
        return _mesh_sdf(key, node, device).mesh.id

    return lowering.add_input(f"mesh:{key}", "wp.uint64", provide)


def _mesh_sdf(key: str, node: Node | None, device: str):
    from wfab.kernels.mesh_sdf import MeshSdf

    return _on_device(key, "mesh", device, lambda dev: MeshSdf(data_for(key, node), device=dev))


def reference_geometry(reference, node: Node, p: np.ndarray, margin, keys):
    """Numpy twin of :func:`lower_geometry` (float64; mesh distances from MeshSdf point queries)."""
    role, params = node.static[0], np.asarray(node.params)
    if role == "box":
        return _box_reference(params, p), {}
    if role in ("sdf", "height"):
        volume = data_for(node.static[1], node)
        q = _index_points(params[21:33], p)
        sampled = trilinear_reference(volume.data[..., None] if volume.data.ndim == 3 else volume.data, q)[:, 0]
        if role == "height":
            sampled = (p[:, 2] - params[33] * sampled) * params[34]
        return np.maximum(sampled, _box_reference(params, p)), {}
    if role == "mesh":
        return _mesh_reference(node, params, p, margin), {}
    raise DesignError(f"unknown sampled geometry role {role!r}", where=node.label())


def _box_reference(params: np.ndarray, p: np.ndarray) -> np.ndarray:
    centre, normals, half = params[6:9], params[9:18].reshape(3, 3), params[18:21]
    q = np.abs((p - centre) @ normals.T) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def _index_points(rows: np.ndarray, p: np.ndarray) -> np.ndarray:
    matrix = np.asarray(rows, float).reshape(3, 4)
    return p @ matrix[:, :3].T + matrix[:, 3]


def trilinear_reference(data: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Trilinear values ``(n, c)`` of ``data[k, j, i, c]`` at index points ``q`` (i, j, k), clamped to the
    outermost voxel centres (scipy's ``map_coordinates``, order 1, mode nearest)."""
    from scipy.ndimage import map_coordinates

    shape = np.array(data.shape[:3][::-1], float)  # nx, ny, nz
    clamped = np.clip(q, 0.0, shape - 1)
    coords = clamped[:, ::-1].T  # (k, j, i) rows
    return np.stack([map_coordinates(data[..., c].astype(np.float64), coords, order=1, mode="nearest")
                     for c in range(data.shape[3])], axis=1)


def _mesh_reference(node: Node, params: np.ndarray, p: np.ndarray, margin) -> np.ndarray:
    sdf = _mesh_sdf(node.static[2], node, "cpu")
    exact = sdf.signed_distance(p, node.static[1]).astype(np.float64)
    if node.static[3] != "fixed":  # the twin of the point kernels: exact everywhere
        return exact
    band = params[6] + max(float(margin), 0.0)
    lo, hi = params[0:3], params[3:6]
    box = np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0), axis=1)
    far = np.abs(exact) > band
    clamped = np.sign(exact) * np.maximum(band, box)
    return np.where(box > band, box, np.where(far, clamped, exact))


# -- expressions ---------------------------------------------------------------------------------------
def lower_expression(lowering, node: Node, p: str, d: str, args):
    """Expression lowerer of the ``sampled`` op: returns (component variables, valid flag or None)."""
    lowering.add_import(FUNCS)
    role, width, policy = node.static[0], int(node.static[1]), POLICIES[node.static[4]]
    if role in ("mesh_color", "mesh_texture"):
        return _lower_mesh_color(lowering, node, p), None
    values = lowering.load_params(node)
    q = _lower_index_point(lowering, values[0:12], p)
    if role == "dense":
        data = _dense_input(lowering, node.static[5], node)
        inside = lowering.emit(f"dense_inside({data}, {q})", "ok")
        raw = [lowering.emit(f"dense_sample({data}, {q}, {c})") for c in range(width)]
        outside = values[12:12 + width]
    elif role == "vdb":
        grid = _vdb_input(lowering, node.static[5], node)
        inside = lowering.emit(f"inside_index_box({q}, {_vec(values[12:15])}, {_vec(values[15:18])})", "ok")
        calls = ([f"vdb_sample_scalar({grid}, {q})"] if width == 1
                 else [f"vdb_sample_vector({grid}, {q}, {c})" for c in range(width)])
        raw = [lowering.emit(call) for call in calls]
        outside = values[18:18 + width]
    else:
        raise DesignError(f"unknown sampled field role {role!r}", where=node.label())
    comps = [lowering.emit(f"apply_policy({v}, {inside}, {policy}, {o})") for v, o in zip(raw, outside, strict=True)]
    return comps, (inside if policy == POLICIES["undefined"] else None)


def _lower_mesh_color(lowering, node: Node, p: str) -> list[str]:
    key = node.static[5]
    mesh = mesh_input(lowering, key, node)
    if node.static[0] == "mesh_color":
        def corners(device: str):
            return _on_device(key, "corners", device, lambda dev: _corner_array(data_for(key, node), dev))

        table = lowering.add_input(f"corners:{key}", "wp.array(dtype=wp.vec4)", corners)
        rgba = lowering.emit(f"mesh_corner_color({mesh}, {p}, {table})")
    else:
        def uvs(device: str):
            return _on_device(key, "uvs", device, lambda dev: _uv_array(data_for(key, node), dev))

        def texture(device: str):
            return _on_device(key, "texture", device, lambda dev: _texture_array(data_for(key, node), dev))

        uv_table = lowering.add_input(f"uvs:{key}", "wp.array(dtype=wp.vec2)", uvs)
        image = lowering.add_input(f"texture:{key}", "wp.array2d(dtype=wp.vec4)", texture)
        rgba = lowering.emit(f"mesh_texture_color({mesh}, {p}, {uv_table}, {image})")
    return [lowering.emit(f"{rgba}[{c}]") for c in range(4)]


def corner_colors(mesh) -> np.ndarray:
    """RGBA per triangle corner ``(3 m, 4)`` from vertex or face colours."""
    if mesh.vertex_colors is not None:
        return np.asarray(mesh.vertex_colors, np.float32)[mesh.faces.reshape(-1)]
    return np.repeat(np.asarray(mesh.face_colors, np.float32), 3, axis=0)


def _corner_array(mesh, device: str):
    import warp as wp

    return wp.array(corner_colors(mesh), dtype=wp.vec4, device=device)


def _uv_array(mesh, device: str):
    import warp as wp

    return wp.array(np.asarray(mesh.uvs, np.float32)[mesh.faces.reshape(-1)], dtype=wp.vec2, device=device)


def _texture_array(mesh, device: str):
    import warp as wp

    return wp.array(np.ascontiguousarray(mesh.texture, np.float32), dtype=wp.vec4, device=device)


def _vdb_input(lowering, key: str, node: Node) -> str:
    def provide(device: str):
        return _on_device(key, "vdb", device, lambda dev: _vdb_on(data_for(key, node), dev)).id

    return lowering.add_input(f"vdb:{key}", "wp.uint64", provide)


def _vdb_on(grid, device: str):
    """The grid's wp.Volume on ``device`` (re-read from its file for another device)."""
    import warp as wp

    if str(grid.volume.device) == str(wp.get_device(device)):
        return grid.volume
    from wfab.sampled.volumes import read_nvdb, read_vdb

    reader = read_vdb if str(grid.source).lower().endswith(".vdb") else read_nvdb
    return reader(grid.source, grid=grid.name, device=device).volume


def reference_expression(reference, node: Node, p, d, args):
    """Numpy twin of :func:`lower_expression`."""
    role, width, policy = node.static[0], int(node.static[1]), node.static[4]
    key = node.static[5]
    if role in ("mesh_color", "mesh_texture"):
        rgba = _mesh_sdf(key, node, "cpu").surface_color(p)
        return [rgba[:, c].astype(np.float64) for c in range(4)], True
    params = np.asarray(node.params)
    q = _index_points(params[0:12], p)
    if role == "dense":
        data = data_for(key, node).data
        data = data[..., None] if data.ndim == 3 else data
        top = np.array(data.shape[:3][::-1], float) - 1
        lo, hi, outside = np.zeros(3), top, params[12:12 + width]
    else:
        data = _reference_data(key, "dense", lambda: _densified(data_for(key, node)))
        lo, hi, outside = params[12:15], params[15:18], params[18:18 + width]
        q, hi = q - (lo - 1.0), hi - (lo - 1.0)
        lo = np.ones(3)
    inside = np.all((q >= lo - 0.5) & (q <= hi + 0.5), axis=1)
    values = trilinear_reference(data, q)
    if policy == "constant":
        values = np.where(inside[:, None], values, outside[None, :])
    return [values[:, c] for c in range(width)], (inside if policy == "undefined" else True)


def _densified(grid) -> np.ndarray:
    """A VDB grid's active index box grown by one voxel (so it holds the background around the active
    voxels), dense ``(nz, ny, nx, c)`` float64 from closest-voxel samples; index ``lo - 1`` is element 0."""
    (i0, j0, k0), (i1, j1, k1) = grid.index_bounds
    k, j, i = np.meshgrid(np.arange(k0 - 1, k1 + 2), np.arange(j0 - 1, j1 + 2), np.arange(i0 - 1, i1 + 2),
                          indexing="ij")
    ijk = np.stack([i, j, k], axis=-1).reshape(-1, 3).astype(np.float64)
    world = ijk @ grid.index_to_world[:3, :3].T + grid.index_to_world[:3, 3]
    values = grid.sample_world(world, linear=False).astype(np.float64)
    return values.reshape(k.shape + (-1,))


register_geometry_op("sampled", lower_geometry, reference_geometry)
register_expression_op("sampled", lower_expression, reference_expression)
