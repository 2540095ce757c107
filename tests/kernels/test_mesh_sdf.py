"""Mesh signed distance on the Warp CPU device against analytic shapes, trimesh and the BVH query."""

from __future__ import annotations

import ast

import numpy as np
import pytest
import trimesh
import warp as wp

import wfab as wf
from wfab.kernels import mesh_tiles
from wfab.kernels.mesh_sdf import MeshSdf
from wfab.sampled.volumes import mesh_from_arrays, read_mesh

RADIUS = 10.0


def box_sdf(points: np.ndarray, half: np.ndarray) -> np.ndarray:
    q = np.abs(points) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


@pytest.fixture(scope="module")
def icosphere():
    return trimesh.creation.icosphere(subdivisions=4, radius=RADIUS)


@pytest.fixture(scope="module")
def sphere_sdf(icosphere):
    return MeshSdf(mesh_from_arrays(icosphere.vertices, icosphere.faces), device="cpu")


def facet_error(mesh) -> float:
    """Largest gap between the sphere and its facets: radius minus the smallest face-centre radius."""
    return RADIUS - float(np.linalg.norm(mesh.triangles_center, axis=1).min())


@pytest.mark.parametrize("sign", ["winding", "normal", "parity"])
def test_sphere_distance_within_facet_error(sphere_sdf, icosphere, sign):
    points = np.random.default_rng(0).uniform(-15, 15, size=(4000, 3))
    truth = np.linalg.norm(points, axis=1) - RADIUS
    distance = sphere_sdf.signed_distance(points, sign)
    gap = facet_error(icosphere)
    assert np.abs(distance - truth).max() <= gap + 1e-4
    clear = np.abs(truth) > gap + 1e-4
    np.testing.assert_array_equal(np.sign(distance[clear]), np.sign(truth[clear]))


def test_box_distance_exact():
    box = trimesh.creation.box((10.0, 8.0, 6.0))
    sdf = MeshSdf(mesh_from_arrays(box.vertices, box.faces), device="cpu")
    points = np.random.default_rng(1).uniform(-9, 9, size=(4000, 3))
    np.testing.assert_allclose(sdf.signed_distance(points), box_sdf(points, np.array([5.0, 4.0, 3.0])),
                               atol=1e-4)


def test_winding_sign_survives_small_hole(icosphere):
    keep = np.ones(len(icosphere.faces), bool)
    keep[np.argsort(-icosphere.triangles_center[:, 2])[:6]] = False  # open a hole at the north pole
    holed = MeshSdf(mesh_from_arrays(icosphere.vertices, icosphere.faces[keep]), device="cpu")
    points = np.random.default_rng(2).normal(size=(3000, 3))
    points *= (np.random.default_rng(3).uniform(0, 14, size=3000) / np.linalg.norm(points, axis=1))[:, None]
    truth = np.linalg.norm(points, axis=1) - RADIUS
    clear = np.abs(truth) > 1.0
    distance = holed.signed_distance(points, "winding")
    np.testing.assert_array_equal(np.sign(distance[clear]), np.sign(truth[clear]))


@pytest.mark.parametrize("rule", ["winding", "parity"])
def test_column_classifier_agrees_with_exact(sphere_sdf, rule):
    origin, spacing, shape, band = (-12.0, -12.5, -11.0), (0.5, 0.6, 0.55), (40, 42, 48), 1.5
    grid = sphere_sdf.grid_sdf(origin, spacing, shape, band, rule=rule)
    k, j, i = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    centres = np.stack([i, j, k], axis=-1).reshape(-1, 3) * spacing + origin
    exact = sphere_sdf.signed_distance(centres, "winding").reshape(shape)
    np.testing.assert_allclose(grid, np.clip(exact, -band, band), atol=1e-4)


