"""Signed distance (mm) of triangle meshes on Warp: exact point queries and a fast grid classifier.

* :meth:`MeshSdf.signed_distance` - exact distance to the closest triangle; the sign by winding number
  (robust to small holes and flipped patches), angle-weighted pseudo-normal (fast, watertight meshes) or
  ray parity.
* :meth:`MeshSdf.grid_sdf` - a whole axis-aligned grid: one BVH ray per voxel column along +z collects
  every crossing, once per grid (its slabs share them), and classifies the column (winding count or
  parity); the exact distance is computed only within ``band`` mm of the surface, from per-tile candidate
  triangles (:mod:`wfab.kernels.mesh_tiles`); elsewhere the result is ``+-band`` with the right sign.
* :meth:`MeshSdf.surface_color` - RGBA at the nearest surface point (vertex colours interpolated
  barycentrically, face colours, or a texture sampled bilinearly at the interpolated UV).

Grids follow :mod:`wfab.sampled.volumes.volume_data`: arrays ``(nz, ny, nx)``, voxel (i, j, k) centre at
``origin + (i, j, k) * spacing`` mm. Negative is inside.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import warp as wp

from wfab.errors import PlanError, VolumeReadError
from wfab.kernels.mesh_tiles import (
    MeshFaces,
    build_tiles,
    build_tiles_kernel,
    corner_faces,
    face_planes,
    mesh_tile_distance,
)
from wfab.kernels.module_loads import loaded, start_loading
from wfab.sampled.volumes.mesh_reader import MeshData, read_mesh

wp.config.quiet = True
wp.set_module_options({"enable_backward": False})

SIGN_METHODS = {"winding": 0, "normal": 1, "parity": 2}
COLUMN_RULES = {"winding": 0, "parity": 1}
_MAX_CROSSINGS = 4096  # per column; a safety bound against a ray stuck on one face
_KEPT_GRIDS = 4  # grids whose column crossings a mesh keeps
# Columns are cast slightly off the voxel centres so rays do not run exactly through edges and vertices
# of meshes built on the same lattice (boxes, voxel exports); the offset is a fraction of the pitch.
_COLUMN_JITTER = (0.000137, 0.000291)


@wp.func
def closest_query(mesh: wp.uint64, point: wp.vec3, max_distance: float, method: int):
    if method == 0:
        return wp.mesh_query_point_sign_winding_number(mesh, point, max_distance, 2.0, 0.5)
    if method == 1:
        return wp.mesh_query_point_sign_normal(mesh, point, max_distance, 1.0e-3)
    return wp.mesh_query_point_sign_parity(mesh, point, max_distance, 3, 0.1)


@wp.kernel(enable_backward=False, module="unique")
def _signed_distance_kernel(mesh: wp.uint64, points: wp.array(dtype=wp.vec3), max_distance: float,
                            method: int, distance: wp.array(dtype=wp.float32),
                            face: wp.array(dtype=wp.int32), bary: wp.array(dtype=wp.vec2)):
    tid = wp.tid()
    point = points[tid]
    query = closest_query(mesh, point, max_distance, method)
    if query.result:
        closest = wp.mesh_eval_position(mesh, query.face, query.u, query.v)
        distance[tid] = query.sign * wp.length(point - closest)
        face[tid] = query.face
        bary[tid] = wp.vec2(query.u, query.v)
    else:
        distance[tid] = max_distance
        face[tid] = -1
        bary[tid] = wp.vec2(0.0, 0.0)


@wp.kernel(enable_backward=False, module="unique")
def _cast_columns_kernel(mesh: wp.uint64, origin: wp.vec3, spacing: wp.vec3, jitter: wp.vec2, ray_start_z: float,
                         ray_length: float, max_crossings: int, record: int, offsets: wp.array(dtype=wp.int32),
                         counts: wp.array2d(dtype=wp.int32), heights: wp.array(dtype=wp.float32),
                         ups: wp.array(dtype=wp.int8)):
    """One +z ray per column: count its crossings (``record`` 0) or store their heights and directions."""
    j, i = wp.tid()
    x = origin[0] + (float(i) + jitter[0]) * spacing[0]
    y = origin[1] + (float(j) + jitter[1]) * spacing[1]
    direction = wp.vec3(0.0, 0.0, 1.0)
    start = wp.vec3(x, y, ray_start_z)
    travelled = float(0.0)  # noqa: UP018 - Warp needs a dynamic variable
    crossings = int(0)  # noqa: UP018
    first = int(0)  # noqa: UP018
    if record == 1:
        first = offsets[j * counts.shape[1] + i]
    while crossings < max_crossings:
        hit = wp.mesh_query_ray(mesh, start, direction, ray_length - travelled)
        if not hit.result:
            break
        travelled = travelled + hit.t
        crossing_z = ray_start_z + travelled
        if record == 1:
            heights[first + crossings] = crossing_z
            ups[first + crossings] = wp.int8(1)
            if hit.sign <= 0.0:
                ups[first + crossings] = wp.int8(-1)
        crossings += 1
        step = wp.max(1.0e-5 * spacing[2], 1.0e-6 * wp.abs(crossing_z))
        travelled = travelled + step
        start = wp.vec3(x, y, ray_start_z + travelled)
    if record == 0:
        counts[j, i] = crossings


@wp.kernel(enable_backward=False, module="unique")
def _fill_columns_kernel(offsets: wp.array(dtype=wp.int32), heights: wp.array(dtype=wp.float32),
                         ups: wp.array(dtype=wp.int8), origin: wp.vec3, spacing: wp.vec3, k_start: int, rule: int,
                         inside: wp.array3d(dtype=wp.int8)):
    """A slab's voxels from its columns' crossings: a voxel is inside by the winding count (rule 0) or
    parity (rule 1) of the crossings below it, and outside above the last."""
    j, i = wp.tid()
    column = j * inside.shape[2] + i
    n = offsets[column]
    end = offsets[column + 1]
    winding = int(0)  # noqa: UP018 - Warp needs a dynamic variable
    for k in range(inside.shape[0]):
        height = origin[2] + float(k + k_start) * spacing[2]
        while n < end and heights[n] <= height:
            winding += int(ups[n])
            n += 1
        state = int(0)  # noqa: UP018
        if n < end and ((rule == 0 and winding != 0) or (rule == 1 and winding % 2 != 0)):
            state = 1
        inside[k, j, i] = wp.int8(state)


@wp.kernel(enable_backward=False, module="unique")
def _band_distance_kernel(mesh: wp.uint64, faces: MeshFaces, origin: wp.vec3, spacing: wp.vec3, k_start: int,
                          band: float,
                          inside: wp.array3d(dtype=wp.int8), tiles: wp.array4d(dtype=wp.float32), dims: wp.vec3i,
                          sdf: wp.array3d(dtype=wp.float32)):
    k, j, i = wp.tid()
    point = origin + wp.vec3(float(i) * spacing[0], float(j) * spacing[1], float(k + k_start) * spacing[2])
    magnitude = band
    found = mesh_tile_distance(mesh, faces, tiles, k // dims[0], j // dims[1], i // dims[2], point, band)
    if found >= 0.0:
        magnitude = found
    if inside[k, j, i] != wp.int8(0):
        magnitude = -magnitude
    sdf[k, j, i] = magnitude


# grid-kernel functions that read a slab's column classification, and the one of them that reads its tiles
COLUMN_FUNCTIONS = ("mesh_signed_distance_tiles", "mesh_signed_distance_columns", "mesh_sign_from_columns")
TILE_FUNCTIONS = ("mesh_signed_distance_tiles",)


def start_loading_grid_kernels(source: str, device) -> None:
    """Start compiling, in the background, the mesh kernels whose outputs a grid kernel of ``source`` reads
    (column rays and fill; tile lists), so they compile beside the design's kernel, not after it."""
    if any(name in source for name in COLUMN_FUNCTIONS):
        start_loading(_cast_columns_kernel, device)
        start_loading(_fill_columns_kernel, device)
    if any(name in source for name in TILE_FUNCTIONS):
        start_loading(build_tiles_kernel, device)


