"""Warp functions used by generated kernels to evaluate sampled data: dense volumes, NanoVDB grids,
triangle meshes (signed distance and surface colour).

Conventions (millimetres everywhere): index coordinates ``q = (i, j, k)`` put voxel centres at integers;
a dense volume is a ``wp.array4d`` indexed ``[k, j, i, channel]`` (z, y, x, c). The generated code maps
world points to ``q`` with the node's world->index affine (kernel parameters), so moving or rotating the
data never recompiles. The data's cell box is ``-0.5 <= q <= n - 0.5`` on every axis.

:mod:`wfab.sampled.op` holds the numpy twins used as the test oracle.
"""

import warp as wp

from wfab.kernels.mesh_sdf import closest_query
from wfab.kernels.mesh_tiles import aabb_distance

wp.set_module_options({"enable_backward": False})

POLICY_UNDEFINED = wp.constant(0)
POLICY_CLAMP = wp.constant(1)
POLICY_CONSTANT = wp.constant(2)
LINEAR = wp.constant(1)  # wp.Volume.LINEAR
BIG_DISTANCE = wp.constant(1.0e30)
# Slightly skewed ray directions so sign rays do not run along the edges of lattice-aligned meshes.
RAY_X = wp.constant(wp.vec3(1.0, 0.000137, 0.000291))
RAY_Y = wp.constant(wp.vec3(0.000173, 1.0, 0.000229))
RAY_Z = wp.constant(wp.vec3(0.000211, 0.000157, 1.0))


@wp.func
def affine_point(p: wp.vec3, r0: wp.vec4, r1: wp.vec4, r2: wp.vec4) -> wp.vec3:
    """Apply a 3x4 affine given by its rows to ``p``."""
    return wp.vec3(r0[0] * p[0] + r0[1] * p[1] + r0[2] * p[2] + r0[3],
                   r1[0] * p[0] + r1[1] * p[1] + r1[2] * p[2] + r1[3],
                   r2[0] * p[0] + r2[1] * p[1] + r2[2] * p[2] + r2[3])


@wp.func
def inside_index_box(q: wp.vec3, lo: wp.vec3, hi: wp.vec3) -> bool:
    """Whether index point ``q`` lies in the cell box ``[lo - 0.5, hi + 0.5]`` (inclusive)."""
    return (q[0] >= lo[0] - 0.5 and q[0] <= hi[0] + 0.5 and q[1] >= lo[1] - 0.5 and q[1] <= hi[1] + 0.5
            and q[2] >= lo[2] - 0.5 and q[2] <= hi[2] + 0.5)


@wp.func
def dense_inside(data: wp.array4d(dtype=wp.float32), q: wp.vec3) -> bool:
    """Whether ``q`` lies in the dense volume's cell box."""
    top = wp.vec3(float(data.shape[2] - 1), float(data.shape[1] - 1), float(data.shape[0] - 1))
    return inside_index_box(q, wp.vec3(0.0, 0.0, 0.0), top)


@wp.func
def _lerp_axis(x: float, n: int):
    """Lower index, upper index and weight of the upper one for coordinate ``x`` clamped to [0, n-1]."""
    t = wp.clamp(x, 0.0, float(n - 1))
    i0 = wp.clamp(int(wp.floor(t)), 0, wp.max(n - 2, 0))
    i1 = wp.min(i0 + 1, n - 1)
    return i0, i1, wp.clamp(t - float(i0), 0.0, 1.0)


@wp.func
def dense_sample(data: wp.array4d(dtype=wp.float32), q: wp.vec3, c: int) -> float:
    """Trilinear value of channel ``c`` at index point ``q`` (clamped to the outermost voxel centres)."""
    i0, i1, fx = _lerp_axis(q[0], data.shape[2])
    j0, j1, fy = _lerp_axis(q[1], data.shape[1])
    k0, k1, fz = _lerp_axis(q[2], data.shape[0])
    a = wp.lerp(data[k0, j0, i0, c], data[k0, j0, i1, c], fx)
    b = wp.lerp(data[k0, j1, i0, c], data[k0, j1, i1, c], fx)
    e = wp.lerp(data[k1, j0, i0, c], data[k1, j0, i1, c], fx)
    f = wp.lerp(data[k1, j1, i0, c], data[k1, j1, i1, c], fx)
    return wp.lerp(wp.lerp(a, b, fy), wp.lerp(e, f, fy), fz)