def test_slabs_stream_to_the_same_grid(sphere_sdf):
    origin, spacing, shape = (-11.0, -11.0, -11.0), (0.7, 0.7, 0.7), (32, 32, 32)
    whole = sphere_sdf.grid_sdf(origin, spacing, shape, 2.0)
    slabs = [sphere_sdf.grid_sdf(origin, spacing, (8, 32, 32), 2.0, k_start=k) for k in range(0, 32, 8)]
    np.testing.assert_array_equal(np.concatenate(slabs), whole)


def test_box_on_grid_lines_classified(tmp_path):
    box = trimesh.creation.box((10.0, 8.0, 6.0))
    sdf = MeshSdf(mesh_from_arrays(box.vertices, box.faces), device="cpu")
    origin, spacing, shape = (-7.0, -6.0, -5.0), (0.5, 0.5, 0.5), (21, 25, 29)  # faces on voxel centres
    grid = sdf.grid_sdf(origin, spacing, shape, 2.0, rule="parity")
    k, j, i = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    centres = np.stack([i, j, k], axis=-1).reshape(-1, 3) * spacing + origin
    truth = box_sdf(centres, np.array([5.0, 4.0, 3.0])).reshape(shape)
    np.testing.assert_allclose(grid, np.clip(truth, -2.0, 2.0), atol=1e-4)


def test_vertex_colour_interpolated(tmp_path, icosphere):
    colours = np.clip((icosphere.vertices / RADIUS + 1) * 127.5, 0, 255).astype(np.uint8)
    coloured = icosphere.copy()
    coloured.visual.vertex_colors = np.column_stack([colours, np.full(len(colours), 255, np.uint8)])
    coloured.export(tmp_path / "ball.ply")
    sdf = MeshSdf.from_file(tmp_path / "ball.ply", device="cpu")
    faces = sdf.mesh_data.faces[:50]
    corners = sdf.mesh_data.vertices[faces]
    weights = np.random.default_rng(4).dirichlet([1, 1, 1], size=50)
    surface = np.einsum("nk,nkc->nc", weights, corners)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    points = surface + 0.01 * normal / np.linalg.norm(normal, axis=1, keepdims=True)
    expected = np.einsum("nk,nkc->nc", weights, sdf.mesh_data.vertex_colors[faces])
    np.testing.assert_allclose(sdf.surface_color(points), expected, atol=2e-3)


def test_texture_colour_via_uv():
    vertices = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]], float)
    mesh = mesh_from_arrays(vertices, [[0, 1, 2]])
    texture = np.zeros((2, 2, 4), np.float32)
    texture[1, 0] = [1, 0, 0, 1]  # bottom-left texel: v near 0, u near 0
    texture[0, 1] = [0, 0, 1, 1]  # top-right texel
    mesh = type(mesh)(mesh.vertices, mesh.faces, uvs=np.array([[0.25, 0.25], [0.75, 0.25], [0.25, 0.75]],
                                                              np.float32), texture=texture)
    colour = MeshSdf(mesh, device="cpu").surface_color(np.array([[0.0, 0.0, 1.0], [0.0, 10.0, 1.0]]))
    np.testing.assert_allclose(colour[0], [1, 0, 0, 1], atol=1e-5)
    np.testing.assert_allclose(colour[1], [0, 0, 0, 0], atol=1e-5)  # (0.25, 0.75): top-left texel, black


@pytest.mark.parametrize("suffix", ["stl", "obj", "glb", "3mf"])
def test_formats_round_trip_distance(tmp_path, suffix, icosphere):
    if suffix == "3mf":
        pytest.importorskip("lxml")
    scale = 1e-3 if suffix == "glb" else 1.0  # glTF is metres by specification
    exported = icosphere.copy()
    exported.apply_scale(scale)
    exported.export(tmp_path / f"ball.{suffix}")
    mesh = read_mesh(tmp_path / f"ball.{suffix}")
    np.testing.assert_allclose(np.linalg.norm(mesh.vertices, axis=1), RADIUS, rtol=1e-5)
    sdf = MeshSdf(mesh, device="cpu")
    np.testing.assert_allclose(sdf.signed_distance(np.array([[0, 0, 0], [0, 0, 20.0]])), [-RADIUS, RADIUS],
                               atol=facet_error(icosphere) + 1e-4)


