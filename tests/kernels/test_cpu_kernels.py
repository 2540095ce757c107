"""The CPU grid kernels: the flat voxel kernel, the row kernel (with row-invariant statements hoisted) and
the point kernel give the same bytes, and agree with the numpy reference."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import wfab as wf
from wfab.analysis.reference import evaluate
from wfab.kernels.cpu_kernels import split_row_invariant, voxel_kernel_fits
from wfab.kernels.launch import compiled
from wfab.kernels.sampling import attribute_requests, split_outputs


def blob():
    return wf.union(wf.box((40.0, 40.0, 40.0)), wf.sphere(24.0).translate((18.0, 6.0, 0.0)), k=4.0).rotate(
        30.0, (1.0, 1.0, 0.0))


def graded():
    return wf.box((10, 4, 3)).with_attribute("shore_hardness", wf.linear(60, 80, (-5, 0, 0), (5, 0, 0)))


def mixed():
    body = wf.difference(wf.sphere(5.0), wf.cylinder(1.5, 12.0), k=0.5)
    body = body.with_attribute("volume_fractions", wf.fractions(vero=0.5 + 0.05 * wf.X, agilus30=0.5 - 0.05 * wf.X))
    return body.with_attribute("color_rgba", wf.vec4(0.2, 0.5 + 0.02 * wf.Z, 0.8, 1.0)).shell(0.8)


DESIGNS = {"blob": (blob, []), "graded": (graded, ["shore_hardness"]),
           "mixed": (mixed, ["volume_fractions", "color_rgba"])}


def grid_outputs(program, grid, flat: bool):
    """One slab of the whole grid through the voxel (``flat``) or the row kernel."""
    saved, program.flat = program.flat, flat
    try:
        nx, ny, nz = grid.shape
        return program.run_grid(grid.origin, grid.voxel, 0, (nz, ny, nx), "cpu")
    finally:
        program.flat = saved


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_voxel_row_and_point_kernels_give_the_same_bytes(name):
    make, attributes = DESIGNS[name]
    design = make()
    requests = attribute_requests(design, attributes)
    program = compiled(design.node, requests)
    assert program.flat, "primitives and fields have no multi-dimensional inputs"
    grid = wf.Grid.covering(design, max(float(np.max(design.bounds()[1] - design.bounds()[0])) / 23, 0.1))
    voxels, rows = grid_outputs(program, grid, True), grid_outputs(program, grid, False)
    written = 3 if requests else 1  # without attributes the value and flag arrays are placeholders
    for a, b in zip(voxels[:written], rows[:written], strict=True):
        assert a.tobytes() == b.tobytes()
    # the same voxel centres as the kernels compute them (float32, no fused multiply-add), through points
    nx, ny, nz = grid.shape
    axes = [(np.arange(n, dtype=np.float32) + np.float32(0.5)) * np.float32(v) + np.float32(o)
            for n, v, o in zip(grid.shape, grid.voxel, grid.origin, strict=True)]
    zz, yy, xx = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    points = np.stack([xx, yy, zz], axis=-1).reshape(-1, 3)
    sdf, values, defined = program.run_points(points, "cpu")
    assert sdf.tobytes() == voxels[0].reshape(-1).tobytes()
    if requests:
        assert values.tobytes() == voxels[1].reshape(len(points), -1).tobytes()
        assert defined.tobytes() == voxels[2].reshape(len(points), -1).tobytes()
    # and against the numpy twin of the semantics
    ref_sdf, ref_values, ref_defined = evaluate(design, points.astype(np.float64), attributes)
    np.testing.assert_allclose(sdf, ref_sdf, atol=2e-4 * max(1.0, float(np.abs(ref_sdf).max())))
    got_values, got_defined = split_outputs(requests, values, defined)
    for request in requests:
        clear = np.abs(ref_sdf) > 1e-3  # the defined flag flips on the surface itself
        assert np.array_equal(got_defined[request.name][clear], ref_defined[request.name][clear])
        inside = got_defined[request.name] & ref_defined[request.name]
        np.testing.assert_allclose(got_values[request.name][inside], ref_values[request.name][inside], atol=1e-4)


def test_designs_with_multi_dimensional_inputs_keep_the_row_kernel():
    mesh = wf.mesh(trimesh.creation.box((2, 2, 2)))
    assert not voxel_kernel_fits(compiled(mesh.node, []).grid_program)
    assert voxel_kernel_fits(compiled(graded().node, attribute_requests(graded(), None)).grid_program)
    grid = wf.Grid.covering(mesh, 0.25)
    sdf = np.concatenate([s.sdf for s in wf.sample_grid(mesh, grid, device="cpu")])
    inside = (sdf <= 0).sum() * 0.25**3
    assert abs(inside - 8.0) < 0.5  # a 2 mm cube by the row kernel with the mesh's column inputs


def test_row_invariant_statements_are_the_ones_not_reading_the_row_position():
    lines = ["c1 = params[0]", "p2 = p - wp.vec3(c1, c1, c1)", "m3 = wp.max(c1, 0.5)", "d4 = sdf_sphere(p2, m3)",
             "t5 = k // slab2[0]", "t6 = i // slab2[2]", "v7 = t5 + t6", "v8 = t5 * 2"]
    invariant, per_voxel = split_row_invariant(lines)
    assert invariant == ["c1 = params[0]", "m3 = wp.max(c1, 0.5)", "t5 = k // slab2[0]", "v8 = t5 * 2"]
    assert per_voxel == ["p2 = p - wp.vec3(c1, c1, c1)", "d4 = sdf_sphere(p2, m3)", "t6 = i // slab2[2]",
                         "v7 = t5 + t6"]
    assert split_row_invariant(["if x:", "c1 = params[0]"]) == ([], ["if x:", "c1 = params[0]"])