@wp.func
def apply_policy(value: float, inside: bool, policy: int, outside_value: float) -> float:
    """The sampled value under the outside-the-data policy (constant replaces it outside)."""
    if policy == POLICY_CONSTANT and not inside:
        return outside_value
    return value


@wp.func
def vdb_sample_scalar(volume: wp.uint64, q: wp.vec3) -> float:
    """Trilinear value of a float NanoVDB grid at index point ``q`` (background where inactive)."""
    return wp.volume_sample_f(volume, q, LINEAR)


@wp.func
def vdb_sample_vector(volume: wp.uint64, q: wp.vec3, c: int) -> float:
    """Component ``c`` of a Vec3f NanoVDB grid, trilinear at index point ``q``."""
    return wp.volume_sample_v(volume, q, LINEAR)[c]


@wp.func
def oriented_box_sdf(p: wp.vec3, centre: wp.vec3, n0: wp.vec3, n1: wp.vec3, n2: wp.vec3, half: wp.vec3) -> float:
    """Signed distance (mm) to a box with unit face normals ``n0..n2`` (exact for orthogonal normals)."""
    d = p - centre
    qx = wp.abs(wp.dot(d, n0)) - half[0]
    qy = wp.abs(wp.dot(d, n1)) - half[1]
    qz = wp.abs(wp.dot(d, n2)) - half[2]
    outside = wp.length(wp.vec3(wp.max(qx, 0.0), wp.max(qy, 0.0), wp.max(qz, 0.0)))
    return outside + wp.min(wp.max(qx, wp.max(qy, qz)), 0.0)


@wp.func
def mesh_ray_vote_sign(mesh: wp.uint64, p: wp.vec3) -> float:
    """-1 inside, +1 outside by a majority of three ray-parity tests (tolerates a hole on one ray); the
    third ray is cast only when the first two disagree."""
    first = wp.mesh_query_ray_count_intersections(mesh, p, RAY_X) % 2
    second = wp.mesh_query_ray_count_intersections(mesh, p, RAY_Y) % 2
    odd = first
    if first != second:
        odd = wp.mesh_query_ray_count_intersections(mesh, p, RAY_Z) % 2
    if odd == 1:
        return -1.0
    return 1.0


@wp.func
def mesh_signed_distance(mesh: wp.uint64, p: wp.vec3, lo: wp.vec3, hi: wp.vec3, band: float,
                         method: int) -> float:
    """Narrow-band signed distance (mm) of a triangle mesh, negative inside.

    Exact within ``band`` mm of the surface (sign by ``method``: 0 winding number, 1 pseudo-normal,
    2 parity). Beyond it the magnitude is a lower bound, ``max(band, distance to the mesh's box)``, and the
    sign comes from a three-ray parity vote; outside the box by more than ``band`` no BVH query runs.
    """
    box = aabb_distance(p, lo, hi)
    if box > band:
        return box
    query = closest_query(mesh, p, band, method)
    if query.result:
        return query.sign * wp.length(p - wp.mesh_eval_position(mesh, query.face, query.u, query.v))
    return mesh_ray_vote_sign(mesh, p) * wp.max(band, box)


@wp.func
def mesh_signed_distance_exact(mesh: wp.uint64, p: wp.vec3, method: int) -> float:
    """Signed distance (mm) of a triangle mesh at any distance, negative inside: the closest triangle with
    no search radius (sign by ``method`` as in :func:`mesh_signed_distance`). Point sampling uses it."""
    query = closest_query(mesh, p, BIG_DISTANCE, method)
    if query.result:
        return query.sign * wp.length(p - wp.mesh_eval_position(mesh, query.face, query.u, query.v))
    return BIG_DISTANCE


