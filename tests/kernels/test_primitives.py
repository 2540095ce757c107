"""Every primitive, transform and boolean on the Warp CPU device: exact values and the numpy reference."""

import math

import numpy as np
import pytest

import wfab as wf
from wfab.analysis.reference import evaluate

PRIMITIVES = {
    "sphere": wf.sphere(5.0),
    "box": wf.box((10, 6, 4)),
    "rounded_box": wf.rounded_box((10, 6, 4), 1.0),
    "cylinder": wf.cylinder(3.0, 8.0),
    "cone": wf.cone(4.0, 6.0, top_radius=1.0),
    "capsule": wf.capsule(2.0, length=6.0),
    "torus": wf.torus(5.0, 1.5),
    "ellipsoid": wf.ellipsoid((5, 3, 2)),
    "plane": wf.plane((0, 0, 1), 1.0),
    "gyroid": wf.gyroid(10.0, 1.0),
    "schwarz_p": wf.schwarz_p(10.0, 1.0),
    "diamond": wf.diamond(10.0, 1.0),
}


def cpu_sdf(shape, points):
    return wf.sample(shape, points, device="cpu").sdf


@pytest.mark.parametrize("name", sorted(PRIMITIVES))
def test_primitive_matches_reference(name, rng):
    points = rng.uniform(-9, 9, size=(4000, 3))
    got = cpu_sdf(PRIMITIVES[name], points)
    want, _, _ = evaluate(PRIMITIVES[name], points)
    np.testing.assert_allclose(got, want, atol=2e-5 * 10, rtol=1e-4)


EXACT = [
    (wf.sphere(5.0), (0, 0, 0), -5.0), (wf.sphere(5.0), (8, 0, 0), 3.0), (wf.sphere(5.0), (3, 4, 0), 0.0),
    (wf.box((10, 6, 4)), (0, 0, 0), -2.0), (wf.box((10, 6, 4)), (8, 0, 0), 3.0),
    (wf.box((10, 6, 4)), (8, 7, 0), 5.0), (wf.box((10, 6, 4)), (8, 7, 6), math.sqrt(9 + 16 + 16)),
    (wf.rounded_box((10, 6, 4), 1.0), (5, 3, 0), math.sqrt(2) - 1),
    (wf.cylinder(3, 8), (0, 0, 0), -3.0), (wf.cylinder(3, 8), (0, 0, 6), 2.0), (wf.cylinder(3, 8), (7, 0, 0), 4.0),
    (wf.cone(4, 6, top_radius=0), (0, 0, -5), 2.0), (wf.cone(4, 6, top_radius=0), (0, 0, 0), -12 / math.sqrt(52)),
    (wf.capsule(2, length=6), (0, 0, 7), 2.0), (wf.capsule(2, length=6), (5, 0, 1), 3.0),
    (wf.torus(5, 1.5), (5, 0, 0), -1.5), (wf.torus(5, 1.5), (0, 0, 0), 3.5), (wf.torus(5, 1.5), (5, 0, 3), 1.5),
    (wf.ellipsoid((5, 3, 2)), (7, 0, 0), 2.0), (wf.ellipsoid((5, 3, 2)), (0, 3, 0), 0.0),
    (wf.plane((0, 0, 1), 1.0), (3, 3, 4), 3.0), (wf.plane((0, 0, 2), 1.0), (3, 3, -2), -3.0),
    (wf.schwarz_p(10, 1.0), (2.5, 2.5, 2.5), -0.5),
]


@pytest.mark.parametrize(("shape", "point", "expected"), EXACT)
def test_exact_values(shape, point, expected):
    assert cpu_sdf(shape, [point])[0] == pytest.approx(expected, abs=1e-5)


def test_gyroid_surface_and_thickness():
    # the gyroid's zero set passes through the origin; the wall there is `thickness` thick
    g = wf.gyroid(10.0, 1.0)
    assert cpu_sdf(g, [(0, 0, 0)])[0] == pytest.approx(-0.5, abs=1e-5)
    samples = wf.sample(wf.gyroid(10.0, 1.0) & wf.box(20), np.random.default_rng(0).uniform(-10, 10, (20000, 3)),
                        device="cpu")
    solid = (samples.sdf <= 0).mean()
    assert 0.05 < solid < 0.35  # a thin sheet, about thickness * area / volume


