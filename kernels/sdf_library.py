"""Warp functions for the signed distance of each primitive and the blend operators (mm).

Generated modules call these; :mod:`wfab.analysis.reference` holds their numpy twins (the test oracle).
Conventions: negative inside; primitives centred at the origin; cylinders, cones and capsules along z;
the torus lies in the xy plane.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

TWO_PI = wp.constant(6.283185307179586)


@wp.func
def sdf_sphere(p: wp.vec3, r: float) -> float:
    return wp.length(p) - r


@wp.func
def sdf_box(p: wp.vec3, hx: float, hy: float, hz: float) -> float:
    qx = wp.abs(p[0]) - hx
    qy = wp.abs(p[1]) - hy
    qz = wp.abs(p[2]) - hz
    outside = wp.length(wp.vec3(wp.max(qx, 0.0), wp.max(qy, 0.0), wp.max(qz, 0.0)))
    return outside + wp.min(wp.max(qx, wp.max(qy, qz)), 0.0)


@wp.func
def sdf_rounded_box(p: wp.vec3, hx: float, hy: float, hz: float, r: float) -> float:
    return sdf_box(p, hx - r, hy - r, hz - r) - r


@wp.func
def sdf_cylinder(p: wp.vec3, r: float, h: float) -> float:
    dx = wp.length(wp.vec2(p[0], p[1])) - r
    dz = wp.abs(p[2]) - 0.5 * h
    outside = wp.length(wp.vec2(wp.max(dx, 0.0), wp.max(dz, 0.0)))
    return outside + wp.min(wp.max(dx, dz), 0.0)


@wp.func
def sdf_cone(p: wp.vec3, r1: float, r2: float, h: float) -> float:
    # capped cone (Quilez): radius r1 at z = -h/2, r2 at z = +h/2
    hh = 0.5 * h
    qx = wp.length(wp.vec2(p[0], p[1]))
    qy = p[2]
    k1x = r2
    k1y = hh
    k2x = r2 - r1
    k2y = 2.0 * hh
    rr = r2
    if qy < 0.0:
        rr = r1
    cax = qx - wp.min(qx, rr)
    cay = wp.abs(qy) - hh
    t = wp.clamp(((k1x - qx) * k2x + (k1y - qy) * k2y) / (k2x * k2x + k2y * k2y), 0.0, 1.0)
    cbx = qx - k1x + k2x * t
    cby = qy - k1y + k2y * t
    s = 1.0
    if cbx < 0.0 and cay < 0.0:
        s = -1.0
    return s * wp.sqrt(wp.min(cax * cax + cay * cay, cbx * cbx + cby * cby))


@wp.func
def sdf_capsule(p: wp.vec3, a: wp.vec3, b: wp.vec3, r: float) -> float:
    pa = p - a
    ba = b - a
    denom = wp.dot(ba, ba)
    t = 0.0
    if denom > 0.0:
        t = wp.clamp(wp.dot(pa, ba) / denom, 0.0, 1.0)
    return wp.length(pa - ba * t) - r


@wp.func
def sdf_torus(p: wp.vec3, major: float, minor: float) -> float:
    qx = wp.length(wp.vec2(p[0], p[1])) - major
    return wp.length(wp.vec2(qx, p[2])) - minor


@wp.func
def sdf_ellipsoid(p: wp.vec3, rx: float, ry: float, rz: float) -> float:
    # Quilez's bound: exact on the surface and on the axes, a close estimate elsewhere
    k0 = wp.length(wp.vec3(p[0] / rx, p[1] / ry, p[2] / rz))
    k1 = wp.length(wp.vec3(p[0] / (rx * rx), p[1] / (ry * ry), p[2] / (rz * rz)))
    if k1 == 0.0:
        return -wp.min(rx, wp.min(ry, rz))
    return k0 * (k0 - 1.0) / k1


@wp.func
def sdf_plane(p: wp.vec3, nx: float, ny: float, nz: float, offset: float) -> float:
    return p[0] * nx + p[1] * ny + p[2] * nz - offset


@wp.func
def sdf_gyroid(p: wp.vec3, cell: float, thickness: float) -> float:
    k = TWO_PI / cell
    x = p[0] * k
    y = p[1] * k
    z = p[2] * k
    f = wp.sin(x) * wp.cos(y) + wp.sin(y) * wp.cos(z) + wp.sin(z) * wp.cos(x)
    gx = wp.cos(x) * wp.cos(y) - wp.sin(z) * wp.sin(x)
    gy = wp.cos(y) * wp.cos(z) - wp.sin(x) * wp.sin(y)
    gz = wp.cos(z) * wp.cos(x) - wp.sin(y) * wp.sin(z)
    grad = k * wp.length(wp.vec3(gx, gy, gz))
    return wp.abs(f) / wp.max(grad, 1.0e-3 * k) - 0.5 * thickness


@wp.func
def sdf_schwarz_p(p: wp.vec3, cell: float, thickness: float) -> float:
    k = TWO_PI / cell
    x = p[0] * k
    y = p[1] * k
    z = p[2] * k
    f = wp.cos(x) + wp.cos(y) + wp.cos(z)
    grad = k * wp.length(wp.vec3(wp.sin(x), wp.sin(y), wp.sin(z)))
    return wp.abs(f) / wp.max(grad, 1.0e-3 * k) - 0.5 * thickness


@wp.func
def sdf_diamond(p: wp.vec3, cell: float, thickness: float) -> float:
    k = TWO_PI / cell
    sx = wp.sin(p[0] * k)
    sy = wp.sin(p[1] * k)
    sz = wp.sin(p[2] * k)
    cx = wp.cos(p[0] * k)
    cy = wp.cos(p[1] * k)
    cz = wp.cos(p[2] * k)
    f = sx * sy * sz + sx * cy * cz + cx * sy * cz + cx * cy * sz
    gx = cx * sy * sz + cx * cy * cz - sx * sy * cz - sx * cy * sz
    gy = sx * cy * sz - sx * sy * cz + cx * cy * cz - cx * sy * sz
    gz = sx * sy * cz - sx * cy * sz - cx * sy * sz + cx * cy * cz
    grad = k * wp.length(wp.vec3(gx, gy, gz))
    return wp.abs(f) / wp.max(grad, 1.0e-3 * k) - 0.5 * thickness


@wp.func
def smooth_min(a: float, b: float, k: float) -> float:
    h = wp.clamp(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


@wp.func
def smooth_max(a: float, b: float, k: float) -> float:
    return -smooth_min(-a, -b, k)


@wp.func
def flag(condition: bool) -> float:
    if condition:
        return 1.0
    return 0.0


@wp.func
def finite(x: float) -> bool:
    # cheaper than wp.isfinite; NaN fails the comparison
    return wp.abs(x) <= 3.4028234e38