def test_scene_concatenated(tmp_path, icosphere):
    box = trimesh.creation.box((2.0, 2.0, 2.0))
    box.apply_translation((30.0, 0, 0))
    trimesh.Scene([icosphere.copy(), box]).export(tmp_path / "scene.obj")
    sdf = MeshSdf.from_file(tmp_path / "scene.obj", device="cpu")
    np.testing.assert_allclose(sdf.signed_distance(np.array([[30.0, 0, 0], [0, 0, 0]])), [-1.0, -RADIUS],
                               atol=facet_error(icosphere) + 1e-4)


# -- grid tiles: exact distance from per-tile candidate triangles ---------------------------------------
CAPSULE_RADIUS, CAPSULE_HEIGHT = 8.0, 30.0


@pytest.fixture(scope="module")
def capsule():
    return trimesh.creation.capsule(height=CAPSULE_HEIGHT, radius=CAPSULE_RADIUS, count=[16, 16])


@pytest.fixture(scope="module")
def capsule_sdf(capsule):
    return MeshSdf(mesh_from_arrays(capsule.vertices, capsule.faces), device="cpu")


def capsule_distance(points: np.ndarray) -> np.ndarray:
    """Analytic signed distance of the capsule trimesh builds (hemisphere centres at z = +-height / 2)."""
    axis_z = np.clip(points[:, 2], -CAPSULE_HEIGHT / 2, CAPSULE_HEIGHT / 2)
    offset = points - np.column_stack([np.zeros_like(axis_z), np.zeros_like(axis_z), axis_z])
    return np.linalg.norm(offset, axis=1) - CAPSULE_RADIUS


def capsule_facet_error(capsule) -> float:
    """How far the facets stray from the true capsule (vertices lie on it): the distance of the worst of
    many points spread over every triangle (bounds the distance error on both sides)."""
    steps = np.linspace(0.0, 1.0, 9)
    weights = np.array([(a, b, 1 - a - b) for a in steps for b in steps if a + b <= 1 + 1e-12])
    points = np.einsum("wk,fkc->fwc", weights, capsule.triangles).reshape(-1, 3)
    return float(np.abs(capsule_distance(points)).max())


@wp.kernel
def _tiles_against_bvh(mesh: wp.uint64, faces: mesh_tiles.MeshFaces, centre0: wp.vec3, spacing: wp.vec3,
                       band: float, tiles: wp.array4d(dtype=wp.float32), dims: wp.vec3i,
                       by_tiles: wp.array3d(dtype=wp.float32), by_bvh: wp.array3d(dtype=wp.float32)):
    k, j, i = wp.tid()
    p = centre0 + wp.vec3(float(i) * spacing[0], float(j) * spacing[1], float(k) * spacing[2])
    by_tiles[k, j, i] = mesh_tiles.mesh_tile_distance(mesh, faces, tiles, k // dims[0], j // dims[1], i // dims[2],
                                                      p, band)
    query = wp.mesh_query_point_no_sign(mesh, p, band)
    by_bvh[k, j, i] = -1.0
    if query.result:
        by_bvh[k, j, i] = wp.length(p - wp.mesh_eval_position(mesh, query.face, query.u, query.v))


def tile_and_bvh_distances(sdf: MeshSdf, centre, spacing, shape, band, tile_band=1.0e30, dims=None):
    tiles, dims = sdf.tiles(centre, spacing, shape, band_mm=tile_band, dims=dims)
    outputs = [wp.empty(shape, dtype=wp.float32, device="cpu") for _ in range(2)]
    wp.launch(_tiles_against_bvh, shape, [sdf.mesh.id, sdf.faces, wp.vec3(*centre), wp.vec3(*spacing), band,
                                          tiles, dims], outputs=outputs, device="cpu")
    return outputs[0].numpy(), outputs[1].numpy(), tiles.numpy()