@wp.func
def mesh_signed_distance_columns(mesh: wp.uint64, p: wp.vec3, lo: wp.vec3, hi: wp.vec3, band: float,
                                 method: int, inside: wp.int8) -> float:
    """As :func:`mesh_signed_distance`, with the sign taken from the voxel's column classification
    (``inside`` = 1, one +z ray per column) instead of per-voxel sign queries; the BVH is queried for the
    unsigned distance only within ``band``."""
    sign = 1.0
    if inside == wp.int8(1):
        sign = -1.0
    box = aabb_distance(p, lo, hi)
    if box > band:
        return box
    query = wp.mesh_query_point_no_sign(mesh, p, band)
    if query.result:
        return sign * wp.length(p - wp.mesh_eval_position(mesh, query.face, query.u, query.v))
    return sign * wp.max(band, box)


@wp.func
def mesh_sign_from_columns(p: wp.vec3, lo: wp.vec3, hi: wp.vec3, inside: wp.int8) -> float:
    """Sign-only mesh geometry for consumers that need inside/outside alone: no BVH query per voxel.

    The magnitude is a lower bound (the box distance outside the mesh's box, a tiny value otherwise)."""
    box = aabb_distance(p, lo, hi)
    if box > 0.0:
        return box
    if inside == wp.int8(1):
        return -1.0e-6
    return 1.0e-6


@wp.func
def mesh_corner_color(mesh: wp.uint64, p: wp.vec3, corners: wp.array(dtype=wp.vec4)) -> wp.vec4:
    """RGBA at the surface point nearest ``p``: per-corner colours interpolated barycentrically."""
    query = wp.mesh_query_point_no_sign(mesh, p, BIG_DISTANCE)
    if not query.result:
        return wp.vec4(0.0, 0.0, 0.0, 0.0)
    base = query.face * 3
    w = 1.0 - query.u - query.v
    return corners[base] * query.u + corners[base + 1] * query.v + corners[base + 2] * w


@wp.func
def _texel(texture: wp.array2d(dtype=wp.vec4), row: int, column: int) -> wp.vec4:
    height = texture.shape[0]
    width = texture.shape[1]
    return texture[((row % height) + height) % height, ((column % width) + width) % width]


@wp.func
def texture_bilinear(texture: wp.array2d(dtype=wp.vec4), uv: wp.vec2) -> wp.vec4:
    """Bilinear RGBA lookup, ``uv`` in 0..1 with v up (row 0 is v = 1), repeating."""
    u = uv[0] - wp.floor(uv[0])
    v = uv[1] - wp.floor(uv[1])
    x = u * float(texture.shape[1]) - 0.5
    y = (1.0 - v) * float(texture.shape[0]) - 0.5
    x0 = int(wp.floor(x))
    y0 = int(wp.floor(y))
    fx = x - float(x0)
    fy = y - float(y0)
    top = _texel(texture, y0, x0) * (1.0 - fx) + _texel(texture, y0, x0 + 1) * fx
    bottom = _texel(texture, y0 + 1, x0) * (1.0 - fx) + _texel(texture, y0 + 1, x0 + 1) * fx
    return top * (1.0 - fy) + bottom * fy


@wp.func
def mesh_texture_color(mesh: wp.uint64, p: wp.vec3, corner_uvs: wp.array(dtype=wp.vec2),
                       texture: wp.array2d(dtype=wp.vec4)) -> wp.vec4:
    """RGBA at the surface point nearest ``p`` from a texture at the interpolated UV."""
    query = wp.mesh_query_point_no_sign(mesh, p, BIG_DISTANCE)
    if not query.result:
        return wp.vec4(0.0, 0.0, 0.0, 0.0)
    base = query.face * 3
    w = 1.0 - query.u - query.v
    uv = corner_uvs[base] * query.u + corner_uvs[base + 1] * query.v + corner_uvs[base + 2] * w
    return texture_bilinear(texture, uv)
