"""Exact mesh distance on grid slabs through per-tile candidate triangles (mm, Warp).

A BVH closest-point query per voxel spends most of its time re-finding the same few triangles for
neighbouring voxels (inside a curved part, dozens of triangles are almost equally near). Here the slab is
cut into small tiles of voxels (:func:`tile_dims`). Per tile, one closest-point query at the tile centre
``c`` gives ``U = d(c)``, and every triangle ``t`` with ``d(c, t) <= min(U + 2 h, band + h)`` (``h`` the
tile's radius) is listed, sorted by ``d(c, t)``. The list holds the closest triangle of every voxel
``x`` of the tile that is within the band, since ``d(c, t*) <= d(x) + |x - c|``. A voxel scans its
tile's list in order, stops at the first triangle with ``d(c, t) - |x - c|`` above the best distance
found (no later one can be nearer) and skips most others by a plane test; a voxel that the bound
``d(x) >= U - |x - c|`` puts beyond the band needs no scan at all (far inside a bounded band: a few
loads).

Triangles are measured with Warp's own closest-point arithmetic (``closest_point_to_triangle`` ported
operation for operation, the same sliver rule) and the distance is taken with ``wp.mesh_eval_position``
as callers of the BVH query do, so a voxel gets the BVH query's value wherever the nearest triangle is
unique. On exact ties (a point equally near faces that share an edge or a corner) the lowest
``(squared distance, face index)`` wins, whatever the tiling; the BVH query alone takes whichever face it
visits first. Tiles whose list would exceed :data:`MAX_CANDIDATES` (near the medial axis of round parts),
and voxels asking for a wider band than the lists were built for, use the BVH query, with its ties settled
by the same rule over the faces around the found face's nearest corner.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from wfab.kernels.module_loads import loaded

wp.set_module_options({"enable_backward": False})

MAX_CANDIDATES = 96
HEADER = 7  # count, centre (3), U = d(centre), slack, the band the lists serve; then (d(c, t), face) pairs
STRIDE = HEADER + 2 * MAX_CANDIDATES
MAX_SCANNED = 4 * MAX_CANDIDATES  # triangles one tile may examine before it falls back to the BVH
TILE_VOXELS = 128.0  # about this many voxels per tile (roughly cubic in mm)
MAX_FACES = 2**24  # face indices are stored in float32 slots
_MAX_CANDIDATES = wp.constant(MAX_CANDIDATES)
_MAX_SCANNED = wp.constant(MAX_SCANNED)
_HEADER = wp.constant(HEADER)
_NOT_FOUND = wp.constant(-1.0)


@wp.func
def closest_barycentric(a: wp.vec3, b: wp.vec3, c: wp.vec3, p: wp.vec3) -> wp.vec2:
    """Weights ``(u, v)`` of ``a`` and ``b`` at the point of triangle ``abc`` nearest ``p``: Warp's
    ``closest_point_to_triangle`` (native ``intersect.h``) operation for operation."""
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = wp.dot(ab, ap)
    d2 = wp.dot(ac, ap)
    if d1 <= 0.0 and d2 <= 0.0:
        return wp.vec2(1.0, 0.0)
    bp = p - b
    d3 = wp.dot(ab, bp)
    d4 = wp.dot(ac, bp)
    if d3 >= 0.0 and d4 <= d3:
        return wp.vec2(0.0, 1.0)
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return wp.vec2(1.0 - v, v)
    cp = p - c
    d5 = wp.dot(ab, cp)
    d6 = wp.dot(ac, cp)
    if d6 >= 0.0 and d5 <= d6:
        return wp.vec2(0.0, 0.0)
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return wp.vec2(1.0 - w, 0.0)
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        v = 1.0 - w
        return wp.vec2(1.0 - v - w, v)
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return wp.vec2(1.0 - v - w, v)


@wp.struct
class MeshFaces:
    """A mesh's faces for the tile scan: its vertices and corner indices (those of its ``wp.Mesh``), each
    face's plane (:func:`face_planes`) and the faces around each vertex (:func:`corner_faces`)."""

    points: wp.array(dtype=wp.vec3)
    indices: wp.array(dtype=wp.int32)
    planes: wp.array(dtype=wp.vec4)
    corners: wp.array(dtype=wp.int32)


@wp.func
def face_distance_sq(faces: MeshFaces, face: int, p: wp.vec3) -> wp.vec3:
    """``(squared distance, v, w)`` from ``p`` to triangle ``face``, as the BVH point query computes them."""
    a = faces.points[faces.indices[face * 3 + 0]]
    b = faces.points[faces.indices[face * 3 + 1]]
    c = faces.points[faces.indices[face * 3 + 2]]
    bary = closest_barycentric(a, b, c, p)
    u = bary[0]
    v = bary[1]
    w = 1.0 - u - v
    nearest = u * a + v * b + w * c
    return wp.vec3(wp.length_sq(nearest - p), v, w)


