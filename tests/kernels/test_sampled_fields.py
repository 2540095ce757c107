"""Sampled volumes, meshes and images in the design graph: generated Warp code (CPU) against the numpy
reference, the data at voxel centres, the affine placement and analytic shapes."""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest
import trimesh
import warp as wp
from pydicom.data import get_testdata_file

import wfab as wf
from wfab.analysis.catalog import attribute_catalog
from wfab.analysis.reference import evaluate
from wfab.kernels.launch import compiled
from wfab.kernels.sampling import attribute_requests
from wfab.sampled import sources as sampled
from wfab.sampled.volumes import mesh_from_arrays, read_dicom, read_nifti, read_nvdb

ROCKS = os.path.join(os.path.dirname(wp.__file__), "examples", "assets", "rocks.nvdb")
NIFTI = os.path.join(os.path.dirname(__import__("nibabel").__file__), "tests", "data", "anatomical.nii")


def voxel_centres(volume, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """World centres (n, 3) and the matching values of every ``stride``-th voxel."""
    nz, ny, nx = volume.shape_zyx
    k, j, i = np.meshgrid(*(np.arange(0, n, stride) for n in (nz, ny, nx)), indexing="ij")
    ijk = np.stack([i, j, k], axis=-1).reshape(-1, 3)
    return volume.index_to_world(ijk), volume.data[ijk[:, 2], ijk[:, 1], ijk[:, 0]]


def assert_kernel_matches_reference(design, points, names, atol=1e-4):
    result = wf.sample(design, points, names, device="cpu")
    sdf, values, defined = evaluate(design, points, names)
    np.testing.assert_allclose(result.sdf, sdf, atol=atol)
    for name in names:
        np.testing.assert_array_equal(result.defined[name], defined[name])
        inside = defined[name]
        scale = max(1.0, float(np.abs(values[name][inside]).max(initial=0.0)))
        np.testing.assert_allclose(result.values[name][inside], values[name][inside], atol=atol * scale)
    return result


def test_array_volume_placement_values_and_outside_policies(rng):
    data = rng.normal(size=(5, 6, 7)).astype(np.float32)
    shape = sampled.volume(data, attribute="density", spacing=(1.0, 2.0, 0.5), origin=(1, 2, 3))
    lo, hi = shape.bounds()
    np.testing.assert_allclose(lo, [0.5, 1.0, 2.75])
    np.testing.assert_allclose(hi, [7.5, 13.0, 5.25])
    points = rng.uniform(-1, 16, size=(3000, 3))
    result = assert_kernel_matches_reference(shape, points, ["density"])
    assert result.defined["density"].any() and not result.defined["density"].all()
    # at voxel centres the field is the data itself
    centres = np.array([[1 + i * 1.0, 2 + j * 2.0, 3 + k * 0.5] for k, j, i in [(0, 0, 0), (2, 3, 4), (4, 5, 6)]])
    values = wf.sample(shape, centres, ["density"], device="cpu").values["density"]
    np.testing.assert_allclose(values, [data[0, 0, 0], data[2, 3, 4], data[4, 5, 6]], rtol=1e-6)
    # a bigger body carrying the field shows the outside policies
    far = np.array([[30.0, 30.0, 30.0]])
    for policy, expected in (("clamp", data[4, 5, 6]), ("constant", -7.0)):
        field = sampled.volume(data, attribute="density", spacing=(1.0, 2.0, 0.5), origin=(1, 2, 3),
                               outside=policy, outside_value=-7.0).field()
        body = wf.box(100).with_attribute("density", field)
        got = wf.sample(body, far, ["density"], device="cpu")
        assert got.defined["density"][0]
        np.testing.assert_allclose(got.values["density"][0], expected, rtol=1e-6)
    undefined = wf.box(100).with_attribute("density", shape.field())
    assert not wf.sample(undefined, far, ["density"], device="cpu").defined["density"][0]


def test_vector_volume_is_rgba_and_transforms_follow(rng):
    data = rng.uniform(size=(3, 4, 5, 4)).astype(np.float32)
    shape = sampled.volume(data, attribute="color_rgba", spacing=2.0)
    moved = shape.rotate(30, (1, 1, 0)).translate((5, -3, 2))
    points = rng.uniform(-10, 15, size=(2000, 3))
    assert_kernel_matches_reference(moved, points, ["color_rgba"])
    centre = wf.sample(shape, [[4.0, 6.0, 2.0]], ["color_rgba"], device="cpu").values["color_rgba"][0]
    np.testing.assert_allclose(centre, data[1, 3, 2], rtol=1e-6)


def test_ct_small_values_at_voxel_centres_and_reference(rng):
    path = get_testdata_file("CT_small.dcm")
    ct = sampled.volume(path)
    truth = read_dicom(path)
    centres, values = voxel_centres(truth, stride=7)
    got = wf.sample(ct, centres, ["radiodensity"], device="cpu")
    assert got.defined["radiodensity"].all()
    np.testing.assert_allclose(got.values["radiodensity"], values, atol=1e-2)
    lo, hi = ct.bounds()
    np.testing.assert_allclose(np.array([lo, hi]), np.array(truth.world_bounds()), atol=1e-4)
    assert_kernel_matches_reference(ct, rng.uniform(lo - 2, hi + 2, size=(2000, 3)), ["radiodensity"])


def test_rtdose_multiframe_and_nifti_affine(rng):
    for path, name in ((get_testdata_file("rtdose.dcm"), "dose"), (NIFTI, "value")):
        truth = read_dicom(path) if path.endswith(".dcm") else read_nifti(path)
        if name == "dose":
            wf.declare_attribute("dose", "scalar", "Gy")
        shape = sampled.volume(path, attribute=name)
        centres, values = voxel_centres(truth, stride=3)
        got = wf.sample(shape, centres, [name], device="cpu")
        np.testing.assert_allclose(got.values[name], values, rtol=1e-5, atol=1e-5)
        lo, hi = shape.bounds()
        assert_kernel_matches_reference(shape, rng.uniform(lo - 3, hi + 3, size=(2000, 3)), [name])
    np.testing.assert_allclose(sampled.volume(NIFTI).bounds()[0], [32 - 2 * 32.5, -41, -17])  # x axis flipped


def test_nanovdb_rocks_matches_reference_and_voxels(rng):
    rocks = sampled.volume(ROCKS)
    grid = read_nvdb(ROCKS, device="cpu")
    lo, hi = rocks.bounds()
    np.testing.assert_allclose(np.array([lo, hi]), np.array(grid.world_bounds()), atol=1e-5)
    assert_kernel_matches_reference(rocks, rng.uniform(lo - 1, hi + 1, size=(3000, 3)), ["surface"])
    ijk = rng.integers(grid.index_bounds[0], np.asarray(grid.index_bounds[1]) + 1, size=(200, 3))
    world = ijk @ grid.index_to_world[:3, :3].T + grid.index_to_world[:3, 3]
    got = wf.sample(rocks, world, ["surface"], device="cpu").values["surface"]
    np.testing.assert_allclose(got, grid.sample_world(world, linear=False), atol=1e-5)


@pytest.mark.skipif(shutil.which("vdb_tool") is None, reason="vdb_tool (libopenvdb-tools) not installed")
def test_openvdb_named_grids_become_attributes(tmp_path, rng):
    path = tmp_path / "smoke.vdb"
    subprocess.run(["vdb_tool", "-quiet", "-sphere", "voxel=0.5", "radius=5", "name=density", "-sphere",
                    "voxel=0.5", "radius=4", "center=(2,0,0)", "name=temperature", "-write", str(path)],
                   check=True)
    smoke = sampled.volume(path)
    assert {"density:scalar", "temperature:scalar"} <= set(attribute_catalog(smoke.node))
    points = rng.uniform(-7, 8, size=(2000, 3))
    result = assert_kernel_matches_reference(smoke, points, ["density", "temperature"])
    # level sets: 0 on the sphere surfaces
    on = wf.sample(smoke, [[5.0, 0, 0], [6.0, 0, 0]], ["density", "temperature"], device="cpu")
    np.testing.assert_allclose(on.values["density"][0], 0.0, atol=1e-4)
    np.testing.assert_allclose(on.values["temperature"][1], 0.0, atol=1e-4)
    assert result.defined["density"].any()
    ball = smoke.threshold(0.0, attribute="density", inside="below")
    sdf = wf.sample(ball, points, [], device="cpu").sdf
    near = np.abs(np.linalg.norm(points, axis=1) - 5) < 1.0
    np.testing.assert_allclose(sdf[near], np.linalg.norm(points[near], axis=1) - 5, atol=0.2)


def sphere_volume(radius=6.0, pitch=0.5, size=32):
    axis = (np.arange(size) - (size - 1) / 2) * pitch
    z, y, x = np.meshgrid(axis, axis, axis, indexing="ij")
    values = (100.0 * (radius - np.sqrt(x * x + y * y + z * z))).astype(np.float32)
    return sampled.volume(values, attribute="radiodensity", spacing=pitch, origin=(axis[0],) * 3)


def test_threshold_geometry_is_a_signed_distance_and_keeps_attributes(rng):
    body = sphere_volume().threshold(0.0)
    points = rng.uniform(-7.5, 7.5, size=(3000, 3))
    result = assert_kernel_matches_reference(body, points, ["radiodensity"], atol=2e-4)
    truth = np.linalg.norm(points, axis=1) - 6.0
    near, band = np.abs(truth) < 1.0, np.abs(truth) < 2.0  # threshold_sdf is sub-voxel near the surface
    np.testing.assert_allclose(result.sdf[near], truth[near], atol=0.05)
    np.testing.assert_allclose(result.sdf[band], truth[band], atol=0.25)
    assert result.defined["radiodensity"][np.linalg.norm(points, axis=1) < 5.9].all()
    grown = body.offset(1.0) - wf.box(20).translate((10, 0, 0))
    sdf = wf.sample(grown, [[-6.95, 0, 0], [-7.05, 0, 0], [0.5, 0, 0]], [], device="cpu").sdf
    assert sdf[0] < 0 < sdf[1] and sdf[2] > 0


def test_data_identity_and_no_recompile(rng):
    data = rng.normal(size=(4, 4, 4)).astype(np.float32)
    first = sampled.volume(data, attribute="density")
    second = sampled.volume(data * 2, attribute="density")
    assert first.key != second.key and first.key == sampled.volume(data.copy(), attribute="density").key
    moved = sampled.volume(data, attribute="density", origin=(1, 0, 0))
    assert moved.key != first.key
    requests = attribute_requests(first, ["density"])
    a, b = compiled(first.node, requests), compiled(second.node, requests)
    assert a.source == b.source and a.module is b.module  # data values never change the code
    twice = first | first.translate((10, 0, 0))
    program = compiled(twice.node, requests).program
    assert len(program.extra_args) == 1  # the same data object is one kernel input
    between = wf.sample(twice, [[11.5, 1.5, 1.5]], ["density"], device="cpu").values["density"]
    np.testing.assert_allclose(between, np.mean(data[1:3, 1:3, 1:3]), rtol=1e-5)  # trilinear midpoint


@pytest.fixture(scope="module")
def icosphere():
    return trimesh.creation.icosphere(subdivisions=4, radius=10.0)


def facet_error(mesh) -> float:
    return 10.0 - float(np.linalg.norm(mesh.triangles_center, axis=1).min())


def test_mesh_sdf_in_graph_matches_analytic_sphere(icosphere, rng):
    points = rng.uniform(-15, 15, size=(4000, 3))
    truth = np.linalg.norm(points, axis=1) - 10.0
    gap = facet_error(icosphere) + 1e-4
    banded = sampled.mesh(icosphere)
    result = assert_kernel_matches_reference(banded, points, [])
    sure = np.abs(truth) > gap
    np.testing.assert_array_equal(result.sdf[sure] <= 0, truth[sure] <= 0)
    band = 0.02 * np.linalg.norm(np.ptp(icosphere.vertices, axis=0))
    near = np.abs(truth) < band - gap
    np.testing.assert_allclose(result.sdf[near], truth[near], atol=gap)
    far = np.abs(truth) > band + gap
    assert np.all(np.abs(result.sdf[far]) <= np.abs(truth[far]) + gap)  # a lower bound beyond the band
    exact = wf.sample(sampled.mesh(icosphere, exact_within=np.inf), points, [], device="cpu").sdf
    np.testing.assert_allclose(exact, truth, atol=gap)


def test_mesh_offset_widens_the_band_and_booleans_with_analytic(icosphere, rng):
    points = rng.uniform(-16, 16, size=(3000, 3))
    truth = np.linalg.norm(points, axis=1) - 10.0
    gap = facet_error(icosphere) + 1e-4
    grown = sampled.mesh(icosphere).offset(3.0)
    sdf = wf.sample(grown, points, [], device="cpu").sdf
    near = np.abs(truth - 3.0) < 0.5
    np.testing.assert_allclose(sdf[near], truth[near] - 3.0, atol=gap)
    design = (sampled.mesh(icosphere) - wf.box(12).translate((8, 0, 0))) | wf.sphere(3).translate((0, 0, 11))
    result = assert_kernel_matches_reference(design, points, [])
    analytic = wf.sphere(10) - wf.box(12).translate((8, 0, 0)) | wf.sphere(3).translate((0, 0, 11))
    expected = wf.sample(analytic, points, [], device="cpu").sdf
    sure = np.abs(expected) > gap
    np.testing.assert_array_equal(result.sdf[sure] <= 0, expected[sure] <= 0)


def test_box_mesh_and_graded_attribute_of_distance(rng):
    cube = trimesh.creation.box(extents=(10, 6, 4))
    points = rng.uniform(-7, 7, size=(3000, 3))
    graded = sampled.mesh(cube).with_attribute("shore_hardness", 30 - 10 * wf.D)
    result = wf.sample(graded, points, ["shore_hardness"], device="cpu")
    truth = wf.sample(wf.box((10, 6, 4)), points, [], device="cpu").sdf
    np.testing.assert_allclose(result.sdf, truth, atol=1e-4)  # exact everywhere: a field of D needs it
    inside = truth < -1e-3
    np.testing.assert_allclose(result.values["shore_hardness"][inside], 30 - 10 * truth[inside], atol=1e-3)


def test_mesh_with_small_hole_keeps_its_sign(icosphere, rng):
    faces = icosphere.faces[np.linalg.norm(icosphere.triangles_center - [0, 0, 10], axis=1) > 1.2]
    holed = sampled.mesh(mesh_from_arrays(icosphere.vertices, faces))
    points = rng.uniform(-8.5, 8.5, size=(2000, 3))
    points = points[np.linalg.norm(points, axis=1) < 8.5]
    assert np.all(wf.sample(holed, points, [], device="cpu").sdf < 0)


def test_mesh_vertex_colours_read_back(icosphere):
    mesh = icosphere.copy()
    colours = np.clip(mesh.vertices / 20 + 0.5, 0, 1)
    mesh.visual.vertex_colors = (colours * 255).round().astype(np.uint8)
    coloured = sampled.mesh(mesh)
    at = mesh.vertices[::37] * 0.999
    result = assert_kernel_matches_reference(coloured, at, ["color_rgba"])
    expected = (colours[::37] * 255).round() / 255
    np.testing.assert_allclose(result.values["color_rgba"][:, :3], expected, atol=0.02)
    np.testing.assert_allclose(result.values["color_rgba"][:, 3], 1.0)


def test_image_plate_colours_and_orientation(tmp_path, rng):
    from PIL import Image

    pixels = rng.integers(0, 256, size=(4, 6, 3), dtype=np.uint8)
    path = tmp_path / "picture.png"
    Image.fromarray(pixels).save(path)
    plate = sampled.image_plate(path, size=(60, 40), thickness=2)
    np.testing.assert_allclose(np.array(plate.bounds()), [[-30, -20, -1], [30, 20, 1]])
    rows, cols = np.meshgrid(np.arange(4), np.arange(6), indexing="ij")
    centres = np.stack([-25 + 10 * cols.ravel(), 15 - 10 * rows.ravel(), np.full(24, 0.5)], axis=1)
    result = assert_kernel_matches_reference(plate, centres, ["color_rgba"])
    np.testing.assert_allclose(result.values["color_rgba"][:, :3] * 255, pixels.reshape(-1, 3), atol=1e-3)
    relief = sampled.height_map(path, (60, 40), max_height=5.0)
    grey = (pixels / 255.0) @ [0.2126, 0.7152, 0.0722]
    tops = np.column_stack([centres[:, :2], 5.0 * grey.ravel()])
    sdf = assert_kernel_matches_reference(relief, tops, []).sdf
    np.testing.assert_allclose(sdf, 0.0, atol=1e-4)
    below = wf.sample(relief, tops - [0, 0, 0.01], [], device="cpu").sdf
    assert np.all(below[grey.ravel() > 0.01] < 0)
