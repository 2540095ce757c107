"""The lattice in the design language: the smooth cell map (against scipy's quadrature), skins and trimming,
thickness fields reproduced, joins between families, intent -> geometry by Gibson-Ashby, and the mistakes."""

import numpy as np
import pytest
from scipy.integrate import quad

import wfab as wf
from wfab.analysis.reference import Reference, evaluate
from wfab.errors import DesignError
from wfab.lattices import (
    coefficients,
    family,
    gibson_ashby_model,
    lattice,
    lattice_for_shore,
    modulus_for_shore,
    relative_density_for_modulus,
)
from wfab.lattices.cellmap import reference_cell_map

BODY = wf.box((40.0, 20.0, 20.0))
CELL = 5.0 + 3.0 * wf.smoothstep(-20.0, 20.0, wf.X) + 0.05 * wf.Y  # 5 -> 8 mm along x, a little along y


def cell_size(x, y, z):
    t = np.clip((x + 20.0) / 40.0, 0, 1)
    return 5.0 + 3.0 * t * t * (3 - 2 * t) + 0.05 * y


def test_cell_map_integrates_the_cell_size(rng):
    points = rng.uniform(-18, 18, (40, 3))
    u, jac, size = reference_cell_map(Reference([]), CELL.node, points, np.zeros(3), 8, True)
    for p, row in zip(points, u, strict=True):
        expected = [quad(lambda s, a=a, p=p: 1.0 / cell_size(*np.where(np.arange(3) == a, s, p)), 0.0, p[a])[0]
                    for a in range(3)]
        assert row == pytest.approx(expected, abs=2e-5)
    assert np.allclose(jac[:, [0, 1, 2], [0, 1, 2]], 1.0 / size[:, None])


def test_graded_cells_keep_their_period_where_a_per_point_period_drifts():
    x = np.linspace(-20, 20, 4001)
    line = np.stack([x, np.full_like(x, 8.0), np.zeros_like(x)], axis=1)
    u = reference_cell_map(Reference([]), CELL.node, line, np.zeros(3), 4, True)[0][:, 0]
    wanted = 1.0 / cell_size((x[1:] + x[:-1]) / 2, 8.0, 0.0)  # cells per mm asked for
    assert np.all(np.diff(u) > 0), "the smooth map always advances"
    assert np.allclose(np.diff(u) / np.diff(x), wanted, rtol=2e-3)
    per_point = x / cell_size(x, 8.0, 0.0)
    assert np.abs(np.diff(per_point) / np.diff(x) / wanted - 1).max() > 0.1, "p / c(p) squeezes the cells"


def test_graded_cell_kernel_matches_reference(rng):
    design = lattice(BODY, "gyroid", cell=CELL, thickness=0.6 + 0.4 * wf.smoothstep(-4.0, 0.0, wf.D), skin=1.0)
    points = rng.uniform(-21, 21, (3000, 3))
    assert np.abs(wf.sample(design, points, [], device="cpu").sdf - evaluate(design, points, [])[0]).max() < 1e-4


def test_skin_is_solid_and_the_outside_empty(rng):
    design = lattice(BODY, "octet", cell=6.0, thickness=0.8, skin=1.5)
    points = rng.uniform(-22, 22, (20000, 3))
    sdf = wf.sample(design, points, [], device="cpu").sdf
    body = evaluate(BODY, points, [])[0]
    assert np.all(sdf[(body <= -0.05) & (body >= -1.45)] < 0), "the skin is solid"
    assert np.all(sdf[body > 0] > 0) and np.all(sdf[body > 0] >= body[body > 0] - 1e-5)
    deep = body < -3.0
    assert 0.05 < np.mean(sdf[deep] <= 0) < 0.6, "a lattice, not solid, inside"


