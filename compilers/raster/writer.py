"""Per-material greyscale layer images through OpenImageIO: ``OUT/<Material>/<prefix>00000.tif`` ...

Image ``k`` of a material is layer ``k`` from the build plate up; image column = +x; image row 0 = the largest
y (world +y up in the image), as in the inkjet stack. Halftones (1 bit) are 255 where the material is placed;
contone images (8/16 bit) hold the material's requested fraction scaled to the full range. Resolution tags
give the voxel pitch in dots per inch. Layers are written by a pool of threads, a bounded number in flight.
"""

from __future__ import annotations

import os
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from wfab.compilers.raster.options import FORMATS
from wfab.errors import OutputError

MM_PER_INCH = 25.4


def safe_name(material: str) -> str:
    """A folder name for a material (letters, digits, ``-`` and ``_``)."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in material)


def write_image(path: Path, pixels: np.ndarray, bits: int, dpi: tuple[float, float]) -> None:
    """Write one greyscale image (``pixels`` [rows, columns], uint8 or uint16) with its resolution."""
    height, width = pixels.shape
    spec = oiio.ImageSpec(width, height, 1, "uint16" if pixels.dtype == np.uint16 else "uint8")
    spec.channelnames = ("Y",)
    spec.attribute("oiio:BitsPerSample", int(bits))
    spec.attribute("XResolution", float(dpi[0]))
    spec.attribute("YResolution", float(dpi[1]))
    spec.attribute("ResolutionUnit", "inch")
    if path.suffix == ".tif":
        spec.attribute("compression", "zip")
    output = oiio.ImageOutput.create(str(path))
    if output is None or not output.open(str(path), spec):
        raise OutputError(f"cannot write image: {oiio.geterror() or (output and output.geterror())}", str(path),
                          "check the folder is writable and has space")
    ok = output.write_image(np.ascontiguousarray(pixels[..., None]))
    error = output.geterror()
    output.close()
    if not ok:
        raise OutputError(f"cannot write image: {error}", str(path), "check the disk has space")


class RasterStackWriter:
    """Streams label or fraction slabs to one image per material and layer."""

    def __init__(self, folder: Path, materials: list[str], voxel_mm: tuple[float, float, float], depth: int,
                 image_format: str, prefix: str, workers: int | None = None):
        self.folder, self.depth, self.prefix = folder, depth, prefix
        self.suffix = FORMATS[image_format]
        self.dpi = (MM_PER_INCH / voxel_mm[0], MM_PER_INCH / voxel_mm[1])
        self.folders = [folder / safe_name(name) for name in materials]
        for path in self.folders:
            path.mkdir()
        self.counts = np.zeros(len(materials), np.float64)
        self.files: list[Path] = []
        self.layers = 0
        self.workers = workers or os.cpu_count() or 1
        self._pool = ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="wfab-raster")
        self._pending: deque[Future] = deque()

    def write_labels(self, labels: np.ndarray) -> None:
        """Halftone layers: ``labels`` [z, y, x] with 0 empty and ``m + 1`` material m."""
        for layer in labels:
            planes = [np.where(layer == m + 1, 255, 0).astype(np.uint8) for m in range(len(self.folders))]
            self.counts += [int(np.count_nonzero(p)) for p in planes]
            self._submit(planes)

    def write_fractions(self, fractions: np.ndarray, inside: np.ndarray) -> None:
        """Contone layers: ``fractions`` [z, y, x, m] (0..1), written where ``inside`` [z, y, x] holds."""
        full = (1 << self.depth) - 1
        dtype = np.uint16 if self.depth == 16 else np.uint8
        for layer, mask in zip(fractions, inside, strict=True):
            scaled = np.rint(np.clip(layer, 0.0, 1.0) * full) * mask[..., None]
            planes = [scaled[..., m].astype(dtype) for m in range(len(self.folders))]
            self.counts += [float(p.sum(dtype=np.float64)) / full for p in planes]
            self._submit(planes)

    def _submit(self, planes: list[np.ndarray]) -> None:
        index = self.layers
        self.layers += 1
        for folder, plane in zip(self.folders, planes, strict=True):
            path = folder / f"{self.prefix}{index:05d}{self.suffix}"
            self.files.append(path)
            self._pending.append(self._pool.submit(write_image, path, plane[::-1], self.depth, self.dpi))
        while len(self._pending) > 4 * self.workers:
            self._pending.popleft().result()

    def close(self) -> list[Path]:
        """Wait for every image; returns the files written (layer-major, material order)."""
        try:
            while self._pending:
                self._pending.popleft().result()
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)
        return self.files

    def __enter__(self) -> RasterStackWriter:
        return self

    def __exit__(self, *exc) -> None:
        if exc[0] is not None:
            for job in self._pending:
                job.cancel()
        self._pool.shutdown(wait=True, cancel_futures=True)