@wp.func
def face_point(faces: MeshFaces, face: int, u: float, v: float) -> wp.vec3:
    """The point of weights ``(u, v, 1 - u - v)`` on ``face``: ``wp.mesh_eval_position``'s arithmetic."""
    a = faces.points[faces.indices[face * 3 + 0]]
    b = faces.points[faces.indices[face * 3 + 1]]
    c = faces.points[faces.indices[face * 3 + 2]]
    return a * u + b * v + c * (1.0 - u - v)


@wp.func
def is_sliver(faces: MeshFaces, face: int) -> bool:
    """The BVH point query's sliver rule: such faces are never the closest."""
    a = faces.points[faces.indices[face * 3 + 0]]
    b = faces.points[faces.indices[face * 3 + 1]]
    c = faces.points[faces.indices[face * 3 + 2]]
    e0 = b - a
    e1 = c - a
    e2 = c - b
    return wp.length(wp.cross(e0, e1)) / (wp.dot(e0, e0) + wp.dot(e1, e1) + wp.dot(e2, e2)) < 1.0e-6


@wp.func
def _insert_candidate(tiles: wp.array4d(dtype=wp.float32), tz: int, ty: int, tx: int, count: int, key: float,
                      face: int):
    """Insert ``(key, face)`` into the tile's list of ``count`` entries, kept sorted by (key, face)."""
    n = count
    while n > 0 and (tiles[tz, ty, tx, _HEADER + 2 * n - 2] > key
                     or (tiles[tz, ty, tx, _HEADER + 2 * n - 2] == key
                         and tiles[tz, ty, tx, _HEADER + 2 * n - 1] > float(face))):
        tiles[tz, ty, tx, _HEADER + 2 * n] = tiles[tz, ty, tx, _HEADER + 2 * n - 2]
        tiles[tz, ty, tx, _HEADER + 2 * n + 1] = tiles[tz, ty, tx, _HEADER + 2 * n - 1]
        n -= 1
    tiles[tz, ty, tx, _HEADER + 2 * n] = key
    tiles[tz, ty, tx, _HEADER + 2 * n + 1] = float(face)


@wp.kernel
def build_tiles_kernel(mesh: wp.uint64, faces: MeshFaces, centre0: wp.vec3, spacing: wp.vec3, dims: wp.vec3i,
                        shape: wp.vec3i, slack: float, band: float, tiles: wp.array4d(dtype=wp.float32)):
    tz, ty, tx = wp.tid()
    k0 = tz * dims[0]
    j0 = ty * dims[1]
    i0 = tx * dims[2]
    k1 = wp.min(k0 + dims[0], shape[0]) - 1
    j1 = wp.min(j0 + dims[1], shape[1]) - 1
    i1 = wp.min(i0 + dims[2], shape[2]) - 1
    centre = centre0 + wp.vec3(0.5 * float(i0 + i1) * spacing[0], 0.5 * float(j0 + j1) * spacing[1],
                               0.5 * float(k0 + k1) * spacing[2])
    radius = 0.5 * wp.length(wp.vec3(float(i1 - i0) * spacing[0], float(j1 - j0) * spacing[1],
                                     float(k1 - k0) * spacing[2])) + slack
    upper = float(1.0e30)  # noqa: UP018 - Warp needs a dynamic variable
    query = wp.mesh_query_point_no_sign(mesh, centre, band + 2.0 * radius)
    if query.result:
        upper = wp.length(centre - wp.mesh_eval_position(mesh, query.face, query.u, query.v))
    tiles[tz, ty, tx, 1] = centre[0]
    tiles[tz, ty, tx, 2] = centre[1]
    tiles[tz, ty, tx, 3] = centre[2]
    tiles[tz, ty, tx, 4] = upper
    tiles[tz, ty, tx, 5] = slack
    tiles[tz, ty, tx, 6] = band
    # t can be nearest to a voxel x within the band only if d(c, t) <= min(U + 2 h, band + h)
    reach = wp.min(upper + 2.0 * radius, band + radius) + slack
    box = wp.mesh_query_aabb(mesh, centre - wp.vec3(reach, reach, reach), centre + wp.vec3(reach, reach, reach))
    face = int(0)  # noqa: UP018
    count = int(0)  # noqa: UP018
    scanned = int(0)  # noqa: UP018
    while count >= 0 and wp.mesh_query_aabb_next(box, face):
        scanned += 1
        if scanned > _MAX_SCANNED:
            count = -1
        elif not is_sliver(faces, face):
            key = wp.sqrt(face_distance_sq(faces, face, centre)[0])
            if key <= reach and count == _MAX_CANDIDATES:
                count = -1
            elif key <= reach:
                _insert_candidate(tiles, tz, ty, tx, count, key, face)
                count += 1
    tiles[tz, ty, tx, 0] = float(count)


