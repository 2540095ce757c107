"""Mesh grid fast paths on CUDA give the CPU results (run on the GPU machine): the column classification
bit for bit, the tile distances and a depth-graded mesh's values to float32 rounding."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import wfab as wf
from wfab.kernels.mesh_sdf import MeshSdf
from wfab.sampled.volumes import mesh_from_arrays

pytestmark = pytest.mark.gpu


@pytest.fixture(scope="module")
def capsule():
    return trimesh.creation.capsule(height=30.0, radius=8.0, count=[24, 24])


def test_columns_and_tile_distances_cpu_equal_cuda(capsule):
    data = mesh_from_arrays(capsule.vertices, capsule.faces)
    origin, spacing, shape = (-8.3, -8.6, -23.4), (0.042333, 0.084667, 0.027), (96, 160, 360)
    cpu, gpu = MeshSdf(data, device="cpu"), MeshSdf(data, device="cuda:0")
    inside = [sdf.classify_columns(origin, spacing, shape).numpy() for sdf in (cpu, gpu)]
    np.testing.assert_array_equal(inside[0], inside[1])
    for band in (5.0, 1.0e30):
        grids = [sdf.grid_sdf(origin, spacing, shape, band) for sdf in (cpu, gpu)]
        np.testing.assert_allclose(grids[1], grids[0], rtol=4e-6, atol=4e-6)


def test_graded_mesh_grid_cpu_equals_cuda(capsule):
    design = wf.mesh(capsule).with_attribute("shore_hardness", wf.clamp(45.0 - 8.0 * wf.D, 45.0, 85.0))
    grid = wf.Grid((-8.2, -8.2, -23.2), (0.1, 0.1, 0.1), (164, 164, 464))
    runs = [list(wf.sample_grid(design, grid, ["shore_hardness"], device=device)) for device in ("cpu", "cuda:0")]
    sdf_cpu, sdf_gpu = (np.concatenate([s.sdf for s in run]) for run in runs)
    np.testing.assert_array_equal(sdf_cpu <= 0, sdf_gpu <= 0)
    np.testing.assert_allclose(sdf_gpu, sdf_cpu, rtol=4e-6, atol=4e-6)
    values = [np.concatenate([s.values["shore_hardness"] for s in run]) for run in runs]
    np.testing.assert_allclose(values[1], values[0], atol=1e-4)