@pytest.mark.parametrize("band", [1.0e30, 3.0])
def test_tile_distances_are_the_bvh_query(capsule_sdf, band):
    centre, spacing, shape = (-9.1, -8.7, -24.3), (0.21, 0.33, 0.29), (168, 54, 88)  # the whole capsule
    by_tiles, by_bvh, tiles = tile_and_bvh_distances(capsule_sdf, centre, spacing, shape, band)
    np.testing.assert_array_equal(by_tiles < 0, by_bvh < 0)  # the same voxels beyond the band
    np.testing.assert_allclose(by_tiles, by_bvh, rtol=2e-6, atol=2e-6)  # only exact ties pick another face
    assert np.mean(by_tiles == by_bvh) > 0.999
    assert (tiles[..., 0] >= 0).mean() > 0.5  # most tiles scan their own list (the rest: the BVH)
    assert np.all(tiles[..., mesh_tiles.HEADER - 1] == np.float32(1.0e30))  # the band the lists serve


def test_tiles_built_for_a_band_serve_it_and_fall_back_beyond(capsule_sdf):
    centre, spacing, shape = (-9.1, -8.7, -24.3), (0.21, 0.33, 0.29), (168, 54, 88)
    for band in (2.0, 6.0):  # lists for 4 mm: exact within 2 mm, the BVH fallback for a 6 mm band
        by_tiles, by_bvh, tiles = tile_and_bvh_distances(capsule_sdf, centre, spacing, shape, band, tile_band=4.0)
        np.testing.assert_array_equal(by_tiles < 0, by_bvh < 0)
        np.testing.assert_allclose(by_tiles, by_bvh, rtol=2e-6, atol=2e-6)
    assert np.all(tiles[..., mesh_tiles.HEADER - 1] == np.float32(4.0))


def test_tile_distances_match_the_analytic_capsule(capsule, capsule_sdf):
    centre, spacing, shape = (-9.3, -9.05, -24.6), (0.37, 0.41, 0.43), (115, 45, 51)
    by_tiles, _, _ = tile_and_bvh_distances(capsule_sdf, centre, spacing, shape, 1.0e30)
    k, j, i = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    points = np.stack([i, j, k], axis=-1).reshape(-1, 3) * spacing + centre
    truth = np.abs(capsule_distance(points))
    np.testing.assert_allclose(by_tiles.ravel(), truth, atol=capsule_facet_error(capsule) + 1e-4)


def test_slabs_of_tiles_stream_to_the_same_grid(capsule_sdf):
    origin, spacing, shape = (-9.0, -9.0, -24.0), (0.5, 0.5, 0.5), (96, 36, 36)
    whole = capsule_sdf.grid_sdf(origin, spacing, shape, 40.0)
    design = wf.mesh(capsule_sdf.mesh_data, exact_within=40.0)
    grid = wf.Grid(tuple(o - s / 2 for o, s in zip(origin, spacing, strict=True)), spacing, shape[::-1])
    slabs = np.concatenate([s.sdf for s in wf.sample_grid(design, grid, device="cpu", slab_layers=8)])
    np.testing.assert_allclose(slabs, whole, atol=2e-5)