def test_transforms_change_only_the_query_point():
    base = wf.box((4, 2, 1))
    moved = base.translate((10, 0, 0))
    assert cpu_sdf(moved, [(10, 0, 0)])[0] == pytest.approx(-0.5)
    turned = base.rotate(90, (0, 0, 1))  # long axis now along y
    assert cpu_sdf(turned, [(0, 1.9, 0), (1.9, 0, 0)]) == pytest.approx([-0.1, 0.9], abs=1e-5)
    euler = base.rotate_euler(z_deg=90)
    np.testing.assert_allclose(cpu_sdf(euler, [(0, 1.9, 0)]), cpu_sdf(turned, [(0, 1.9, 0)]), atol=1e-6)
    scaled = wf.sphere(1.0).scale(3.0)
    assert cpu_sdf(scaled, [(5, 0, 0)])[0] == pytest.approx(2.0)  # s * phi(p / s)
    mirrored = wf.sphere(1.0).translate((5, 0, 0)).mirror((1, 0, 0))
    assert cpu_sdf(mirrored, [(-5, 0, 0)])[0] == pytest.approx(-1.0)


def test_booleans_exact():
    a, b = wf.sphere(2.0), wf.sphere(2.0).translate((3, 0, 0))
    pts = [(0, 0, 0), (1.5, 0, 0), (3, 0, 0), (-3, 0, 0)]
    np.testing.assert_allclose(cpu_sdf(a | b, pts), [-2, -0.5, -2, 1], atol=1e-5)
    np.testing.assert_allclose(cpu_sdf(a & b, pts), [1, -0.5, 1, 4], atol=1e-5)
    np.testing.assert_allclose(cpu_sdf(a - b, pts), [-1, 0.5, 2, 1], atol=1e-5)
    np.testing.assert_allclose(cpu_sdf(wf.union(a, b, wf.sphere(1).translate((0, 5, 0))), [(0, 5, 0)]), [-1])
    assert cpu_sdf(a.offset(1.0), [(0, 0, 0)])[0] == pytest.approx(-3.0)
    assert cpu_sdf(a.shell(0.5), [(2, 0, 0), (0, 0, 0)]) == pytest.approx([-0.25, 1.75])


def test_smooth_booleans_blend(rng):
    a, b = wf.sphere(2.0), wf.sphere(2.0).translate((3, 0, 0))
    smooth = wf.union(a, b, k=1.0)
    sharp = a | b
    pts = rng.uniform(-4, 6, (3000, 3))
    s, h = cpu_sdf(smooth, pts), cpu_sdf(sharp, pts)
    assert np.all(s <= h + 1e-6) and np.all(h - s <= 0.25 + 1e-6)  # bulge at most k / 4
    for shape in (smooth, wf.intersection(a, b, k=1.0), wf.difference(a, b, k=1.0)):
        np.testing.assert_allclose(cpu_sdf(shape, pts), evaluate(shape, pts)[0], atol=1e-4)


def test_bounds_propagate():
    lo, hi = (wf.box((10, 6, 4)).translate((5, 0, 0)) | wf.sphere(1)).bounds()
    np.testing.assert_allclose(lo, [-1, -3, -2]) and np.testing.assert_allclose(hi, [10, 3, 2])
    lo, hi = wf.box((10, 2, 2)).rotate(90, (0, 0, 1)).bounds()
    np.testing.assert_allclose(hi, [1, 5, 1], atol=1e-9)
    assert wf.gyroid(5, 1).bounds() is None
    lo, hi = (wf.gyroid(5, 1) & wf.box(4)).bounds()
    np.testing.assert_allclose(hi, [2, 2, 2])
    lo, hi = (wf.box(4) - wf.sphere(10)).bounds()
    np.testing.assert_allclose(hi, [2, 2, 2])
    lo, hi = wf.sphere(1).scale(2).offset(0.5).bounds()
    np.testing.assert_allclose(hi, [2.5, 2.5, 2.5])
