"""Folders of 2-D slices (TIFF, PNG, JPEG, EXR...) to :class:`VolumeData`, read with OpenImageIO.

Slices are sorted naturally (``slice_2`` before ``slice_10``); slice ``n`` is ``k = n`` (z grows with
the file order), image row ``r`` is ``j = r`` and column ``c`` is ``i = c``, so voxel (i, j, k) sits at
``origin + (i * dx, j * dy, k * dz)`` mm. Values keep the file's numbers (0-255 for 8-bit); multi-channel
images become vector grids ``(nz, ny, nx, c)``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from wfab.errors import MissingDependencyError, VolumeReadError
from wfab.native_output import native_stderr_without
from wfab.sampled.volumes.volume_data import VolumeData, affine_from_spacing

IMAGE_SUFFIXES = (".tif", ".tiff", ".png", ".jpg", ".jpeg", ".exr", ".bmp", ".pgm", ".ppm")


def natural_key(path: Path) -> list:
    """Sort key that orders embedded numbers by value: ``a2 < a10``."""
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", path.name)]


def _oiio():
    try:
        import OpenImageIO
    except ImportError as error:
        raise MissingDependencyError("reading image stacks needs OpenImageIO", "wfab.sampled.volumes.image_stack",
                                     "pip install OpenImageIO") from error
    return OpenImageIO


def read_slice_image(path: Path) -> np.ndarray:
    """One image as ``(rows, cols, channels)`` in its native number type."""
    oiio = _oiio()
    with native_stderr_without("libpng error:"):  # OpenImageIO's own error below says the same
        image = oiio.ImageInput.open(str(path))
        if image is None:
            raise VolumeReadError(f"cannot open image ({oiio.geterror().strip()})", str(path),
                                  "check the file is a complete TIFF/PNG/JPEG")
        try:
            pixels = image.read_image(oiio.UNKNOWN)
            if pixels is None:
                raise VolumeReadError(f"image is truncated or corrupt ({image.geterror().strip()})", str(path),
                                      "re-export the slice")
        finally:
            image.close()
    pixels = np.asarray(pixels)
    return pixels[:, :, None] if pixels.ndim == 2 else pixels


def stack_files(source: str | Path | Iterable[str | Path]) -> list[Path]:
    """The slice files of a folder (image suffixes only, natural order) or of an explicit list."""
    if isinstance(source, (str, Path)):
        folder = Path(source)
        if not folder.is_dir():
            raise VolumeReadError("image stack folder not found", str(folder), "pass a folder of slices")
        files = sorted((p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES), key=natural_key)
        if not files:
            raise VolumeReadError(f"folder holds no slice images ({', '.join(IMAGE_SUFFIXES)})", str(folder))
        return files
    files = [Path(p) for p in source]
    if not files:
        raise VolumeReadError("empty list of slice images", "read_image_stack", "pass a folder or files")
    return files


def read_image_stack(source: str | Path | Iterable[str | Path], spacing_xyz, origin_xyz=(0.0, 0.0, 0.0), *,
                     name: str = "value", units: str = "", background: float = 0.0) -> VolumeData:
    """Read a stack of slice images as a volume.

    Args:
        source: A folder (natural file order) or an explicit list of files (kept in the given order).
        spacing_xyz: Pitch in mm: one number or ``(dx, dy, dz)`` (dz = slice step).
        origin_xyz: World position (mm) of voxel (0, 0, 0): first slice, first row, first column.
        name: Attribute name.
        units: Units of the values.
        background: Value outside the grid.

    Raises:
        VolumeReadError: A slice is unreadable or its size or channel count differs from the first.
    """
    files = stack_files(source)
    first = read_slice_image(files[0])
    data = np.empty((len(files), *first.shape), dtype=np.float32)
    data[0] = first
    for index, path in enumerate(files[1:], start=1):
        pixels = read_slice_image(path)
        if pixels.shape != first.shape:
            raise VolumeReadError(f"slice shape {pixels.shape} differs from the first {first.shape}",
                                  str(path), "all slices must have the same size and channels")
        data[index] = pixels
    data = data[..., 0] if data.shape[-1] == 1 else data
    where = str(source) if isinstance(source, (str, Path)) else str(files[0])
    return VolumeData(data, affine_from_spacing(spacing_xyz, origin_xyz), name=name, units=units,
                      source=where, background=background, metadata={"files": [str(p) for p in files]})
