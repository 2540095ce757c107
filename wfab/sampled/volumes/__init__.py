"""Sampled volumes and meshes as geometry and attribute sources, in world millimetres.

Axis convention: ``VolumeData.data[k, j, i]`` (z, y, x) with ``affine @ (i, j, k, 1)`` = world mm.
Sparse VDB grids stay on the Warp device as :class:`VdbGrid`. Mesh signed distance lives in
:mod:`wfab.kernels.mesh_sdf`.
"""

from __future__ import annotations

from pathlib import Path

from wfab.errors import VolumeReadError
from wfab.sampled.volumes.dicom import read_dicom
from wfab.sampled.volumes.image_stack import read_image_stack
from wfab.sampled.volumes.mesh_reader import MeshData, mesh_from_arrays, read_mesh
from wfab.sampled.volumes.nifti import read_nifti
from wfab.sampled.volumes.threshold_sdf import signed_distance_from_threshold
from wfab.sampled.volumes.vdb import VdbGrid, list_nvdb_grids, read_nvdb, read_vdb
from wfab.sampled.volumes.volume_data import VolumeData, affine_from_spacing, read_npy, volume_from_array

__all__ = [
    "MeshData", "VdbGrid", "VolumeData", "affine_from_spacing", "list_nvdb_grids", "mesh_from_arrays",
    "read_dicom", "read_image_stack", "read_mesh", "read_nifti", "read_npy", "read_nvdb", "read_vdb",
    "read_volume", "signed_distance_from_threshold", "volume_from_array",
]


def read_volume(path: str | Path, **options) -> VolumeData | VdbGrid:
    """Read a volume by its suffix: .dcm or a folder of DICOM (or of images when ``spacing_xyz`` is
    given), .nii/.nii.gz, .nvdb, .vdb, .npy; ``options`` go to the matching reader."""
    path = Path(path)
    name = path.name.lower()
    if path.is_dir():
        return read_image_stack(path, **options) if "spacing_xyz" in options else read_dicom(path, **options)
    readers = {".dcm": read_dicom, ".nii": read_nifti, ".nii.gz": read_nifti, ".nvdb": read_nvdb,
               ".vdb": read_vdb, ".npy": read_npy}
    for suffix, reader in readers.items():
        if name.endswith(suffix):
            return reader(path, **options)
    raise VolumeReadError(f"unsupported volume format {path.suffix!r}", str(path),
                          f"use one of {', '.join(readers)} or a folder of slices")