def test_sheet_thickness_field_is_reproduced(rng):
    """On the mid-surface the distance is -t/2 (the wall's half thickness), and the wall ends at t/2."""
    cell = 8.0
    thickness = 0.6 + 0.03 * (wf.X + 20.0)  # 0.6 .. 1.8 mm
    design = lattice(BODY, "gyroid", cell=cell, thickness=thickness, origin=(0, 0, 0))
    fam = family("gyroid")
    u = rng.uniform(-1.1, 1.1, (4000, 3)) * np.array([1.8, 1.0, 1.0])
    for _ in range(4):  # points on the mid-surface f = 0 (Newton in cell coordinates)
        value, grad = fam.reference(u)
        u -= (value / (grad ** 2).sum(1))[:, None] * grad
    on_surface = np.abs(fam.reference(u)[0]) < 1e-7
    u = u[on_surface & np.all(np.abs(u * cell) < [17.0, 8.0, 8.0], axis=1)]  # well inside the body
    normal = fam.reference(u)[1]
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    wall = 0.6 + 0.03 * (u[:, 0] * cell + 20.0)
    mid = wf.sample(design, u * cell, [], device="cpu").sdf
    assert np.abs(mid + wall / 2).max() < 1e-4
    error = dict(fam.errors)[0.15] * cell  # the stated bound, at walls up to 0.3 cell thick
    for side in (1.0, -1.0):
        edge = wf.sample(design, u * cell + side * normal * (wall / 2)[:, None], [], device="cpu").sdf
        assert edge.max() < 0.01 and edge.min() > -error - 0.01


def test_smooth_join_between_two_families_has_no_gap(rng):
    left = lattice(wf.box((20.0, 20.0, 20.0)).translate((-10.0, 0, 0)), "gyroid", cell=6.0, thickness=0.8)
    right = lattice(wf.box((20.0, 20.0, 20.0)).translate((10.0, 0, 0)), "kelvin", cell=6.0, thickness=1.2)
    joined = wf.union(left, right, k=1.5)
    x = np.linspace(-6, 6, 241)
    for y, z in rng.uniform(-8, 8, (20, 2)):
        line = np.stack([x, np.full_like(x, y), np.full_like(x, z)], axis=1)
        sdf = wf.sample(joined, line, [], device="cpu").sdf
        assert np.all(np.abs(np.diff(sdf)) <= np.diff(x) * 1.0 + 1e-4), "continuous, 1-Lipschitz across the join"


def test_modulus_to_density_follows_gibson_ashby():
    law = coefficients("octet")
    assert law.C == pytest.approx(1 / 9) and law.n == 1 and "Deshpande" in law.source
    density = relative_density_for_modulus(50.0 + wf.X, "octet", solid_modulus=2000.0)
    d = wf.box(20).with_attribute("relative_density", density)
    x = np.array([[-5.0, 0, 0], [5.0, 0, 0]])
    got = wf.sample(d, x, ["relative_density"], device="cpu").values["relative_density"]
    assert got == pytest.approx((50.0 + x[:, 0]) / 2000.0 * 9, rel=1e-5)
    network = coefficients("gyroid", "network")
    assert network.quality == "generic" and network.n == 2


def test_gibson_ashby_model_translates_in_the_kernel():
    model = gibson_ashby_model("bcc", solid_modulus=1500.0)
    design = wf.translate(wf.box(20).with_attribute("modulus", 15.0 + 0.5 * wf.X), model)
    points = np.array([[-8.0, 0, 0], [0.0, 0, 0], [8.0, 0, 0]])
    got = wf.sample(design, points, ["relative_density"], device="cpu").values["relative_density"]
    assert got == pytest.approx(np.sqrt((15.0 + 0.5 * points[:, 0]) / 1500.0), rel=1e-5)


