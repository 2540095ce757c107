"""Reading a compiled slice stack back for viewing: an inkjet output folder (``slice_NNNNN.png``, one RGBA
colour per material) or a raster one (``<Material>/<prefix>NNNNN.tif|png``, a greyscale image per material
and layer), both described by ``manifest.json`` (grid in mm, materials with their colours, fidelity report).

Layer ``k`` is layer ``k`` from the build plate up; image column = +x; image row 0 = the largest y.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wfab.errors import VolumeReadError

IMAGE_SUFFIXES = (".png", ".tif", ".tiff")
FIDELITY_COLUMNS = (("requested_fraction", "requested"), ("realised_fraction", "realised"),
                    ("window_mae_3d", "MAE 3D"), ("window_mae_2d", "MAE 2D"), ("worst_layer", "worst layer"))
HINT = "pass a folder written by `wfab compile --target inkjet` or `--target raster`"


def read_image(path: Path) -> np.ndarray:
    """An image as float32 [rows, columns, channels] scaled to 0..1 (OpenImageIO: PNG, TIFF, 1 to 16 bit)."""
    import OpenImageIO as oiio

    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise VolumeReadError(f"cannot read image: {oiio.geterror()}", str(path), "the stack may be incomplete")
    try:
        pixels = image.read_image("float")
    finally:
        image.close()
    if pixels is None:
        raise VolumeReadError("cannot decode image (truncated or corrupt)", str(path), "recompile the stack")
    return np.asarray(pixels, dtype=np.float32).reshape(image.spec().height, image.spec().width, -1)


@dataclass
class StackMaterial:
    """A material of the stack: name, display colour (RGBA 0..255) and, for raster stacks, its images."""

    name: str
    rgba: tuple[int, int, int, int]
    images: list[Path] = field(default_factory=list)


@dataclass
class Stack:
    """A compiled slice stack: grid (mm), materials, per-layer image files and the manifest."""

    folder: Path
    manifest: dict
    origin: tuple[float, float, float]
    voxel: tuple[float, float, float]
    shape: tuple[int, int, int]
    materials: list[StackMaterial]
    slices: list[Path] = field(default_factory=list)

    @property
    def target(self) -> str:
        return str(self.manifest.get("target", ""))

    @property
    def layers(self) -> int:
        return len(self.slices) if self.slices else min((len(m.images) for m in self.materials), default=0)

    def layer_z(self, k: int) -> float:
        """Height (mm) of layer ``k``'s voxel centres."""
        return self.origin[2] + (k + 0.5) * self.voxel[2]

    def layer_rgba(self, k: int) -> np.ndarray:
        """Layer ``k`` as uint8 RGBA [rows, columns, 4] (row 0 = largest y); raster layers are composited."""
        if not 0 <= k < self.layers:
            raise VolumeReadError(f"layer {k} is outside the stack (0..{self.layers - 1})", str(self.folder))
        if self.slices:
            pixels = read_image(self.slices[k])
            if pixels.shape[2] == 3:
                pixels = np.concatenate([pixels, np.ones_like(pixels[..., :1])], axis=2)
            return self._material_pixels(np.round(pixels[..., :4] * 255).astype(np.uint8))
        return self._composite(k)

    def _material_pixels(self, rgba: np.ndarray) -> np.ndarray:
        """Make transparent what is no material's colour (inkjet slices mark empty voxels white)."""
        known = np.zeros(rgba.shape[:2], dtype=bool)
        for material in self.materials:
            known |= (rgba[..., :3] == np.asarray(material.rgba[:3], dtype=np.uint8)).all(axis=-1)
        rgba[..., 3] = np.where(known, rgba[..., 3], 0)
        return rgba

    def _composite(self, k: int) -> np.ndarray:
        colour, coverage = None, None
        for material in self.materials:
            amount = read_image(material.images[k])[..., 0]
            rgb = np.asarray(material.rgba[:3], dtype=np.float32)
            colour = amount[..., None] * rgb if colour is None else colour + amount[..., None] * rgb
            coverage = amount if coverage is None else coverage + amount
        alpha = np.where(coverage > 0, 255, 0)
        return np.dstack([np.clip(np.round(colour), 0, 255), alpha]).astype(np.uint8)

    def fidelity_rows(self) -> list[dict[str, str]]:
        """The manifest's fidelity report, one row per material, values as text."""
        report = (self.manifest.get("fidelity") or {}).get("materials") or {}
        rows = []
        for name, metrics in report.items():
            row = {"material": name}
            for key, label in FIDELITY_COLUMNS:
                value = metrics.get(key)
                row[label] = "" if value is None else (f"{value:.4f}" if isinstance(value, float) else str(value))
            rows.append(row)
        return rows


def _numbered(paths) -> list[Path]:
    def number(path: Path) -> int:
        digits = re.findall(r"\d+", path.stem)
        return int(digits[-1]) if digits else -1

    return sorted((p for p in paths if p.suffix.lower() in IMAGE_SUFFIXES), key=number)


def read_stack(folder: str | Path) -> Stack:
    """Read an inkjet or raster output folder (its ``manifest.json`` and layer images)."""
    folder = Path(folder)
    manifest_path = folder / "manifest.json"
    if not manifest_path.is_file():
        raise VolumeReadError("no manifest.json in the folder, so it is not a compiled stack", str(folder), HINT)
    try:
        manifest = json.loads(manifest_path.read_text())
        grid = manifest["grid"]
        origin, voxel = tuple(grid["origin_mm"]), tuple(grid["voxel_mm"])
        shape = tuple(int(n) for n in grid["shape_xyz"])
        materials = [StackMaterial(m["name"], tuple(m.get("rgba", (128, 128, 128, 255))))
                     for m in manifest["materials"]]
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise VolumeReadError(f"manifest.json is not a wfab stack manifest ({error})", str(manifest_path),
                              HINT) from error
    stack = Stack(folder, manifest, origin, voxel, shape, materials)  # type: ignore[arg-type]
    stack.slices = _numbered(folder.glob("slice_*.png"))
    if not stack.slices:
        for material, entry in zip(materials, manifest["materials"], strict=True):
            material.images = _numbered((folder / str(entry.get("folder", material.name))).glob("*"))
    if stack.layers == 0:
        raise VolumeReadError("the folder has a manifest but no layer images", str(folder), HINT)
    return stack
