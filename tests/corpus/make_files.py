"""Truncated, corrupt and mislabelled data files for the corpus, made deterministically at test time.

Each maker writes one file (or folder) under ``root`` and returns its path. Valid sources come from the
libraries' own sample data (pydicom, nibabel, Warp) or are written here (trimesh, Pillow, tifffile, numpy);
the corruption is a truncation, bytes overwritten with a fixed pseudo-random pattern, or another format's
content under a misleading suffix.
"""

from __future__ import annotations

import io
import os
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

GARBAGE = np.random.default_rng(20261215).integers(0, 256, 4096, dtype=np.uint8).tobytes()


def _truncate(data: bytes, fraction: float = 0.5) -> bytes:
    return data[: max(1, int(len(data) * fraction))]


def _scramble(data: bytes, start: int = 64) -> bytes:
    """Keep the first ``start`` bytes (the magic number), overwrite the rest with garbage."""
    body = (GARBAGE * (len(data) // len(GARBAGE) + 1))[: max(0, len(data) - start)]
    return data[:start] + body


def _png_bytes() -> bytes:
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(np.arange(16 * 16 * 3, dtype=np.uint8).reshape(16, 16, 3)).save(buffer, "PNG")
    return buffer.getvalue()


def _mesh_bytes(file_type: str) -> bytes:
    import trimesh

    return trimesh.creation.box(extents=(4, 3, 2)).export(file_type=file_type)


def _dicom_bytes() -> bytes:
    from pydicom.data import get_testdata_file

    return Path(get_testdata_file("MR_small.dcm")).read_bytes()


def _nifti_bytes() -> bytes:
    import nibabel

    image = nibabel.Nifti1Image(np.arange(4 * 5 * 6, dtype=np.float32).reshape(4, 5, 6), np.eye(4))
    return image.to_bytes()


def _nvdb_bytes() -> bytes:
    import warp

    return (Path(warp.__file__).parent / "examples" / "assets" / "rocks.nvdb").read_bytes()


def _write(root: Path, name: str, data: bytes) -> Path:
    path = root / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def _tiff_folder(root: Path, name: str, corrupt: bool) -> Path:
    import tifffile

    folder = root / name
    folder.mkdir(parents=True, exist_ok=True)
    for index in range(3):
        buffer = io.BytesIO()
        tifffile.imwrite(buffer, np.full((8, 8), index * 40, np.uint8))
        data = buffer.getvalue()
        (folder / f"slice_{index}.tif").write_bytes(_truncate(data, 0.3) if corrupt and index == 1 else data)
    return folder


def _png_folder(root: Path, name: str) -> Path:
    folder = root / name
    folder.mkdir(parents=True, exist_ok=True)
    for index in range(3):
        data = _png_bytes()
        (folder / f"slice_{index}.png").write_bytes(_scramble(data, 40) if index == 2 else data)
    return folder


def _threemf(root: Path, name: str, good_zip: bool) -> Path:
    path = root / name
    if not good_zip:
        return _write(root, name, _truncate(GARBAGE, 0.25))
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("[Content_Types].xml", "<Types/>")
        archive.writestr("3D/3dmodel.model", "<model><resources><object id='1'><mesh><vertices>"
                                             "<vertex x='nan' y='0' z='0'/></vertices></mesh></object>")
    return path


def _npy_bytes() -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, np.arange(4 * 4 * 4, dtype=np.float32).reshape(4, 4, 4))
    return buffer.getvalue()


def _pickled_npy() -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, np.array([{"not": "numbers"}], dtype=object), allow_pickle=True)
    return buffer.getvalue()


def _obj_out_of_range() -> bytes:
    return b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"


def _nan_ply() -> bytes:
    return (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            b"element face 1\nproperty list uchar int vertex_indices\nend_header\n"
            b"nan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")


MAKERS: dict[str, Callable[[Path], Path]] = {
    "dicom_truncated": lambda root: _write(root, "truncated.dcm", _truncate(_dicom_bytes())),
    "dicom_garbage": lambda root: _write(root, "garbage.dcm", GARBAGE),
    "dicom_is_png": lambda root: _write(root, "image.dcm", _png_bytes()),
    "dicom_bad_number": lambda root: _write(root, "bad_spacing.dcm",
                                            _dicom_bytes().replace(b"0.3125\\0.3125", b"0.31x5\\0.3125")),
    "nifti_truncated": lambda root: _write(root, "truncated.nii", _truncate(_nifti_bytes())),
    "nifti_scrambled": lambda root: _write(root, "scrambled.nii", _scramble(_nifti_bytes(), 0)),
    "nifti_gz_garbage": lambda root: _write(root, "garbage.nii.gz", GARBAGE),
    "nvdb_truncated": lambda root: _write(root, "truncated.nvdb", _truncate(_nvdb_bytes(), 0.3)),
    "nvdb_scrambled": lambda root: _write(root, "scrambled.nvdb", _scramble(_nvdb_bytes()[:20000], 32)),
    "nvdb_is_stl": lambda root: _write(root, "mesh.nvdb", _mesh_bytes("stl")),
    "vdb_garbage": lambda root: _write(root, "garbage.vdb", GARBAGE),
    "npy_truncated": lambda root: _write(root, "truncated.npy", _truncate(_npy_bytes(), 0.6)),
    "npy_pickled": lambda root: _write(root, "pickled.npy", _pickled_npy()),
    "tiff_stack_truncated": lambda root: _tiff_folder(root, "tiff_stack", corrupt=True),
    "png_stack_scrambled": lambda root: _png_folder(root, "png_stack"),
    "stl_truncated": lambda root: _write(root, "truncated.stl", _truncate(_mesh_bytes("stl"), 0.4)),
    "stl_garbage": lambda root: _write(root, "garbage.stl", GARBAGE),
    "obj_out_of_range": lambda root: _write(root, "bad_index.obj", _obj_out_of_range()),
    "obj_garbage": lambda root: _write(root, "garbage.obj", b"this is not\nan obj file\n\x00\x01"),
    "ply_truncated": lambda root: _write(root, "truncated.ply", _truncate(_mesh_bytes("ply"), 0.5)),
    "ply_nan_vertex": lambda root: _write(root, "nan.ply", _nan_ply()),
    "threemf_not_zip": lambda root: _threemf(root, "garbage.3mf", good_zip=False),
    "threemf_broken_model": lambda root: _threemf(root, "broken.3mf", good_zip=True),
    "png_truncated": lambda root: _write(root, "truncated.png", _truncate(_png_bytes(), 0.5)),
    "png_is_stl": lambda root: _write(root, "mesh.png", _mesh_bytes("stl")),
}


def make_all(root: str | os.PathLike[str]) -> dict[str, Path]:
    """Every corpus file under ``root``, by case name."""
    root = Path(root)
    return {name: maker(root) for name, maker in MAKERS.items()}
