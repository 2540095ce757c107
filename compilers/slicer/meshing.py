"""Region meshes: one closed, watertight, outward-oriented triangle mesh per region, tiling the body.

Bins of a scalar field: each region's indicator is ``max(body_sdf, bin_distance)`` with
``bin_distance = max(e_r - v, v - e_{r+1}) / g`` (``g`` the field's typical change per mm), negative exactly
where the body and the bin overlap; marching cubes (scikit-image's Lewiner implementation) at level 0, over
the region's bounding box padded with positive values, gives a closed surface, and neighbouring bins cross
zero at the same interpolated point between voxel centres, so they share their interface. Values are first
extended one voxel beyond the body, so at the body's surface every region sees the body's own SDF and
region surfaces meet the body surface.

Label partitions (colour halftones, where many labels meet in one cell) use the voxel faces instead
(:mod:`wfab.compilers.slicer.cuberille`): exact tiling, voxel-stepped surfaces. Coordinates are mm in the
design's frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from wfab.compilers.slicer.cuberille import cuberille
from wfab.compilers.slicer.geometry import signed_volume
from wfab.compilers.slicer.regions import RegionVolume
from wfab.errors import MissingDependencyError

PAD = 1


@dataclass
class RegionMesh:
    """A region's triangle mesh (``vertices`` (V, 3) float mm, ``faces`` (F, 3) int, counter-clockwise out)."""

    index: int
    vertices: np.ndarray
    faces: np.ndarray

    @property
    def volume(self) -> float:
        """Enclosed volume in mm³ (divergence theorem; positive for an outward-oriented closed mesh)."""
        return signed_volume(self.vertices, self.faces)


def marching_cubes():
    """scikit-image's ``measure.marching_cubes`` (named extra when missing)."""
    try:
        from skimage.measure import marching_cubes as run
    except ImportError as error:
        raise MissingDependencyError("region meshes need scikit-image", "wfab.compilers.slicer",
                                     'pip install "wfab[slicer]"') from error
    return run


def extend_outward(volume: RegionVolume) -> tuple[np.ndarray, np.ndarray | None]:
    """Labels (and values) copied one voxel beyond the body from inside neighbours."""
    inside = volume.labels > 0
    shell = ndimage.binary_dilation(inside, np.ones((3, 3, 3), bool)) & ~inside
    labels = volume.labels.copy()
    labels[shell] = ndimage.grey_dilation(volume.labels, size=(3, 3, 3))[shell]
    if volume.values is None:
        return labels, None
    weight = ndimage.uniform_filter(inside.astype(np.float32), 3, mode="constant")
    total = ndimage.uniform_filter(np.where(inside, volume.values, 0).astype(np.float32), 3, mode="constant")
    values = volume.values.copy()
    values[shell] = total[shell] / np.maximum(weight[shell], 1e-12)
    return labels, values


def field_scale(values: np.ndarray, inside: np.ndarray, voxel: tuple[float, float, float]) -> float:
    """The field's typical change per mm inside the body (median of the nonzero neighbour differences)."""
    steps = []
    for axis in range(3):
        both = inside & np.roll(inside, -1, axis)
        both.swapaxes(0, axis)[-1] = False
        diff = np.abs(np.roll(values, -1, axis) - values)[both] / voxel[2 - axis]
        steps.append(diff[diff > 0])
    nonzero = np.concatenate(steps)
    return float(np.median(nonzero)) if nonzero.size else 1.0