@dataclass
class ClosestPoints:
    """Result of a point query: signed distance (mm), closest face and its barycentric (u, v)."""

    distance: np.ndarray  # float32 (n,)
    face: np.ndarray  # int32 (n,), -1 when nothing within max_distance
    bary: np.ndarray  # float32 (n, 2): weights of the face's first and second vertex


class MeshSdf:
    """A mesh uploaded to a Warp device with its BVH, for signed distance and colour queries.

    Args:
        mesh: The mesh (mm).
        device: Warp device ("cpu", "cuda:0"; default: Warp's default device).
    """

    def __init__(self, mesh: MeshData, device=None):
        self.mesh_data = mesh
        self.device = wp.get_device(device)
        self.points = wp.array(mesh.vertices.astype(np.float32), dtype=wp.vec3, device=self.device)
        self.indices = wp.array(mesh.faces.reshape(-1).astype(np.int32), dtype=wp.int32, device=self.device)
        self.mesh = wp.Mesh(points=self.points, indices=self.indices, support_winding_number=True)
        lower, upper = mesh.bounds()
        self.lower, self.upper = lower, upper
        self.diagonal = float(np.linalg.norm(upper - lower))
        self._faces: MeshFaces | None = None
        self._crossings: dict[tuple, tuple[wp.array, wp.array, wp.array]] = {}
        self._lock = threading.Lock()

    @property
    def faces(self) -> MeshFaces:
        """The face tables of the tile scan (:class:`wfab.kernels.mesh_tiles.MeshFaces`) on the device."""
        if self._faces is None:
            faces = MeshFaces()
            faces.points, faces.indices = self.points, self.indices
            faces.planes = wp.array(face_planes(self.mesh_data.vertices, self.mesh_data.faces), dtype=wp.vec4,
                                    device=self.device)
            faces.corners = wp.array(corner_faces(self.mesh_data.faces, len(self.mesh_data.vertices)),
                                     dtype=wp.int32, device=self.device)
            self._faces = faces
        return self._faces

    def tiles(self, origin_mm, spacing_mm, shape_zyx, k_start: int = 0, band_mm: float = 1.0e30,
              dims: tuple[int, int, int] | None = None) -> tuple[wp.array, wp.vec3i]:
        """Candidate triangles per tile of a grid slab (see :mod:`wfab.kernels.mesh_tiles`).

        Args:
            origin_mm: World position of voxel (0, 0, 0)'s centre of the whole grid (this mesh's frame).
            spacing_mm: Voxel pitch ``(dx, dy, dz)``.
            shape_zyx: Slab size ``(nz, ny, nx)``.
            k_start: First z index of the slab.
            band_mm: The widest band the lists serve (wider queries use the BVH).
            dims: Tile size in voxels ``(z, y, x)`` (default: :func:`wfab.kernels.mesh_tiles.tile_dims`).
        """
        origin, spacing, shape = _grid_arguments(origin_mm, spacing_mm, shape_zyx)
        first = origin + np.array([0.0, 0.0, k_start * spacing[2]])
        return build_tiles(self.mesh, self.faces, first, spacing, shape, self.device, band_mm, dims)

    @classmethod
    def from_file(cls, path, device=None, assume_units: str = "mm") -> MeshSdf:
        """Read a mesh file (see :func:`wfab.sampled.volumes.mesh_reader.read_mesh`) and build its BVH."""
        return cls(read_mesh(path, assume_units=assume_units), device)

    def closest_points(self, points_mm: np.ndarray, sign: str = "winding",
                       max_distance: float | None = None) -> ClosestPoints:
        """Signed distance, closest face and barycentrics of points ``(n, 3)`` mm.

        Args:
            points_mm: Query points in world mm.
            sign: "winding" (robust to holes), "normal" (fast, watertight) or "parity" (ray casting).
            max_distance: Search radius (mm); farther points get ``max_distance`` and face -1.
        """
        if sign not in SIGN_METHODS:
            raise PlanError(f"unknown sign method {sign!r}", "MeshSdf.closest_points",
                            f"use one of {sorted(SIGN_METHODS)}")
        points = np.asarray(points_mm, dtype=np.float32).reshape(-1, 3)
        count = len(points)
        limit = float(max_distance) if max_distance is not None else 1.0e30
        device_points = wp.array(points, dtype=wp.vec3, device=self.device)
        distance = wp.empty(count, dtype=wp.float32, device=self.device)
        face = wp.empty(count, dtype=wp.int32, device=self.device)
        bary = wp.empty(count, dtype=wp.vec2, device=self.device)
        kernel = loaded(_signed_distance_kernel, self.device)
        wp.launch(kernel, count, [self.mesh.id, device_points, limit, SIGN_METHODS[sign]],
                  outputs=[distance, face, bary], device=self.device)
        return ClosestPoints(distance.numpy(), face.numpy(), bary.numpy())

    def signed_distance(self, points_mm: np.ndarray, sign: str = "winding",
                        max_distance: float | None = None) -> np.ndarray:
        """Exact signed distance (mm, negative inside) of points ``(n, 3)``; see :meth:`closest_points`."""
        return self.closest_points(points_mm, sign, max_distance).distance

    def classify_columns(self, origin_mm, spacing_mm, shape_zyx, rule: str = "winding",
                         k_start: int = 0) -> wp.array:
        """Inside (1) / outside (0) of every voxel centre by one +z ray per column, int8 ``(nz, ny, nx)``.

        Args:
            origin_mm: World position of voxel (0, 0, 0) of the whole grid.
            spacing_mm: Voxel pitch ``(dx, dy, dz)``.
            shape_zyx: Size of the slab to classify ``(nz, ny, nx)``.
            rule: "winding" (count front minus back crossings, nonzero inside) or "parity" (odd inside).
            k_start: First z index of the slab, so slabs of one grid can be streamed.
        """
        if rule not in COLUMN_RULES:
            raise PlanError(f"unknown column rule {rule!r}", "MeshSdf.classify_columns",
                            f"use one of {sorted(COLUMN_RULES)}")
        origin, spacing, shape = _grid_arguments(origin_mm, spacing_mm, shape_zyx)
        offsets, heights, ups = self.column_crossings(origin, spacing, shape[1], shape[2])
        inside = wp.empty(shape, dtype=wp.int8, device=self.device)
        wp.launch(loaded(_fill_columns_kernel, self.device), (shape[1], shape[2]),
                  [offsets, heights, ups, wp.vec3(*origin), wp.vec3(*spacing), int(k_start), COLUMN_RULES[rule]],
                  outputs=[inside], device=self.device)
        return inside

    def column_crossings(self, origin, spacing, ny: int, nx: int) -> tuple[wp.array, wp.array, wp.array]:
        """Where each column's +z ray crosses the surface, for a whole grid (cached: slabs share it).

        Returns:
            Per-column offsets ``(ny * nx + 1,)`` into the crossing heights (mm, increasing) and directions
            (+1 entering a front face, -1 leaving), all on the device.
        """
        key = (tuple(float(v) for v in origin), tuple(float(v) for v in spacing), int(ny), int(nx))
        with self._lock:
            if key not in self._crossings:
                if len(self._crossings) >= _KEPT_GRIDS:
                    self._crossings.pop(next(iter(self._crossings)))
                self._crossings[key] = self._cast_columns(*key)
            return self._crossings[key]

    def _cast_columns(self, origin, spacing, ny: int, nx: int) -> tuple[wp.array, wp.array, wp.array]:
        margin = 1.0 + 1.0e-3 * self.diagonal
        ray_start = float(min(self.lower[2], origin[2])) - margin
        ray_length = float(self.upper[2]) - ray_start + margin
        counts = wp.zeros((ny, nx), dtype=wp.int32, device=self.device)
        empty_heights = wp.zeros(1, dtype=wp.float32, device=self.device)
        empty_ups = wp.zeros(1, dtype=wp.int8, device=self.device)
        offsets = wp.zeros(ny * nx + 1, dtype=wp.int32, device=self.device)
        head = [self.mesh.id, wp.vec3(*origin), wp.vec3(*spacing), wp.vec2(*_COLUMN_JITTER), ray_start, ray_length,
                _MAX_CROSSINGS]
        kernel = loaded(_cast_columns_kernel, self.device)
        wp.launch(kernel, (ny, nx), [*head, 0, offsets, counts, empty_heights, empty_ups], device=self.device)
        starts = np.concatenate([[0], np.cumsum(counts.numpy().reshape(-1), dtype=np.int64)])
        if starts[-1] >= 2**31:
            raise PlanError(f"{starts[-1]} surface crossings in one grid", "MeshSdf.column_crossings",
                            "use a coarser grid or a simpler mesh")
        offsets = wp.array(starts.astype(np.int32), dtype=wp.int32, device=self.device)
        heights = wp.empty(max(int(starts[-1]), 1), dtype=wp.float32, device=self.device)
        ups = wp.empty(max(int(starts[-1]), 1), dtype=wp.int8, device=self.device)
        wp.launch(kernel, (ny, nx), [*head, 1, offsets, counts, heights, ups], device=self.device)
        return offsets, heights, ups

    def grid_sdf(self, origin_mm, spacing_mm, shape_zyx, band_mm: float, rule: str = "winding",
                 k_start: int = 0, as_numpy: bool = True):
        """Narrow-band signed distance of a grid slab: exact within ``band_mm``, ``+-band_mm`` beyond.

        Args:
            origin_mm: World position of voxel (0, 0, 0) of the whole grid.
            spacing_mm: Voxel pitch ``(dx, dy, dz)``.
            shape_zyx: Slab size ``(nz, ny, nx)``.
            band_mm: Half-width of the band of exact distances (mm, > 0).
            rule: Column rule, see :meth:`classify_columns`.
            k_start: First z index of the slab.
            as_numpy: Return a numpy array (else the ``wp.array`` on the device).

        Returns:
            float32 ``(nz, ny, nx)`` signed distance in mm, negative inside, clamped to ``[-band, band]``.
        """
        if not band_mm > 0:
            raise PlanError(f"band width must be > 0 mm, got {band_mm}", "MeshSdf.grid_sdf",
                            "pass band_mm of a few voxels")
        inside = self.classify_columns(origin_mm, spacing_mm, shape_zyx, rule, k_start)
        tiles, dims = self.tiles(origin_mm, spacing_mm, shape_zyx, k_start, band_mm)
        origin, spacing, shape = _grid_arguments(origin_mm, spacing_mm, shape_zyx)
        sdf = wp.empty(shape, dtype=wp.float32, device=self.device)
        kernel = loaded(_band_distance_kernel, self.device)
        wp.launch(kernel, shape, [self.mesh.id, self.faces, wp.vec3(*origin), wp.vec3(*spacing), int(k_start),
                                  float(band_mm), inside, tiles, dims], outputs=[sdf], device=self.device)
        return sdf.numpy() if as_numpy else sdf

    def surface_color(self, points_mm: np.ndarray, max_distance: float | None = None) -> np.ndarray:
        """RGBA (0..1, float32 ``(n, 4)``) of the surface point nearest each point.

        Vertex colours are interpolated with the closest point's barycentric weights; face colours are
        taken as they are; textures are sampled bilinearly at the interpolated UV. Points with no
        surface within ``max_distance`` get transparent black.

        Raises:
            VolumeReadError: The mesh carries no colour.
        """
        mesh = self.mesh_data
        if mesh.vertex_colors is None and mesh.face_colors is None and mesh.texture is None:
            raise VolumeReadError("mesh has no vertex colours, face colours or texture",
                                  mesh.source or "mesh", "export the mesh with colours (PLY, OBJ, GLB, 3MF)")
        closest = self.closest_points(points_mm, "normal", max_distance)
        found = closest.face >= 0
        face = np.where(found, closest.face, 0)
        weights = _barycentric_weights(closest.bary)
        if mesh.vertex_colors is not None:
            rgba = np.einsum("nk,nkc->nc", weights, mesh.vertex_colors[mesh.faces[face]])
        elif mesh.face_colors is not None:
            rgba = mesh.face_colors[face].astype(np.float32)
        else:
            uv = np.einsum("nk,nkc->nc", weights, mesh.uvs[mesh.faces[face]])
            rgba = sample_texture_bilinear(mesh.texture, uv)
        rgba[~found] = 0.0
        return rgba.astype(np.float32)


