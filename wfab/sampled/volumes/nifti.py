"""NIfTI-1/2 (``.nii``, ``.nii.gz``) to :class:`VolumeData`; world = the file's RAS+ millimetres.

NIfTI stores voxels as ``img[i, j, k(, t)]`` with ``affine @ (i, j, k, 1)`` in world mm, which is
exactly our affine; only the array is transposed to ``(nz, ny, nx)``. Spatial units other than mm
(metres, microns) are converted to mm.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wfab.errors import MissingDependencyError, VolumeReadError
from wfab.sampled.volumes.volume_data import VolumeData

_TO_MM = {"mm": 1.0, "meter": 1000.0, "micron": 1e-3, "unknown": 1.0}


def _nibabel():
    try:
        import nibabel
    except ImportError as error:
        raise MissingDependencyError("reading NIfTI needs nibabel", "wfab.sampled.volumes.nifti",
                                     "pip install nibabel") from error
    return nibabel


def _load_image(path: Path):
    nibabel = _nibabel()
    if not path.exists():
        raise VolumeReadError("file not found", str(path), "check the path")
    try:
        image = nibabel.load(str(path))
        data = np.asarray(image.dataobj, dtype=np.float32)
    except Exception as error:  # nibabel raises many types on corrupt or truncated input
        raise VolumeReadError(f"not a readable NIfTI image ({error})", str(path),
                              "check the file is complete .nii / .nii.gz") from error
    return image, data


def _millimetre_affine(image, path: Path) -> np.ndarray:
    affine = np.asarray(image.affine, dtype=np.float64)
    try:
        spatial_units = image.header.get_xyzt_units()[0]
    except Exception:  # non-NIfTI headers (Analyze) carry no units
        spatial_units = "mm"
    scale = _TO_MM.get(spatial_units)
    if scale is None:
        raise VolumeReadError(f"unsupported NIfTI spatial unit {spatial_units!r}", str(path))
    affine[:3, :] *= scale
    return affine


def _select_volume(data: np.ndarray, volume_index: int | None, as_vector: bool, path: Path) -> np.ndarray:
    """Reduce 4-D (or 5-D with singleton 4th axis) data to (x, y, z) or (x, y, z, c)."""
    if data.ndim == 5 and data.shape[3] == 1:  # NIfTI vector intent: (x, y, z, 1, c)
        data = data[:, :, :, 0, :]
    if data.ndim == 3:
        return data
    if data.ndim != 4:
        raise VolumeReadError(f"NIfTI image has {data.ndim} dimensions {data.shape}", str(path),
                              "only 3-D and 4-D images are supported")
    if as_vector:
        return data
    if volume_index is None:
        raise VolumeReadError(f"4-D NIfTI image holds {data.shape[3]} volumes", str(path),
                              "pass volume_index=0..N-1 or as_vector=True")
    if not 0 <= volume_index < data.shape[3]:
        raise VolumeReadError(f"volume_index {volume_index} out of range 0..{data.shape[3] - 1}", str(path))
    return data[..., volume_index]


def read_nifti(path: str | Path, *, volume_index: int | None = None, as_vector: bool = False,
               name: str = "value", units: str = "", background: float = 0.0) -> VolumeData:
    """Read a NIfTI image as a volume in world millimetres.

    Args:
        path: ``.nii`` or ``.nii.gz`` file.
        volume_index: For 4-D images, the volume (time point) to read.
        as_vector: For 4-D images, read all volumes as the channels of a vector grid.
        name: Attribute name.
        units: Units of the values.
        background: Value outside the grid.

    Raises:
        VolumeReadError: Unreadable or truncated file, bad dimensions, or a 4-D image without a choice.
    """
    path = Path(path)
    image, data = _load_image(path)
    data = _select_volume(data, volume_index, as_vector, path)
    zyx = np.transpose(data, (2, 1, 0, 3) if data.ndim == 4 else (2, 1, 0))
    metadata = {"shape_xyz": tuple(int(n) for n in data.shape[:3]), "frame": "NIfTI RAS+"}
    return VolumeData(np.ascontiguousarray(zyx), _millimetre_affine(image, path), name=name, units=units,
                      source=str(path), background=background, metadata=metadata)
