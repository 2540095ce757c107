"""Soft proofing: what a colour print will look like from above under the inkjet colour model.

The design's ``color_rgba`` is sampled on a grid (x-y pitch from ``resolution``), each column's top-most inside
voxel gives the colour seen from above, and the colour pipeline the compile would use (the analytic table, a
user table, or an ICC printer profile through LittleCMS: ``color_choice.model_for_options``) maps it to material
fractions whose colour the forward model predicts (optically thick, as a part's colour shell over its core).
The proof reports, per pixel, the CIEDE2000 ΔE00 between request and prediction; pixels above
``threshold`` (3 ΔE00 by default) are out of gamut and marked in the proof image with a grey hatch, as image
editors' gamut warnings do. Lengths in mm; colours sRGB floats 0..1 (the predicted print clipped to sRGB for
display: printed cyan lies outside it).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from wfab.compilers.shared.colour import delta_e00, srgb_to_lab, xyz_to_lab, xyz_to_srgb
from wfab.errors import DesignError, OutputError

OUT_OF_GAMUT_DE00 = 3.0
HATCH_RGB = (0.5, 0.5, 0.5)


@dataclass(frozen=True)
class Proof:
    """A soft proof of a top view (rows from +y at the top, as an image).

    Attributes:
        requested: (NY, NX, 3) sRGB the design asks for (0 outside the footprint).
        predicted: (NY, NX, 3) sRGB the print is predicted to show (clipped to sRGB).
        delta_e00: (NY, NX) CIEDE2000 between them, NaN outside the footprint.
        footprint: (NY, NX) columns with material.
        threshold: ΔE00 above which a pixel is out of gamut.
    """

    requested: np.ndarray
    predicted: np.ndarray
    delta_e00: np.ndarray
    footprint: np.ndarray
    threshold: float = OUT_OF_GAMUT_DE00

    @property
    def out_of_gamut(self) -> np.ndarray:
        """Footprint pixels whose predicted colour is more than ``threshold`` ΔE00 from the request."""
        return self.footprint & (np.nan_to_num(self.delta_e00, nan=0.0) > self.threshold)

    def summary(self) -> dict:
        """Mean / 95th percentile ΔE00 and the out-of-gamut share of the footprint."""
        error = self.delta_e00[self.footprint]
        if error.size == 0:
            return {"pixels": 0, "delta_e00_mean": None, "delta_e00_p95": None, "out_of_gamut_share": None}
        return {"pixels": int(error.size), "delta_e00_mean": float(error.mean()),
                "delta_e00_p95": float(np.percentile(error, 95)), "threshold": self.threshold,
                "out_of_gamut_share": float(self.out_of_gamut.sum() / error.size)}

    def marked(self) -> np.ndarray:
        """The predicted print with out-of-gamut pixels hatched grey (white outside the footprint)."""
        rows, columns = np.indices(self.footprint.shape)
        hatch = self.out_of_gamut & (((rows + columns) // 3) % 2 == 0)
        image = np.where(self.footprint[..., None], self.predicted, 1.0)
        return np.where(hatch[..., None], np.asarray(HATCH_RGB), image)


def top_view_rgba(design, resolution: int = 256, device: str | None = "cpu") -> tuple[np.ndarray, np.ndarray]:
    """The colour seen from above per column: (NY, NX, 4) RGBA (image rows, +y first) and the footprint."""
    from wfab.kernels.grid import Grid
    from wfab.kernels.sampling import sample_grid

    bounds = design.bounds()
    if bounds is None:
        raise DesignError("the design is unbounded, so it cannot be proofed", design.node.label(),
                          "intersect it with a bounded body (wf.box(...) & ...)")
    low, high = (np.asarray(corner, dtype=np.float64) for corner in bounds)
    pitch = float(np.max((high - low)[:2])) / max(int(resolution), 2)
    grid = Grid.covering(design, (pitch, pitch, min(pitch, float(high[2] - low[2]) / 4 or pitch)))
    nx, ny, _ = grid.shape
    colour, footprint = np.zeros((ny, nx, 4)), np.zeros((ny, nx), dtype=bool)
    for slab in sample_grid(design, grid, ["color_rgba"], device=device):
        values, defined = slab.values["color_rgba"], slab.defined["color_rgba"]
        for layer in range(slab.sdf.shape[0]):  # bottom-up: a higher voxel covers a lower one
            seen = (slab.sdf[layer] <= 0.0) & defined[layer].reshape(ny, nx)
            colour[seen] = values[layer].reshape(ny, nx, -1)[seen][:, :4]
            footprint |= seen
    return colour[::-1], footprint[::-1]


def soft_proof(rgba: np.ndarray, footprint: np.ndarray, model, threshold: float = OUT_OF_GAMUT_DE00) -> Proof:
    """The proof of top-view colours through a colour model (``ColorModel``): prediction and ΔE00 per pixel."""
    from wfab.compilers.inkjet.color import predict_xyz

    requested = np.clip(np.asarray(rgba, dtype=np.float64)[..., :3], 0.0, 1.0)
    fractions = model.rgba_to_fractions(np.concatenate([requested, np.ones(requested.shape[:-1] + (1,))], -1))
    predicted_xyz = predict_xyz(fractions)
    error = delta_e00(xyz_to_lab(predicted_xyz), srgb_to_lab(requested))
    return Proof(np.where(footprint[..., None], requested, 0.0), xyz_to_srgb(predicted_xyz),
                 np.where(footprint, error, np.nan), footprint, float(threshold))


def delta_e_image(delta: np.ndarray, footprint: np.ndarray, top: float = 10.0) -> np.ndarray:
    """A ΔE00 map as sRGB: black (0) through red and yellow to white (``top`` and above); mid grey outside."""
    level = np.clip(np.nan_to_num(delta, nan=0.0) / top, 0.0, 1.0)[..., None]
    ramp = np.concatenate([np.clip(3 * level, 0, 1), np.clip(3 * level - 1, 0, 1), np.clip(3 * level - 2, 0, 1)], -1)
    return np.where(footprint[..., None], ramp, 0.5)


def render_proof(design, out: str | Path, resolution: int = 256, color_profile: str | None = None,
                 source_profile: str | None = None, intent: str = "relative", color_table: str | None = None,
                 threshold: float = OUT_OF_GAMUT_DE00, device: str | None = "cpu") -> tuple[list[Path], dict]:
    """Write the soft proof of ``design``: ``out`` (requested | predicted print, out-of-gamut hatched),
    ``<out>_delta_e00.png`` (the ΔE00 map, 0..10) and ``<out>.json`` (the summary). Returns paths and summary."""
    from PIL import Image

    from wfab.compilers.inkjet.color_choice import model_for_options

    out = Path(out)
    if not out.parent.is_dir():
        raise OutputError("proof folder does not exist", str(out.parent), "create it first")
    options = SimpleNamespace(color_profile=color_profile, source_profile=source_profile, intent=intent,
                              color_table=color_table)
    rgba, footprint = top_view_rgba(design, resolution, device)
    proof = soft_proof(rgba, footprint, model_for_options(options), threshold)
    side = np.where(footprint[..., None], proof.requested, 1.0)
    gap = np.ones((side.shape[0], 4, 3))
    paths = [out, out.with_name(out.stem + "_delta_e00.png"), out.with_suffix(".json")]
    _save_png(np.hstack([side, gap, proof.marked()]), paths[0], Image)
    _save_png(delta_e_image(proof.delta_e00, footprint), paths[1], Image)
    summary = proof.summary() | {"color_profile": color_profile, "intent": intent if color_profile else None}
    paths[2].write_text(json.dumps(summary, indent=2))
    return paths, summary


def _save_png(srgb: np.ndarray, path: Path, image_module) -> None:
    partial = path.with_name(f".{path.name}.partial.png")
    image_module.fromarray(np.rint(np.clip(srgb, 0.0, 1.0) * 255).astype(np.uint8)).save(partial)
    partial.replace(path)
