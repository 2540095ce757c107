"""Field-driven lattices on the Warp CPU device: every family and mode agrees with the numpy reference, and
the relative density measured in cells away from the body's surface matches the requested density field.

Density is measured on stratified voxel samples (one jittered sample per voxel of a 40^3 grid per cell, so
the grid cannot alias with struts along its diagonals) and compared, cell by cell, with the mean of the
requested field over the cell (the field is linear in x, so its value at the cell's centre).
"""

import numpy as np
import pytest

import wfab as wf
from wfab.analysis.reference import evaluate
from wfab.lattices import families, family, lattice_for_density

CELL = 6.0
BODY = wf.box((4.5 * CELL, 2.5 * CELL, 2.5 * CELL))
# 0.15 .. 0.25 across the four cells measured (13 % to 29 % change per cell): with twice this gradient the
# Lidinoid sheet's cells, whose walls do not spread evenly along x, measure up to 2.1 % off
DENSITY = 0.2 + 0.05 * wf.X / (2 * CELL)
CASES = [(name, mode) for name in families() for mode in family(name).modes]


def requested(x):
    return 0.2 + 0.05 * x / (2 * CELL)


def jittered_cell(corner, rng, per_axis=40):
    axis = np.arange(per_axis) / per_axis
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    return (grid + rng.random(grid.shape) / per_axis) * CELL + corner


@pytest.mark.parametrize(("name", "mode"), CASES, ids=[f"{n}-{m}" for n, m in CASES])
def test_graded_density_and_reference(name, mode, rng):
    design = lattice_for_density(BODY, name, DENSITY, cell=CELL, mode=mode)
    points = rng.uniform(-2.4 * CELL, 2.4 * CELL, (3000, 3))
    sampled = wf.sample(design, points, [], device="cpu").sdf
    assert np.abs(sampled - evaluate(design, points, [])[0]).max() < 2e-5 * CELL
    for k in range(-2, 2):  # cells [k c, (k + 1) c] x [0, c] x [0, c]: the cell map starts at the body's centre
        corner = np.array([k * CELL, 0.0, 0.0])
        inside = wf.sample(design, jittered_cell(corner, rng), [], device="cpu").sdf <= 0
        want = requested(corner[0] + CELL / 2)
        assert inside.mean() == pytest.approx(want, rel=0.02), (k, inside.mean(), want)
