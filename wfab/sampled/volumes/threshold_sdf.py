"""Signed distance (mm) to an iso-level of a sampled scalar volume, so sampled geometry can be offset,
blended and combined like analytic bodies.

Method: voxels whose 6-neighbourhood straddles the level form a band; each band voxel projects onto the
iso-surface by one Newton step along the central-difference gradient (sub-voxel, exact for a locally
linear field). A Euclidean feature transform (scipy.ndimage) gives every voxel its nearest band voxel,
and the distance is measured to that voxel's surface point; within 3 voxels of the surface the nearest of
all surface points and its tangent plane is used instead (KD-tree), so the error there is a small
fraction of a voxel. Sign: negative inside (data >= level).
Memory is about 24 bytes per voxel; the grid axes are assumed orthogonal (shear makes it approximate).
"""

from __future__ import annotations

import numpy as np

from wfab.errors import DesignError, MissingDependencyError
from wfab.sampled.volumes.volume_data import VolumeData


def _ndimage():
    try:
        from scipy import ndimage
    except ImportError as error:
        raise MissingDependencyError("signed distance from a threshold needs scipy",
                                     "wfab.sampled.volumes.threshold_sdf", "pip install scipy") from error
    return ndimage


def straddling_band(inside: np.ndarray) -> np.ndarray:
    """Voxels with a face neighbour on the other side of the level."""
    band = np.zeros_like(inside)
    for axis in range(3):
        differs = np.diff(inside, axis=axis)
        lower = [slice(None)] * 3
        upper = [slice(None)] * 3
        lower[axis], upper[axis] = slice(0, -1), slice(1, None)
        band[tuple(lower)] |= differs
        band[tuple(upper)] |= differs
    return band


def _surface_points(values: np.ndarray, band: np.ndarray, level: float, spacing_zyx: np.ndarray):
    """Surface point and unit normal (z, y, x, grid-aligned mm) of every band voxel, each (3, n_band)."""
    gradients = np.gradient(values.astype(np.float64), *spacing_zyx)
    where = np.nonzero(band)
    gradient = np.stack([g[where] for g in gradients])
    positions = np.stack([index * step for index, step in zip(where, spacing_zyx, strict=True)])
    squared = np.sum(gradient * gradient, axis=0)
    step = np.where(squared > 0, (level - values[where]) / np.maximum(squared, 1e-300), 0.0)
    move = gradient * step
    limit = float(np.max(spacing_zyx))  # the crossing lies within one voxel step of a band voxel
    length = np.linalg.norm(move, axis=0)
    move *= np.where(length > limit, limit / np.maximum(length, 1e-300), 1.0)
    normals = gradient / np.sqrt(np.maximum(squared, 1e-300))
    return positions + move, normals


_REFINE_WITHIN_STEPS = 3.0  # voxels this close to the surface get the nearest of all surface points


def _squared_distance_to(surface: np.ndarray, owner: np.ndarray, spacing_zyx: np.ndarray) -> np.ndarray:
    """Squared distance (mm^2) from every voxel centre to the surface point of its ``owner``."""
    squared = np.zeros(owner.shape, dtype=np.float64)
    for axis in range(3):
        shape = [1, 1, 1]
        shape[axis] = -1
        coordinate = np.arange(owner.shape[axis]).reshape(shape) * spacing_zyx[axis]
        squared += (coordinate - surface[axis][owner]) ** 2
    return squared


def _refine_near_surface(squared: np.ndarray, surface: np.ndarray, normals: np.ndarray,
                         spacing_zyx: np.ndarray) -> None:
    """Near the surface, refine the distance in place with the nearest of all band surface points
    (KD-tree) and its tangent plane: the nearest band voxel centre can sit up to a voxel off the foot
    point, and surface points are a voxel apart, which matters only within a few voxels."""
    from scipy.spatial import cKDTree

    limit = _REFINE_WITHIN_STEPS * float(np.max(spacing_zyx))
    near = np.nonzero(squared <= limit * limit)
    centres = np.stack(near, axis=1) * spacing_zyx
    euclidean, nearest = cKDTree(surface.T).query(centres, k=1, workers=-1)
    plane = np.abs(np.sum((centres - surface[:, nearest].T) * normals[:, nearest].T, axis=1))
    sample_gap = 0.5 * float(np.max(spacing_zyx))  # lateral gap to the true foot point, at most
    refined = np.maximum(plane, euclidean - sample_gap)
    squared[near] = np.minimum(squared[near], refined * refined)


def signed_distance_from_threshold(volume: VolumeData, level: float, name: str = "signed_distance"
                                   ) -> VolumeData:
    """Signed distance field (mm) to the surface ``data == level``; negative where ``data >= level``.

    Args:
        volume: A scalar :class:`VolumeData`.
        level: Iso-level in the volume's units (e.g. 300 HU for bone).
        name: Name of the returned field.

    Returns:
        A :class:`VolumeData` on the same grid with float32 distances in mm.

    Raises:
        DesignError: Vector volume, or a level that puts no voxel (or every voxel) inside.
    """
    ndimage = _ndimage()
    where = f"{volume.source or volume.name} level {level}"
    if volume.channels != 1:
        raise DesignError("signed distance needs a scalar volume", where, "select one channel first")
    inside = volume.data >= level
    band = straddling_band(inside)
    if not band.any():
        side = "every" if inside.all() else "no"
        raise DesignError(f"level {level} puts {side} voxel inside (data range "
                          f"{volume.data.min():g}..{volume.data.max():g})", where, "choose a level in range")
    spacing_zyx = volume.spacing_xyz[::-1].astype(np.float64)
    surface, normals = _surface_points(volume.data, band, float(level), spacing_zyx)
    nearest = ndimage.distance_transform_edt(~band, sampling=spacing_zyx, return_distances=False,
                                             return_indices=True)
    band_number = np.full(inside.shape, -1, dtype=np.int64)
    band_number[band] = np.arange(int(band.sum()))
    owner = band_number[tuple(nearest)]
    del nearest
    distance = _squared_distance_to(surface, owner, spacing_zyx)
    _refine_near_surface(distance, surface, normals, spacing_zyx)
    sdf = np.sqrt(distance).astype(np.float32)
    sdf[inside] *= -1.0
    outside_value = float(np.abs(sdf).max())
    background = -outside_value if volume.background >= level else outside_value
    return volume.with_data(sdf, name=name, units="mm", background=background,
                            metadata={**volume.metadata, "iso_level": float(level), "from": volume.name})