@wp.func
def _list_distance(faces: MeshFaces, tiles: wp.array4d(dtype=wp.float32),
                   tz: int, ty: int, tx: int, count: int, p: wp.vec3, reach: float, band: float) -> float:
    best_sq = band * band
    best = band
    best_face = int(-1)  # noqa: UP018
    best_v = float(0.0)  # noqa: UP018
    best_w = float(0.0)  # noqa: UP018
    scale = 1.0e-6 * (wp.abs(p[0]) + wp.abs(p[1]) + wp.abs(p[2]) + 1.0)
    for n in range(count):
        if tiles[tz, ty, tx, _HEADER + 2 * n] - reach > best * 1.00001 + scale:
            break  # sorted: no later triangle can be nearer
        face = int(tiles[tz, ty, tx, _HEADER + 2 * n + 1])
        plane = faces.planes[face]
        below = wp.abs(plane[0] * p[0] + plane[1] * p[1] + plane[2] * p[2] - plane[3])
        if below > best * 1.00001 + scale + 1.0e-6 * wp.abs(plane[3]):
            continue
        measured = face_distance_sq(faces, face, p)
        if measured[0] < best_sq or (measured[0] == best_sq and face < best_face):
            best_sq = measured[0]
            best = wp.sqrt(best_sq)
            best_face = face
            best_v = measured[1]
            best_w = measured[2]
    if best_face < 0:
        return _NOT_FOUND
    return wp.length(p - face_point(faces, best_face, 1.0 - best_v - best_w, best_v))


@wp.func
def _bvh_distance(mesh: wp.uint64, faces: MeshFaces, p: wp.vec3, band: float) -> float:
    """The BVH query, its exact ties settled as the tile lists settle them: the faces around the found
    face's corners are measured too and the lowest (squared distance, face index) wins."""
    query = wp.mesh_query_point_no_sign(mesh, p, band)
    if not query.result:
        return _NOT_FOUND
    best_face = query.face
    measured = face_distance_sq(faces, best_face, p)
    best_sq = measured[0]
    best_v = measured[1]
    best_w = measured[2]
    best_u = 1.0 - best_v - best_w
    if wp.min(best_u, wp.min(best_v, best_w)) > 1.0e-6:
        return wp.length(p - face_point(faces, best_face, best_u, best_v))  # inside a face: no tie
    # on an edge or a corner: faces that tie share the heaviest corner
    corner = 0
    if best_v >= best_u and best_v >= best_w:
        corner = 1
    elif best_w >= best_u and best_w >= best_v:
        corner = 2
    vertex = faces.indices[query.face * 3 + corner]
    start = faces.corners.shape[0] - faces.indices.shape[0]  # the 3 m corner entries follow the vertex offsets
    for n in range(faces.corners[vertex], faces.corners[vertex + 1]):
        face = faces.corners[start + n]
        if is_sliver(faces, face):
            continue
        other = face_distance_sq(faces, face, p)
        if other[0] < best_sq or (other[0] == best_sq and face < best_face):
            best_sq = other[0]
            best_face = face
            best_v = other[1]
            best_w = other[2]
    return wp.length(p - face_point(faces, best_face, 1.0 - best_v - best_w, best_v))


@wp.func
def mesh_tile_distance(mesh: wp.uint64, faces: MeshFaces, tiles: wp.array4d(dtype=wp.float32), tz: int, ty: int,
                       tx: int, p: wp.vec3, band: float) -> float:
    """Unsigned distance (mm) from ``p`` to the mesh when it is below ``band``, else -1 (not found)."""
    count = int(tiles[tz, ty, tx, 0])
    centre = wp.vec3(tiles[tz, ty, tx, 1], tiles[tz, ty, tx, 2], tiles[tz, ty, tx, 3])
    reach = wp.length(p - centre) + tiles[tz, ty, tx, 5]
    upper = tiles[tz, ty, tx, 4]
    if band <= tiles[tz, ty, tx, 6]:  # lists built for this band or a wider one
        if upper - reach > band * 1.00001:
            return _NOT_FOUND  # d(p) >= d(c) - |p - c| is beyond the band
        if count >= 0:
            return _list_distance(faces, tiles, tz, ty, tx, count, p, reach, band)
    return _bvh_distance(mesh, faces, p, band)