def test_shore_request_goes_through_gents_modulus():
    """Gent (1958) at 50 A is 2.46 MPa; a 60 A request on a TPU 95A gyroid asks for the density E / Es."""
    d = wf.box(20).with_attribute("m", modulus_for_shore(50.0 + 0 * wf.X), type="scalar")
    assert wf.sample(d, np.zeros((1, 3)), ["m"], device="cpu").values["m"][0] == pytest.approx(2.4566, rel=1e-3)
    soft = lattice_for_shore(BODY, "gyroid", 60.0, solid_modulus=26.0, cell=8.0)
    points = np.random.default_rng(3).uniform(-8, 8, (20000, 3))
    solid = np.mean(wf.sample(soft, points, [], device="cpu").sdf <= 0)
    e60 = 0.0981 * (56 + 7.62336 * 60) / (0.137505 * (254 - 2.54 * 60))
    assert solid == pytest.approx(e60 / 26.0, rel=0.05)  # sheet law n = 1, C = 1


def test_uniform_primitive_is_the_constant_lattice(rng):
    points = rng.uniform(-9, 9, (2000, 3))
    for name, kwargs in (("kelvin", {"thickness": 0.8}), ("gyroid", {"level": 0.3, "mode": "network"})):
        part = wf.box(20.0) & wf.lattices.uniform(name, 6.0, **kwargs)
        field = lattice(wf.box(20.0), name, cell=6.0, origin=(0, 0, 0), **kwargs)
        assert np.abs(wf.sample(part, points, [], device="cpu").sdf
                      - wf.sample(field, points, [], device="cpu").sdf).max() < 1e-4


@pytest.mark.parametrize(("call", "fragment"), [
    (lambda: lattice(BODY, "hexagon", cell=5, thickness=1), "not a lattice family"),
    (lambda: lattice(BODY, "octet", cell=5, thickness=1, mode="sheet"), "does not apply"),
    (lambda: lattice(BODY, "gyroid", cell=5), "needs a thickness"),
    (lambda: lattice(BODY, "gyroid", cell=5 + wf.D, thickness=1), "not on D"),
    (lambda: lattice(BODY, "gyroid", cell=-2.0, thickness=1), "must be positive"),
    (lambda: lattice(BODY, "gyroid", cell=2.0 + 0.1 * wf.X, thickness=1), "cell size is 0 mm at"),
    (lambda: lattice(BODY, "gyroid", cell=5, thickness=1, skin=-1), "skin"),
    (lambda: lattice(BODY, "gyroid", cell=5, thickness=1, quadrature=20), "quadrature"),
    (lambda: relative_density_for_modulus(10.0, "gyroid", solid_modulus=0.0), "solid_modulus"),
    (lambda: lattice(BODY.with_attribute("shore_hardness", 80.0), "gyroid", cell=5, thickness=1), "carries attributes"),
])
def test_mistakes_are_named(call, fragment):
    with pytest.raises(DesignError, match=fragment):
        call()


def test_thickness_from_a_translated_attribute_of_the_body(rng):
    """modulus (authored) -> relative_density (Gibson-Ashby, in the kernel) -> wall thickness of the lattice."""
    lattices = wf.lattices
    body = wf.box((24.0, 12.0, 12.0)).with_attribute("modulus", 4.0 + 0.1 * wf.X)
    body = wf.translate(body, gibson_ashby_model("gyroid", solid_modulus=26.0))
    wall = lattices.thickness_for_density(lattices.attribute("relative_density"), "gyroid", cell=6.0)
    design = lattice(body, "gyroid", cell=6.0, thickness=wall)
    points = rng.uniform(-11, 11, (3000, 3))
    assert np.abs(wf.sample(design, points, [], device="cpu").sdf - evaluate(design, points, [])[0]).max() < 1e-4
    axis = np.arange(30) / 30
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    for k in (-2, 0, 1):
        corner = np.array([6.0 * k, -6.0, -6.0])
        samples = corner + (grid + rng.random(grid.shape) / 30) * 6.0
        solid = np.mean(wf.sample(design, samples, [], device="cpu").sdf <= 0)
        assert solid == pytest.approx((4.0 + 0.1 * (corner[0] + 3.0)) / 26.0, rel=0.03), k
