"""The TPMS distance is a lower bound of the true distance, within its stated tiers of it near the surface.

The brute force knows nothing of gradients: the surface ``f = level`` is found as sign changes along the
edges of a fine grid over one cell, each crossing polished by Newton steps onto the surface, and the true
distance is the nearest of those points (27 periodic copies, scipy's KD-tree). The Warp kernel's values
(CPU device, cells of 10 mm) are compared, in cells, with each tier of the family's stated bound.
"""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import wfab as wf
from wfab.analysis.reference import Reference
from wfab.design.geometry import Shape
from wfab.design.primitives import primitive_node
from wfab.lattices import families, family, lattice
from wfab.lattices.cellmap import reference_cell_map

CELL = 10.0
GRID = 112
FLOOR = 0.003  # cells: the brute force's own error (point spacing of the sampled surface)


def surface_tree(fam, level):
    axis = (np.arange(GRID) + 0.5) / GRID
    u = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    values = (fam.reference(u)[0] - level).reshape(GRID, GRID, GRID)
    found = []
    for ax in range(3):
        ahead = np.roll(values, -1, axis=ax)
        index = np.argwhere(np.sign(values) != np.sign(ahead))
        a, b = values[tuple(index.T)], ahead[tuple(index.T)]
        points = (index + 0.5) / GRID
        points[:, ax] += a / (a - b) / GRID
        found.append(points)
    points = np.concatenate(found)
    for _ in range(3):
        value, grad = fam.reference(points)
        points -= ((value - level) / np.maximum((grad ** 2).sum(1), 1e-12))[:, None] * grad
    shifts = np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij")).reshape(3, -1).T
    return cKDTree(((points % 1.0)[None] + shifts[:, None]).reshape(-1, 3))


def levels(fam):
    low, high = fam.level_range
    return (0.0, 0.4 * high, 0.4 * low)


@pytest.mark.parametrize("name", families("tpms"))
def test_normalised_distance_within_the_stated_bound(name, rng):
    fam = family(name)
    u = rng.random((6000, 3))
    for level in levels(fam):
        true = surface_tree(fam, level).query(u)[0]
        shape = Shape(primitive_node(f"{name}_network", (CELL, level))) & wf.box(4 * CELL)
        phi = np.abs(wf.sample(shape, u * CELL, [], device="cpu").sdf) / CELL
        assert (phi - true).max() <= FLOOR, f"never more than the true distance (level {level})"
        for reach, error in fam.errors:
            near = true <= reach
            assert (true[near] - phi[near]).max() <= error + FLOOR, (level, reach)


@pytest.mark.parametrize("name", families("tpms"))
def test_lipschitz_constant_bounds_the_gradient(name, rng):
    fam = family(name)
    grad = fam.reference(rng.random((400000, 3)))[1]
    assert np.linalg.norm(grad, axis=1).max() <= fam.lipschitz


@pytest.mark.parametrize("name", families("tpms"))
def test_hessian_constant_bounds_the_hessian(name, rng):
    fam = family(name)
    u, step = rng.random((100000, 3)), 1e-5
    hessian = np.stack([(fam.reference(u + step * e)[1] - fam.reference(u - step * e)[1]) / (2 * step)
                        for e in np.eye(3)], axis=2)
    assert np.linalg.norm(hessian, ord=2, axis=(1, 2)).max() <= fam.hessian


@pytest.mark.parametrize("name", families("tpms"))
def test_gradient_matches_finite_differences(name, rng):
    fam = family(name)
    u = rng.random((500, 3))
    step = 1e-6
    numeric = np.stack([(fam.reference(u + step * e)[0] - fam.reference(u - step * e)[0]) / (2 * step)
                        for e in np.eye(3)], axis=1)
    assert np.abs(numeric - fam.reference(u)[1]).max() < 1e-6


def test_graded_cells_keep_the_bound(rng):
    """Cells grading by 1.7 % per mm: the brute force is the zero set of f(u(p)) itself (the reference cell map
    on a 0.1 mm grid, crossings linearly interpolated), distances compared in local cells."""
    cell, fam, step = 6.0 + 0.1 * wf.X, family("gyroid"), 0.1
    axis = np.arange(-6.0, 6.0, step) + step / 2
    n = len(axis)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    u = reference_cell_map(Reference([]), cell.node, grid, np.zeros(3), 3, True)[0]
    values = fam.reference(u)[0].reshape(n, n, n)
    found = []
    for ax in range(3):
        a, b = values.take(range(n - 1), axis=ax), values.take(range(1, n), axis=ax)
        index = np.argwhere(np.sign(a) != np.sign(b))
        points = axis[index]
        points[:, ax] += step * a[tuple(index.T)] / (a[tuple(index.T)] - b[tuple(index.T)])
        found.append(points)
    queries = rng.uniform(-3.0, 3.0, (5000, 3))
    true = cKDTree(np.concatenate(found)).query(queries)[0]
    design = lattice(wf.box(40.0), "gyroid", cell=cell, mode="network", origin=(0, 0, 0))
    phi = np.abs(wf.sample(design, queries, [], device="cpu").sdf)
    local = 6.0 + 0.1 * queries[:, 0]
    assert (phi - true).max() <= FLOOR * 6.0
    for reach, error in fam.errors:
        near = true <= reach * local
        assert ((true[near] - phi[near]) / local[near]).max() <= error + FLOOR, reach