# -- sign only: the column classification against the exact query and trimesh ---------------------------
def test_columns_agree_with_exact_sign_and_trimesh_contains(capsule, capsule_sdf):
    pytest.importorskip("rtree")  # trimesh's ray tests need it
    rng = np.random.default_rng(5)
    origin = rng.uniform(-10.5, -9.5, 3) * np.array([1, 1, 2.5])
    spacing = rng.uniform(0.45, 0.6, 3)
    shape = (int(52 / spacing[2]), int(21 / spacing[1]), int(21 / spacing[0]))
    inside = capsule_sdf.classify_columns(origin, spacing, shape).numpy().astype(bool)
    k, j, i = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    centres = np.stack([i, j, k], axis=-1).reshape(-1, 3) * spacing + origin
    exact = capsule_sdf.signed_distance(centres, "winding")
    clear = np.abs(exact) > 1e-4
    np.testing.assert_array_equal(inside.ravel()[clear], exact[clear] < 0)
    some = rng.choice(np.flatnonzero(clear), 2500, replace=False)  # trimesh's test is slow
    np.testing.assert_array_equal(inside.ravel()[some], capsule.contains(centres[some]))
    points = rng.uniform(-10, 10, size=(2500, 3)) * np.array([1, 1, 2.5])
    distance = capsule_sdf.signed_distance(points, "winding")
    away = np.abs(distance) > 1e-4
    np.testing.assert_array_equal(distance[away] < 0, capsule.contains(points)[away])


# -- graded by depth: the band stops where the field stops depending on D ------------------------------
def test_saturating_depth_field_bounds_the_band_and_keeps_values(capsule):
    part = wf.mesh(capsule)
    graded = part.with_attribute("shore_hardness", wf.clamp(45.0 - 8.0 * wf.D, 45.0, 85.0))
    node = graded.node.children[0]
    assert node.static[3] == "exact" and 5.0 <= node.params[6] < 5.01
    unbounded = part.with_attribute("shore_hardness", 30.0 - 2.0 * wf.D).node.children[0]
    assert unbounded.params[6] >= 1e29
    full = wf.mesh(capsule, exact_within=np.inf).with_attribute("shore_hardness",
                                                                 wf.clamp(45.0 - 8.0 * wf.D, 45.0, 85.0))
    grid = wf.Grid((-9.0, -9.0, -24.0), (0.45, 0.45, 0.45), (40, 40, 107))
    slabs = [list(wf.sample_grid(d, grid, ["shore_hardness"], device="cpu")) for d in (graded, full)]
    ours, exact = (np.concatenate([s.values["shore_hardness"] for s in run]) for run in slabs)
    defined = np.concatenate([s.defined["shore_hardness"] for s in slabs[1]])
    np.testing.assert_array_equal(np.concatenate([s.defined["shore_hardness"] for s in slabs[0]]), defined)
    np.testing.assert_array_equal(ours[defined], exact[defined])


@pytest.mark.parametrize("make", [lambda m: m.offset(1.2), lambda m: wf.union(m, wf.box(4), k=0.8),
                                  lambda m: m.scale(1.5).offset(-0.5)], ids=["offset", "blend", "scaled-inset"])
def test_tile_lists_cover_the_band_that_margins_widen(capsule, make):
    from wfab.kernels.codegen import lower
    from wfab.sampled.mesh_slabs import number_of

    design = make(wf.mesh(capsule))
    program = lower(design.node, [], grid_mode=True)
    call = next(line for line in program.lines if "mesh_signed_distance_tiles" in line)
    band = ast.unparse(ast.parse(call.split(" = ", 1)[1], mode="eval").body.args[5])
    definitions = dict(line.split(" = ", 1) for line in program.lines)
    assert number_of(band, definitions, program.params) > 0.9  # readable, so the lists serve it
    grid = wf.Grid.covering(design, 0.35)
    sdf = np.concatenate([s.sdf for s in wf.sample_grid(design, grid, device="cpu", slab_layers=9)]).ravel()
    zz, yy, xx = np.meshgrid(grid.centres(2), grid.centres(1), grid.centres(0), indexing="ij")
    points = np.stack([xx, yy, zz], -1).reshape(-1, 3)
    default_band = 0.02 * float(np.linalg.norm(np.ptp(capsule.vertices, axis=0)))
    banded = make(wf.mesh(capsule, exact_within=default_band))  # points with the grid's band, not exact
    np.testing.assert_allclose(sdf, wf.sample(banded, points, device="cpu").sdf, atol=1e-4)
