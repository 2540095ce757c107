"""Fidelity report: how well a material allocation realises the requested fractions and colour.

Axis conventions: voxel arrays are (z, y, x) with z the layer index, 0 at the bottom (printed
first). Slabs are consecutive runs of layers fed bottom-up in order; a slab may hold any number of
layers. Labels are uint8, 0 = empty and ``m + 1`` = material ``m``.

Material part (:class:`FidelityAccumulator`). Windows tile the grid from the origin: ``w x w x w``
voxels (the last ones along each axis may be partial) and ``w x w x 1`` per layer. In a window the
realised fraction of material ``m`` is (inside voxels labelled ``m + 1``) / (inside voxels) and the
requested fraction the mean requested value over the same inside voxels; the window error is their
absolute difference, averaged over all windows holding at least one inside voxel. A Warp kernel
sums each layer's window tiles (one thread per tile, fixed order); each layer's sums are added to
the open ``w``-layer block in z order, so the report does not depend on how the layers were split
into slabs (integer counts, float64 sums in a fixed order).

Colour part (:class:`ColorFidelity`). Simulated top view, looking down -z from above: each voxel of
material ``m`` is a layer of colour ``c_m`` (linear sRGB) and opacity ``a_m`` (its RGBA alpha, the
opacity of one voxel layer); empty voxels are fully transparent. Layers are composited with the
"over" operator from the bottom up (``image = a c + (1 - a) image``) over a background colour, so only
one (y, x, 3) image is kept. The requested top view is the requested RGB of the top-most inside voxel
of each column. Both images are converted to CIELAB and Gaussian blurred (sigma in pixels = voxel
columns, normalised over the body's footprint so empty columns do not bleed in); the colour error is
CIEDE2000 between the blurred images over the footprint. Excess texture: per pixel, the CIELAB
distance between an image and its blurred version; RMS over the footprint for the simulated image
minus the same for the requested image, so texture already present in the request is not counted.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import warp as wp
from scipy.ndimage import gaussian_filter

from wfab.compilers.shared.colour import (
    delta_e00,
    linear_to_lab,
    linear_to_srgb,
    srgb_to_lab,
    srgb_to_linear,
)
from wfab.errors import DesignError, PlanError


@wp.kernel(enable_backward=False)
def layer_block_sums_kernel(labels: wp.array3d(dtype=wp.uint8), requested: wp.array4d(dtype=wp.float32),
                            inside: wp.array3d(dtype=wp.uint8), window: int,
                            inside_count: wp.array3d(dtype=wp.int64),
                            outside_count: wp.array3d(dtype=wp.int64),
                            realised: wp.array4d(dtype=wp.int64), wanted: wp.array4d(dtype=wp.float64)):
    """One thread per (layer, window tile): inside / stray counts, realised counts, requested sums.

    Each thread alone owns its output cells and visits its voxels in a fixed order, so the sums are
    the same on every device and for every slab split.
    """
    z, tile_y, tile_x = wp.tid()
    material_count = requested.shape[3]
    y_end = wp.min((tile_y + 1) * window, labels.shape[1])
    x_end = wp.min((tile_x + 1) * window, labels.shape[2])
    for y in range(tile_y * window, y_end):
        for x in range(tile_x * window, x_end):
            label = int(labels[z, y, x])
            if inside[z, y, x] == wp.uint8(0):
                if label > 0:
                    outside_count[z, tile_y, tile_x] += wp.int64(1)
                continue
            inside_count[z, tile_y, tile_x] += wp.int64(1)
            if label > 0:
                realised[z, tile_y, tile_x, label - 1] += wp.int64(1)
            for m in range(material_count):
                wanted[z, tile_y, tile_x, m] += wp.float64(requested[z, y, x, m])


def slab_block_sums(labels: np.ndarray, requested: np.ndarray, inside: np.ndarray, window: int,
                    device: str = "cpu") -> tuple[np.ndarray, ...]:
    """Per-layer window-tile sums of a slab (Warp): inside, stray, realised (.., k), requested (.., k)."""
    nz, ny, nx, k = requested.shape
    tiles = (nz, -(-ny // window), -(-nx // window))
    inputs = [wp.array(np.ascontiguousarray(labels), dtype=wp.uint8, device=device),
              wp.array(np.ascontiguousarray(requested, dtype=np.float32), dtype=wp.float32, device=device),
              wp.array(np.ascontiguousarray(inside).view(np.uint8), dtype=wp.uint8, device=device), window]
    outputs = [wp.zeros(tiles, dtype=wp.int64, device=device), wp.zeros(tiles, dtype=wp.int64, device=device),
               wp.zeros(tiles + (k,), dtype=wp.int64, device=device),
               wp.zeros(tiles + (k,), dtype=wp.float64, device=device)]
    wp.launch(layer_block_sums_kernel, dim=tiles, inputs=inputs, outputs=outputs, device=device)
    return tuple(output.numpy() for output in outputs)


def _check_slab(labels: np.ndarray, inside: np.ndarray, plane: tuple[int, int], where: str) -> None:
    """Raise DesignError unless labels and inside are (nz, NY, NX) of the right types."""
    if labels.ndim != 3 or labels.shape[1:] != plane or inside.shape != labels.shape:
        raise DesignError(f"Slab shapes labels {labels.shape}, inside {inside.shape} do not match the "
                          f"grid's (nz, {plane[0]}, {plane[1]}).", where,
                          "Pass (z, y, x) arrays of one slab.")
    if labels.dtype != np.uint8 or inside.dtype != np.bool_:
        raise DesignError(f"Slab dtypes labels {labels.dtype}, inside {inside.dtype}; expected uint8, bool.",
                          where, "Labels are 0 = empty, m + 1 = material m.")


class _LayerCursor:
    """Tracks the next layer index and refuses more layers than the grid holds."""

    def __init__(self, layer_count: int, where: str):
        self.next_layer, self.layer_count, self.where = 0, layer_count, where

    def advance(self, layers: int) -> int:
        """Reserve ``layers`` layers; returns the index of the first."""
        if self.next_layer + layers > self.layer_count:
            raise PlanError(f"Slab of {layers} layers at z={self.next_layer} overruns the grid's "
                            f"{self.layer_count} layers.", self.where, "Feed each layer once, bottom-up.")
        first, self.next_layer = self.next_layer, self.next_layer + layers
        return first


class FidelityAccumulator:
    """Streaming realised-vs-requested material statistics, fed slab by slab.

    Args:
        material_names: names of the k materials (label m + 1 is material m).
        grid_shape: (NZ, NY, NX) voxels of the whole grid.
        window: window edge in voxels (8 gives 8x8x8 and 8x8x1 windows).
        device: Warp device that sums each slab's window tiles.
    """

    def __init__(self, material_names: Sequence[str], grid_shape: tuple[int, int, int], window: int = 8,
                 device: str = "cpu"):
        if window < 1 or len(grid_shape) != 3 or min(grid_shape) < 1:
            raise DesignError(f"Bad fidelity grid {grid_shape} or window {window}.", "FidelityAccumulator",
                              "grid_shape is (NZ, NY, NX) >= 1 and window >= 1 voxels.")
        self.names, self.shape, self.window = tuple(material_names), tuple(grid_shape), window
        self.device = device
        k, nz = len(self.names), grid_shape[0]
        self.cursor = _LayerCursor(nz, "FidelityAccumulator.add")
        blocks = (-(-grid_shape[1] // window), -(-grid_shape[2] // window))
        self.layer_inside = np.zeros(nz, np.int64)
        self.layer_realised = np.zeros((nz, k), np.int64)
        self.layer_requested = np.zeros((nz, k))
        self.outside_material = 0
        self.plane_error, self.plane_windows = np.zeros(k), 0
        self.cube_error, self.cube_windows = np.zeros(k), 0
        self.open_inside = np.zeros(blocks, np.int64)
        self.open_realised = np.zeros(blocks + (k,), np.int64)
        self.open_requested = np.zeros(blocks + (k,))
        self.layer_plane_error, self.layer_plane_windows = np.zeros((nz, k)), np.zeros(nz, np.int64)
        self.block_cube_error = np.zeros((-(-nz // window), k))
        self.block_cube_windows = np.zeros(-(-nz // window), np.int64)
        self.layer_outside = np.zeros(nz, np.int64)

    def add(self, labels: np.ndarray, requested: np.ndarray, inside: np.ndarray) -> None:
        """Add the next slab: labels (nz, NY, NX) uint8, requested (nz, NY, NX, k), inside bool."""
        where = "FidelityAccumulator.add"
        _check_slab(labels, inside, self.shape[1:], where)
        if requested.shape != labels.shape + (len(self.names),):
            raise DesignError(f"Requested fractions have shape {requested.shape}, expected "
                              f"{labels.shape + (len(self.names),)}.", where, "One fraction per material.")
        if labels.size and int(labels.max()) > len(self.names):
            raise DesignError(f"Label {int(labels.max())} names no material (there are {len(self.names)}).",
                              where, "Labels are 0 = empty, m + 1 = material m.")
        first = self.cursor.advance(labels.shape[0])
        sums = slab_block_sums(labels, requested, inside, self.window, self.device)
        for offset in range(labels.shape[0]):
            self._add_layer(first + offset, *(array[offset] for array in sums))

    def add_tile_sums(self, inside: np.ndarray, realised: np.ndarray, wanted: np.ndarray) -> None:
        """Add the next slab from per-layer window-tile sums computed elsewhere (e.g. a fused kernel that
        puts no material outside the body).

        Args:
            inside: (nz, TY, TX) inside-voxel counts per tile.
            realised: (nz, TY, TX, k) voxels of each material; wanted: (nz, TY, TX, k) requested sums.
        """
        first = self.cursor.advance(inside.shape[0])
        no_stray = np.zeros(inside.shape[1:], np.int64)
        for offset in range(inside.shape[0]):
            self._add_layer(first + offset, inside[offset], no_stray, realised[offset], wanted[offset])

    def _add_layer(self, z: int, inside_blocks: np.ndarray, outside_blocks: np.ndarray,
                   realised: np.ndarray, wanted: np.ndarray) -> None:
        """Fold one layer's tile sums: its 8x8x1 errors and its share of the open 8x8x8 block."""
        self.layer_outside[z] = outside_blocks.sum()
        self.outside_material += int(self.layer_outside[z])
        self.layer_inside[z] = inside_blocks.sum()
        self.layer_realised[z], self.layer_requested[z] = realised.sum(axis=(0, 1)), wanted.sum(axis=(0, 1))
        error, windows = _window_error(inside_blocks, realised, wanted)
        self.layer_plane_error[z], self.layer_plane_windows[z] = error, windows
        self.plane_error += error
        self.plane_windows += windows
        self.open_inside += inside_blocks
        self.open_realised += realised
        self.open_requested += wanted
        if (z + 1) % self.window == 0 or z + 1 == self.shape[0]:
            self._close_block(z // self.window)

    def _close_block(self, block: int) -> None:
        """Fold the finished w-layer block into the 8x8x8 error and start a new one."""
        error, windows = _window_error(self.open_inside, self.open_realised, self.open_requested)
        self.block_cube_error[block], self.block_cube_windows[block] = error, windows
        self.cube_error += error
        self.cube_windows += windows
        self.open_inside[:] = 0
        self.open_realised[:] = 0
        self.open_requested[:] = 0

    def start_at(self, z0: int) -> None:
        """Take layers from ``z0`` on (a z-range of a job split over processes); ``z0`` starts a window."""
        if z0 % self.window or self.cursor.next_layer or not 0 <= z0 <= self.shape[0]:
            raise PlanError(f"a fidelity z-range must start on a multiple of {self.window} layers before any "
                            f"layer was added, got z0={z0}", "FidelityAccumulator.start_at",
                            f"split jobs at multiples of {self.window} layers")
        self.cursor.next_layer = z0

    def partial(self, k0: int, k1: int) -> dict[str, np.ndarray]:
        """The per-layer and per-window sums of layers ``[k0, k1)`` (``k0``, ``k1`` on window edges or the top),
        for :meth:`merged`."""
        b0, b1 = k0 // self.window, -(-k1 // self.window)
        return {"k0": np.int64(k0), "k1": np.int64(k1), "layer_inside": self.layer_inside[k0:k1],
                "layer_realised": self.layer_realised[k0:k1], "layer_requested": self.layer_requested[k0:k1],
                "layer_outside": self.layer_outside[k0:k1], "layer_plane_error": self.layer_plane_error[k0:k1],
                "layer_plane_windows": self.layer_plane_windows[k0:k1],
                "block_cube_error": self.block_cube_error[b0:b1], "block_cube_windows": self.block_cube_windows[b0:b1]}

    @classmethod
    def merged(cls, material_names: Sequence[str], grid_shape: tuple[int, int, int], partials: Sequence[dict],
               window: int = 8) -> FidelityAccumulator:
        """The accumulator of a whole grid from the :meth:`partial` sums of consecutive z-ranges covering it.

        The running sums are replayed layer by layer and window by window in z order, so the report equals
        (bit for bit) the one a single accumulator fed every layer would give.
        """
        merged = cls(material_names, grid_shape, window)
        edge = 0
        for part in sorted(partials, key=lambda p: int(p["k0"])):
            k0, k1 = int(part["k0"]), int(part["k1"])
            if k0 != edge:
                raise PlanError(f"fidelity partial sums start at layer {k0}, expected {edge}",
                                "FidelityAccumulator.merged", "merge the partial sums of every z-range")
            merged._replay(part, k0, k1)
            edge = k1
        if edge != grid_shape[0]:
            raise PlanError(f"fidelity partial sums end at layer {edge} of {grid_shape[0]}",
                            "FidelityAccumulator.merged", "merge the partial sums of every z-range")
        merged.cursor.next_layer = edge
        return merged

    def _replay(self, part: dict, k0: int, k1: int) -> None:
        for name in ("layer_inside", "layer_realised", "layer_requested", "layer_outside", "layer_plane_error",
                     "layer_plane_windows"):
            getattr(self, name)[k0:k1] = part[name]
        b0 = k0 // self.window
        self.block_cube_error[b0:b0 + len(part["block_cube_windows"])] = part["block_cube_error"]
        self.block_cube_windows[b0:b0 + len(part["block_cube_windows"])] = part["block_cube_windows"]
        for z in range(k0, k1):
            self.outside_material += int(self.layer_outside[z])
            self.plane_error += self.layer_plane_error[z]
            self.plane_windows += int(self.layer_plane_windows[z])
        for block in range(b0, b0 + len(part["block_cube_windows"])):
            self.cube_error += self.block_cube_error[block]
            self.cube_windows += int(self.block_cube_windows[block])

    def report(self) -> dict:
        """JSON-serialisable summary of everything added so far (a partial last block included)."""
        open_error, open_windows = _window_error(self.open_inside, self.open_realised, self.open_requested)
        cube_error, cube_windows = self.cube_error + open_error, self.cube_windows + open_windows
        total_inside = int(self.layer_inside.sum())
        materials = {name: self._material_entry(m, total_inside, cube_error[m] / max(cube_windows, 1))
                     for m, name in enumerate(self.names)}
        return {"grid_shape": list(self.shape), "layers_seen": self.cursor.next_layer,
                "window": self.window, "inside_voxels": total_inside,
                "material_voxels_outside_body": self.outside_material,
                "windows_3d": int(cube_windows), "windows_2d": int(self.plane_windows),
                "materials": materials}

    def _material_entry(self, m: int, total_inside: int, cube_mae: float) -> dict:
        """Report entry of material ``m``."""
        realised = float(self.layer_realised[:, m].sum() / max(total_inside, 1))
        requested = float(self.layer_requested[:, m].sum() / max(total_inside, 1))
        occupied = self.layer_inside > 0
        deviation = np.zeros(len(occupied))
        deviation[occupied] = (self.layer_realised[occupied, m] - self.layer_requested[occupied, m]) / \
            self.layer_inside[occupied]
        worst = int(np.argmax(np.abs(deviation))) if occupied.any() else None
        return {"requested_fraction": requested, "realised_fraction": realised,
                "window_mae_3d": float(cube_mae),
                "window_mae_2d": float(self.plane_error[m] / max(self.plane_windows, 1)),
                "worst_layer": worst,
                "worst_layer_deviation": 0.0 if worst is None else float(deviation[worst])}


def _window_error(inside: np.ndarray, realised: np.ndarray, wanted: np.ndarray) -> tuple[np.ndarray, int]:
    """Sum over body windows of |realised - requested| per material, and the number of such windows."""
    body = inside > 0
    count = inside[body][:, None].astype(np.float64)
    error = np.abs(realised[body] / count - wanted[body] / count).sum(axis=0)
    return error, int(body.sum())


class ColorFidelity:
    """Streaming simulated top view vs requested top view, in CIEDE2000 after a CIELAB blur.

    Args:
        material_rgba: (k, 4) straight-alpha sRGB floats 0..1 per material; alpha is the opacity of
            one voxel layer of that material.
        grid_shape: (NZ, NY, NX) voxels of the whole grid.
        sigma_px: Gaussian blur sigma in pixels (voxel columns); a pair gives (y, x).
        background_rgb: sRGB colour seen through the bottom of the part (the tray), default white.
    """

    def __init__(self, material_rgba: np.ndarray, grid_shape: tuple[int, int, int],
                 sigma_px: float | tuple[float, float] = 12.0, background_rgb: Sequence[float] = (1, 1, 1)):
        material_rgba = np.asarray(material_rgba, dtype=np.float64)
        if material_rgba.ndim != 2 or material_rgba.shape[1] != 4:
            raise DesignError(f"material_rgba has shape {material_rgba.shape}, expected (k, 4).",
                              "ColorFidelity", "One straight-alpha sRGB colour per material.")
        self.shape, self.sigma = tuple(grid_shape), sigma_px
        self.colour = np.vstack([np.zeros(3), srgb_to_linear(material_rgba[:, :3])])
        self.opacity = np.concatenate([[0.0], np.clip(material_rgba[:, 3], 0.0, 1.0)])
        plane = tuple(grid_shape[1:])
        background = srgb_to_linear(np.asarray(background_rgb, dtype=np.float64))
        self.simulated = np.broadcast_to(background, plane + (3,)).copy()
        self.requested = np.zeros(plane + (3,))
        self.footprint = np.zeros(plane, dtype=bool)
        self.cursor = _LayerCursor(grid_shape[0], "ColorFidelity.add")

    def add(self, labels: np.ndarray, requested_rgba: np.ndarray, inside: np.ndarray) -> None:
        """Composite the next slab: labels (nz, NY, NX) uint8, requested (nz, NY, NX, 3|4) sRGB, inside."""
        where = "ColorFidelity.add"
        _check_slab(labels, inside, self.shape[1:], where)
        if requested_rgba.shape[:3] != labels.shape or requested_rgba.shape[3] not in (3, 4):
            raise DesignError(f"Requested colours have shape {requested_rgba.shape}, expected "
                              f"{labels.shape + (4,)}.", where, "Straight-alpha sRGB per voxel.")
        if labels.size and int(labels.max()) >= len(self.opacity):
            raise DesignError(f"Label {int(labels.max())} has no material colour.", where,
                              f"Give {int(labels.max())} material colours.")
        self.cursor.advance(labels.shape[0])
        for layer in range(labels.shape[0]):
            opacity = self.opacity[labels[layer]][..., None]
            self.simulated = opacity * self.colour[labels[layer]] + (1.0 - opacity) * self.simulated
            self.requested[inside[layer]] = requested_rgba[layer][..., :3][inside[layer]]
            self.footprint |= inside[layer]

    def export_state(self) -> dict[str, np.ndarray]:
        """The composited top views so far and the next layer: what a later z-range continues from."""
        return {"next_layer": np.int64(self.cursor.next_layer), "simulated": self.simulated.copy(),
                "requested": self.requested.copy(), "footprint": self.footprint.copy()}

    def import_state(self, state: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`export_state` of the layers below (the next slab added starts there)."""
        if state["simulated"].shape != self.simulated.shape:
            raise PlanError(f"colour fidelity state {state['simulated'].shape} does not match the grid's "
                            f"{self.simulated.shape}", "ColorFidelity.import_state", "pass the state of this job")
        self.simulated, self.requested = state["simulated"].copy(), state["requested"].copy()
        self.footprint = state["footprint"].copy()
        self.cursor.next_layer = int(state["next_layer"])

    def simulated_srgb(self) -> np.ndarray:
        """The simulated top view so far, sRGB (NY, NX, 3)."""
        return linear_to_srgb(self.simulated)

    def report(self) -> dict:
        """JSON-serialisable colour summary: blurred CIEDE2000 mean/p95 and excess texture."""
        if not self.footprint.any():
            return {"pixels": 0, "sigma_px": _sigma_list(self.sigma), "delta_e00_mean": None,
                    "delta_e00_p95": None, "excess_texture": None}
        simulated_lab = linear_to_lab(self.simulated)
        requested_lab = srgb_to_lab(np.clip(self.requested, 0.0, 1.0))
        simulated_blur = _masked_blur(simulated_lab, self.footprint, self.sigma)
        requested_blur = _masked_blur(requested_lab, self.footprint, self.sigma)
        error = delta_e00(simulated_blur[self.footprint], requested_blur[self.footprint])
        simulated_texture = _rms_residual(simulated_lab, simulated_blur, self.footprint)
        requested_texture = _rms_residual(requested_lab, requested_blur, self.footprint)
        return {"pixels": int(self.footprint.sum()), "sigma_px": _sigma_list(self.sigma),
                "delta_e00_mean": float(error.mean()), "delta_e00_p95": float(np.percentile(error, 95)),
                "texture_rms_simulated": simulated_texture, "texture_rms_requested": requested_texture,
                "excess_texture": simulated_texture - requested_texture}


def _sigma_list(sigma: float | tuple[float, float]) -> list[float]:
    """Blur sigma as a JSON list [y, x]."""
    return [float(sigma)] * 2 if np.isscalar(sigma) else [float(s) for s in sigma]


def _masked_blur(lab: np.ndarray, mask: np.ndarray, sigma: float | tuple[float, float]) -> np.ndarray:
    """Gaussian blur of each CIELAB channel, normalised over ``mask`` (normalised convolution)."""
    weight = gaussian_filter(mask.astype(np.float64), sigma, mode="constant")
    weight = np.maximum(weight, 1e-12)
    blurred = [gaussian_filter(np.where(mask, lab[..., c], 0.0), sigma, mode="constant") / weight
               for c in range(3)]
    return np.stack(blurred, axis=-1)


def _rms_residual(lab: np.ndarray, blurred: np.ndarray, mask: np.ndarray) -> float:
    """RMS over ``mask`` of the per-pixel CIELAB distance between an image and its blur."""
    return float(np.sqrt(np.mean(np.sum((lab[mask] - blurred[mask]) ** 2, axis=-1))))


def format_report(report: dict, color: dict | None = None) -> str:
    """Printable table of a :meth:`FidelityAccumulator.report` (and optional colour report)."""
    from io import StringIO

    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"Fidelity ({report['inside_voxels']} inside voxels, window {report['window']})")
    for heading in ("material", "requested", "realised", "MAE 3D", "MAE 2D", "worst layer", "deviation"):
        table.add_column(heading, justify="left" if heading == "material" else "right")
    for name, entry in report["materials"].items():
        table.add_row(name, f"{entry['requested_fraction']:.4f}", f"{entry['realised_fraction']:.4f}",
                      f"{entry['window_mae_3d']:.4f}", f"{entry['window_mae_2d']:.4f}",
                      str(entry["worst_layer"]), f"{entry['worst_layer_deviation']:+.4f}")
    buffer = StringIO()
    console = Console(file=buffer, width=110, color_system=None)
    console.print(table)
    if color is not None and color["pixels"]:
        console.print(f"Colour: mean dE00 {color['delta_e00_mean']:.2f}, p95 {color['delta_e00_p95']:.2f}, "
                      f"excess texture {color['excess_texture']:+.2f} (sigma {color['sigma_px']} px, "
                      f"{color['pixels']} px)")
    return buffer.getvalue()