class RegionMesher:
    """Builds the region meshes and the body's own mesh from a :class:`RegionVolume`."""

    def __init__(self, volume: RegionVolume):
        self.volume = volume
        self.labels, self.values = extend_outward(volume)
        self.half = 0.5 * min(volume.grid.voxel)
        self.scale = 1.0
        if not self.labelled:
            self.scale = field_scale(volume.values, volume.labels > 0, volume.grid.voxel)

    @property
    def labelled(self) -> bool:
        """Regions are a label partition (colour halftone) rather than bins of a continuous field."""
        return self.values is None or self.volume.edges is None

    def bin_distance(self, index: int, box: tuple[slice, ...]) -> np.ndarray:
        """The region's bin distance (mm-like units) over ``box``, negative inside the bin."""
        region = next(r for r in self.volume.regions if r.index == index)
        values = self.values[box]
        distance = np.full(values.shape, -np.inf, np.float32)
        if np.isfinite(region.low):
            distance = np.maximum(distance, (region.low - values) / self.scale)
        if np.isfinite(region.high):
            distance = np.maximum(distance, (values - region.high) / self.scale)
        # Voxels outside the extended body carry no value: they are outside every region.
        return np.where(self.labels[box] > 0, distance, self.half).astype(np.float32)

    def region_mesh(self, index: int) -> RegionMesh:
        """The closed mesh of region ``index``."""
        if self.labelled:
            return self._voxel_mesh(index, self.volume.labels == index + 1)
        box = _bounding_box(self.labels == index + 1)
        indicator = np.maximum(self.volume.sdf[box], self.bin_distance(index, box))
        return RegionMesh(index, *surface(indicator, self._centre_origin(box), self.volume.grid.voxel))

    def body_mesh(self) -> RegionMesh:
        """The body's own closed mesh: the SDF's zero level set, or its voxels for a label partition."""
        if self.labelled:
            return self._voxel_mesh(-1, self.volume.labels > 0)
        box = _bounding_box(self.labels > 0)
        return RegionMesh(-1, *surface(self.volume.sdf[box], self._centre_origin(box), self.volume.grid.voxel))

    def _centre_origin(self, box: tuple[slice, ...]) -> list[float]:
        """World position (mm) of the centre of voxel ``box`` start."""
        grid = self.volume.grid
        return [grid.origin[a] + (box[2 - a].start + 0.5) * grid.voxel[a] for a in range(3)]

    def _voxel_mesh(self, index: int, mask: np.ndarray) -> RegionMesh:
        """The manifold voxel-boundary mesh of ``mask`` (exact tiling of a label partition)."""
        box = _bounding_box(mask)
        padded = np.pad(mask[box], 1)
        grid = self.volume.grid
        origin = [grid.origin[a] + (box[2 - a].start - 1) * grid.voxel[a] for a in range(3)]
        return RegionMesh(index, *cuberille(padded, origin, grid.voxel))


def _bounding_box(mask: np.ndarray) -> tuple[slice, ...]:
    """Slices around ``mask``'s true voxels, one voxel wider where the array allows."""
    box = []
    for axis in range(3):
        other = tuple(a for a in range(3) if a != axis)
        hits = np.flatnonzero(mask.any(axis=other))
        box.append(slice(max(0, hits[0] - 1), min(mask.shape[axis], hits[-1] + 2)))
    return tuple(box)


def surface(indicator: np.ndarray, origin, voxel) -> tuple[np.ndarray, np.ndarray]:
    """Marching cubes of ``indicator`` [z, y, x] at level 0, closed by positive padding, faces oriented outward.

    Args:
        indicator: Negative inside; sample ``[k, j, i]`` at ``origin + (i, j, k) * voxel``.
        origin: World position (x, y, z) mm of sample ``[0, 0, 0]``.
        voxel: Sample pitch (dx, dy, dz) mm.

    Returns:
        ``(vertices (V, 3) float64 mm, faces (F, 3) int64)``.
    """
    padded = np.pad(indicator, PAD, constant_values=float(max(voxel)))
    padded[padded == 0.0] = 1e-6 * min(voxel)  # no vertex exactly on a sample: no zero-area triangles
    verts, faces, _normals, _values = marching_cubes()(padded, 0.0, spacing=tuple(voxel[::-1]),
                                                       allow_degenerate=True)
    vertices = verts[:, ::-1].astype(np.float64) + np.asarray(origin, float) - PAD * np.asarray(voxel, float)
    faces = faces.astype(np.int64)
    if signed_volume(vertices, faces) < 0:
        faces = faces[:, ::-1].copy()
    return vertices, faces