def _barycentric_weights(bary: np.ndarray) -> np.ndarray:
    """Weights of a face's three vertices from Warp's (u, v): ``(u, v, 1 - u - v)``."""
    u, v = bary[:, 0].astype(np.float64), bary[:, 1].astype(np.float64)
    return np.stack([u, v, 1.0 - u - v], axis=1)


def sample_texture_bilinear(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear RGBA lookup; ``uv`` in 0..1 with v up (row 0 of the image is v = 1), wrapping (repeat)."""
    height, width = texture.shape[:2]
    x = np.mod(uv[:, 0], 1.0) * width - 0.5
    y = (1.0 - np.mod(uv[:, 1], 1.0)) * height - 0.5
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]

    def texel(row, column):
        return texture[np.mod(row, height), np.mod(column, width)]
    top = texel(y0, x0) * (1 - fx) + texel(y0, x0 + 1) * fx
    bottom = texel(y0 + 1, x0) * (1 - fx) + texel(y0 + 1, x0 + 1) * fx
    return (top * (1 - fy) + bottom * fy).astype(np.float32)


def _grid_arguments(origin_mm, spacing_mm, shape_zyx):
    origin = np.asarray(origin_mm, dtype=np.float64).reshape(3)
    spacing = np.broadcast_to(np.asarray(spacing_mm, dtype=np.float64), (3,))
    shape = tuple(int(n) for n in shape_zyx)
    if len(shape) != 3 or min(shape) < 1 or max(shape) >= 2**31 or np.any(spacing <= 0):
        raise PlanError(f"bad grid: shape {shape_zyx} (nz, ny, nx), spacing {tuple(spacing)} mm",
                        "MeshSdf grid", "pass a positive pitch and a shape of three positive sizes")
    return origin, spacing, shape