@wp.func
def aabb_distance(p: wp.vec3, lo: wp.vec3, hi: wp.vec3) -> float:
    """Euclidean distance (mm) from ``p`` to the axis-aligned box (0 inside)."""
    dx = wp.max(wp.max(lo[0] - p[0], p[0] - hi[0]), 0.0)
    dy = wp.max(wp.max(lo[1] - p[1], p[1] - hi[1]), 0.0)
    dz = wp.max(wp.max(lo[2] - p[2], p[2] - hi[2]), 0.0)
    return wp.length(wp.vec3(dx, dy, dz))


@wp.func
def mesh_signed_distance_tiles(mesh: wp.uint64, faces: MeshFaces, p: wp.vec3, lo: wp.vec3, hi: wp.vec3, band: float,
                               inside: wp.int8, tiles: wp.array4d(dtype=wp.float32), tz: int, ty: int,
                               tx: int) -> float:
    """Narrow-band signed distance (mm) of a slab's voxel in tile ``(tz, ty, tx)``: the sign from the
    voxel's column classification, the magnitude exact within ``band`` (the value of the BVH query, see the
    module docstring) and ``max(band, distance to the mesh's box)`` beyond it."""
    sign = 1.0
    if inside == wp.int8(1):
        sign = -1.0
    box = aabb_distance(p, lo, hi)
    if box > band:
        return box
    found = mesh_tile_distance(mesh, faces, tiles, tz, ty, tx, p, band)
    if found >= 0.0:
        return sign * found
    return sign * wp.max(band, box)


def tile_dims(spacing) -> tuple[int, int, int]:
    """Tile size in voxels ``(z, y, x)``: about :data:`TILE_VOXELS` voxels, roughly cubic in mm."""
    spacing = np.asarray(spacing, dtype=np.float64).reshape(3)
    edge = (TILE_VOXELS * float(np.prod(spacing))) ** (1.0 / 3.0)
    x, y, z = (int(np.clip(round(edge / s), 1, 32)) for s in spacing)
    return z, y, x


def face_planes(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit normal and offset ``(nx, ny, nz, n . a)`` of each face, float32 ``(m, 4)`` (zeros for
    degenerate faces, whose plane test then never skips them)."""
    corners = np.asarray(vertices, np.float32).astype(np.float64)[np.asarray(faces)]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.where(length > 0, normal / np.where(length > 0, length, 1.0), 0.0)
    offset = np.einsum("ij,ij->i", normal, corners[:, 0])
    return np.column_stack([normal, offset]).astype(np.float32)


def corner_faces(faces: np.ndarray, vertex_count: int) -> np.ndarray:
    """The faces around each vertex, int32: ``vertex_count + 1`` offsets, then the face lists in vertex
    order (faces ascending), for the BVH fallback's tie rule."""
    faces = np.asarray(faces, np.int64)
    corners = faces.reshape(-1)
    owners = np.repeat(np.arange(len(faces)), 3)
    order = np.lexsort((owners, corners))
    counts = np.bincount(corners, minlength=vertex_count)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    return np.concatenate([offsets, owners[order]]).astype(np.int32)


def build_tiles(mesh: wp.Mesh, faces: MeshFaces, centre_mm, spacing_mm, shape_zyx, device, band: float = 1.0e30,
                dims: tuple[int, int, int] | None = None) -> tuple[wp.array, wp.vec3i]:
    """Candidate lists of a slab whose voxel (0, 0, 0) is centred at ``centre_mm`` (mesh frame), for
    distances below ``band`` mm (a voxel asking with a wider band falls back to the BVH query); ``dims``
    overrides the tile size ``(z, y, x)`` in voxels (default :func:`tile_dims`).

    Returns:
        The tiles, float32 ``(tiles z, y, x, STRIDE)``, and the tile size in voxels ``(z, y, x)``.
    """
    centre = np.asarray(centre_mm, dtype=np.float64).reshape(3)
    spacing = np.broadcast_to(np.asarray(spacing_mm, dtype=np.float64), (3,))
    shape = tuple(int(n) for n in shape_zyx)
    dims = tuple(int(d) for d in dims) if dims is not None else tile_dims(spacing)
    counts = tuple(-(-n // d) for n, d in zip(shape, dims, strict=True))
    # float32 rounding of the voxel centres here and in the kernel that reads the tiles
    extent = float(np.abs(centre).max() + np.abs(spacing * np.array(shape[::-1])).max())
    slack = 1.0e-5 + 1.0e-6 * extent
    tiles = wp.zeros((*counts, STRIDE), dtype=wp.float32, device=device)
    kernel = loaded(build_tiles_kernel, device)
    wp.launch(kernel, counts, [mesh.id, faces, wp.vec3(*centre), wp.vec3(*spacing), wp.vec3i(*dims),
                               wp.vec3i(*shape), float(slack), float(min(band, 1.0e30))],
              outputs=[tiles], device=device)
    return tiles, wp.vec3i(*dims)
