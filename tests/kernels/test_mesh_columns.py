"""The grid fast path for meshes: one +z ray per voxel column gives the sign; results match the
per-point path (exact winding-number sign) and the numpy reference."""

import numpy as np
import pytest
import trimesh

import wfab as wf
from wfab.analysis.reference import evaluate


def grid_points(grid):
    zz, yy, xx = np.meshgrid(grid.centres(2), grid.centres(1), grid.centres(0), indexing="ij")
    return np.stack([xx, yy, zz], -1).reshape(-1, 3)


def placed(shape, placement):
    shape = {"plain": shape, "moved": shape.translate((1.0, -2.0, 0.5)).scale(1.5),
             "rotated": shape.rotate(30, (1, 0, 0))}[placement]
    return shape | wf.box((2, 2, 12))  # a boolean with an analytic part


@pytest.mark.parametrize("placement", ["plain", "moved", "rotated"])
def test_grid_sampling_of_a_mesh_matches_points_and_reference(placement):
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=4.0)
    band = 0.02 * float(np.linalg.norm(np.ptp(sphere.vertices, axis=0)))  # the default band (mesh units)
    shape, banded = placed(wf.mesh(sphere), placement), placed(wf.mesh(sphere, exact_within=band), placement)
    grid = wf.Grid.covering(shape, 0.3)
    sdf = np.concatenate([s.sdf for s in wf.sample_grid(shape, grid, device="cpu", slab_layers=7)]).ravel()
    points = grid_points(grid)
    # points with the same fixed band as the grid kernels: the same values everywhere
    np.testing.assert_allclose(sdf, wf.sample(banded, points, device="cpu").sdf, atol=1e-4)
    np.testing.assert_allclose(sdf, evaluate(banded, points)[0], atol=1e-4)
    # default points are exact: equal within the band, and the grid's value is a lower bound beyond it
    per_point = wf.sample(shape, points, device="cpu").sdf
    reference = evaluate(shape, points)[0]
    np.testing.assert_allclose(per_point, reference, atol=1e-4)
    on_surface = np.abs(reference) < 1e-4  # float32 kernel vs float64 reference
    assert np.array_equal((sdf <= 0) | on_surface, (reference <= 0) | on_surface)
    scale = 1.5 if placement == "moved" else 1.0
    near = np.abs(reference) < 0.99 * band * scale
    np.testing.assert_allclose(sdf[near], per_point[near], atol=1e-4)
    assert np.all(np.abs(sdf) <= np.abs(per_point) + 1e-4)
    assert np.any(np.abs(sdf) < np.abs(per_point) - 1.0)  # the grid is banded, the points are not


def test_column_path_is_used_only_in_grid_kernels():
    from wfab.kernels.launch import compiled

    shape = wf.mesh(trimesh.creation.box((2, 2, 2))).translate((3, 0, 0))
    program = compiled(shape.node, [])
    assert "mesh_signed_distance_tiles" in program.source.split("def sample_grid")[1]
    assert "mesh_signed_distance_tiles" not in program.source.split("def sample_grid")[0]
    turned = compiled(shape.rotate(10, (0, 1, 0)).node, [])
    assert "mesh_signed_distance_tiles" not in turned.source


def test_inkjet_uses_sign_only_columns_and_agrees_with_the_sampler(tmp_path):
    from wfab.compilers.inkjet.options import InkjetOptions
    from wfab.compilers.inkjet.planning import make_plan
    from wfab.compilers.inkjet.slab_kernel import InkjetKernel

    part = wf.mesh(trimesh.creation.icosphere(subdivisions=3, radius=3.0)).translate((0.5, 0, 0))
    design = part.with_attribute("volume_fractions", wf.fractions(vero=1.0))
    manifest = wf.compile(design, "inkjet", tmp_path / "m", coarse=True, device="cpu", gcvf=False).to_dict()
    nx, ny, nz = manifest["grid"]["shape_xyz"]
    grid = wf.Grid(tuple(manifest["grid"]["origin_mm"]), tuple(manifest["grid"]["voxel_mm"]), (nx, ny, nz))
    inside = sum(int(s.inside.sum()) for s in wf.sample_grid(design, grid, device="cpu"))
    assert manifest["voxels"]["inside"] == inside > 0
    plan = make_plan(design, InkjetOptions(coarse=True, device="cpu"))
    assert "mesh_sign_from_columns" in "\n".join(InkjetKernel(plan).program.lines)
    graded = part.with_attribute("volume_fractions", wf.fractions(vero=wf.clamp(-wf.D, 0.0, 1.0), agilus30=1.0))
    plan = make_plan(graded, InkjetOptions(coarse=True, device="cpu"))
    assert "mesh_sign_from_columns" not in "\n".join(InkjetKernel(plan).program.lines)  # D needs distances
