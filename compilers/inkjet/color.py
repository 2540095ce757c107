"""Colour inkjet model: RGBA (sRGB, straight alpha) -> volume fractions of six J750 colour materials.

Materials, in output order (``COLOR_MATERIALS``): VeroCyan, VeroMagenta, VeroYellow, VeroBlack,
VeroPureWhite, VeroClear, with the sRGB 8-bit reference colours of formats.md.

Appearance model (the forward model, :func:`predict_rgba`). Each opaque colour material *i* has a
linear-sRGB reflectance ``rho_i`` (its reference colour, sRGB-decoded). A voxel-scale mixture with
fractions ``w_i`` of the five opaque materials (renormalised to sum 1) looks like the Yule-Nielsen
modified Neugebauer average ``rho = (sum_i w_i rho_i^(1/n))^n`` per linear channel, ``n = 2``
(``YULE_NIELSEN_N``). ``n = 1`` would be plain area-weighted (additive) mixing, ``n -> inf`` pure
subtractive (Beer-Lambert) mixing of absorbances; ``n = 2`` is the usual value for translucent,
scattering media such as photopolymers, where light enters one droplet and leaves through another.
VeroClear does not take part in the colour: it sets opacity, ``alpha = 1 - f_clear``.

Lookup table. An ``N x N x N`` grid over sRGB (axes r, g, b in that order; node ``i`` at value
``i / (N - 1)``; default ``N = 17``) stores, per node, the six fractions that minimise
``|Lab(predicted) - Lab(target)|^2 + REGULARISATION * |f|^2`` over the simplex (CIELAB under D65).
Gamut handling: the minimiser of the CIELAB distance is by construction the nearest reachable colour
in CIELAB (Euclidean, i.e. Delta E 1976), so out-of-gamut targets (pure sRGB primaries, paper white
255,255,255 which is lighter than VeroPureWhite) map to that nearest colour. The tiny regulariser
makes the choice among equal-colour mixtures unique and smooth across the grid (it prefers spreading
over many materials), so that trilinear interpolation between nodes stays accurate. The table is
solved once by a batched projected-gradient method (all nodes at once, colour-science conversions on
whole batches), shipped as ``data/color_j750_lut17.json`` and, for other parameters, cached under
``$WFAB_CACHE_DIR`` (default ``~/.cache/wfab``), both keyed by :func:`model_id`.

Alpha: the table is read at the colour's RGB, then every fraction is scaled by ``alpha`` and
``1 - alpha`` is added to VeroClear: alpha 0 is all clear, alpha 1 the table's opaque mixture.
Evaluation (numpy :meth:`ColorModel.rgba_to_fractions`, Warp :func:`lut_fraction`) is trilinear
interpolation of the table with inputs clamped to [0, 1]. A user table (``ColorModel.from_file``,
an ICC-like RGB grid -> 6 fractions in ``.json`` or ``.npy``) replaces the analytic model.
Colour values are unitless floats 0..1 throughout.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import warp as wp

from wfab.compilers.shared.colour import linear_to_lab, linear_to_srgb, srgb_to_lab, srgb_to_linear
from wfab.errors import DesignError, VolumeReadError

COLOR_MATERIALS = ("VeroCyan", "VeroMagenta", "VeroYellow", "VeroBlack", "VeroPureWhite", "VeroClear")
MATERIAL_SRGB8 = {
    "VeroCyan": (0, 90, 158),
    "VeroMagenta": (166, 33, 98),
    "VeroYellow": (200, 189, 3),
    "VeroBlack": (26, 26, 29),
    "VeroPureWhite": (240, 240, 240),
    "VeroClear": (227, 233, 253),
}
CLEAR_INDEX = 5
OPAQUE_COUNT = 5
YULE_NIELSEN_N = 2.0
REGULARISATION = 0.25
DEFAULT_GRID = 17
SOLVER_VERSION = 1
LUT_FORMAT = "wfab-color-lut"
SHIPPED_LUT = Path(__file__).parent / "data" / "color_j750_lut17.json"


def material_srgb() -> np.ndarray:
    """Reference colours of ``COLOR_MATERIALS`` as sRGB floats, shape (6, 3)."""
    return np.array([MATERIAL_SRGB8[name] for name in COLOR_MATERIALS], dtype=np.float64) / 255.0


# --- forward (appearance) model ----------------------------------------------------------------

def _mix_linear(opaque_weights: np.ndarray) -> np.ndarray:
    """Yule-Nielsen mixture of the five opaque materials; weights (..., 5) summing to 1."""
    reflectance = srgb_to_linear(material_srgb()[:OPAQUE_COUNT])
    root = reflectance ** (1.0 / YULE_NIELSEN_N)
    return (opaque_weights @ root) ** YULE_NIELSEN_N


def predict_rgba(fractions: np.ndarray) -> np.ndarray:
    """Predicted straight-alpha sRGB colour of material fractions (the forward model).

    Args:
        fractions: (..., 6) volume fractions in ``COLOR_MATERIALS`` order.

    Returns:
        (..., 4) sRGB floats 0..1 and alpha = 1 - clear fraction. All-clear voxels get VeroClear's
        reference colour with alpha 0.
    """
    fractions = _check_last_axis(np.asarray(fractions, dtype=np.float64), 6, "predict_rgba(fractions)")
    opaque = np.clip(fractions[..., :OPAQUE_COUNT], 0.0, None)
    total = opaque.sum(axis=-1, keepdims=True)
    has_colour = total[..., 0] > 1e-12
    weights = np.where(has_colour[..., None], opaque / np.maximum(total, 1e-12), 0.0)
    rgb = linear_to_srgb(_mix_linear(weights))
    rgb = np.where(has_colour[..., None], rgb, material_srgb()[CLEAR_INDEX])
    alpha = np.clip(1.0 - fractions[..., CLEAR_INDEX], 0.0, 1.0)
    return np.concatenate([rgb, alpha[..., None]], axis=-1)


def predict_rgb(fractions: np.ndarray) -> np.ndarray:
    """Predicted sRGB colour (..., 3) of fractions (..., 6); see :func:`predict_rgba`."""
    return predict_rgba(fractions)[..., :3]


# --- solving the table -------------------------------------------------------------------------

def model_id(grid_size: int = DEFAULT_GRID) -> str:
    """Cache id of the analytic table: name, version and every parameter that changes it."""
    params = {"name": "j750_color_yn", "solver": SOLVER_VERSION, "n": YULE_NIELSEN_N,
              "regularisation": REGULARISATION, "grid": grid_size, "materials": MATERIAL_SRGB8}
    digest = hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:12]
    return f"j750_color_yn@{SOLVER_VERSION}-{digest}"


def project_to_simplex(points: np.ndarray) -> np.ndarray:
    """Euclidean projection of each row of (P, k) onto the probability simplex (Duchi et al. 2008)."""
    ordered = -np.sort(-points, axis=1)
    cumulative = np.cumsum(ordered, axis=1) - 1.0
    ranks = np.arange(1, points.shape[1] + 1)
    last = np.count_nonzero(ordered - cumulative / ranks > 0, axis=1) - 1
    theta = cumulative[np.arange(len(points)), last] / (last + 1)
    return np.maximum(points - theta[:, None], 0.0)


def _objective(weights: np.ndarray, target_lab: np.ndarray) -> np.ndarray:
    """Per-row cost: squared CIELAB distance plus the small smoothing regulariser."""
    lab = linear_to_lab(_mix_linear(weights))
    return np.sum((lab - target_lab) ** 2, axis=1) + REGULARISATION * np.sum(weights**2, axis=1)


def _gradient(weights: np.ndarray, target_lab: np.ndarray, base: np.ndarray) -> np.ndarray:
    """Forward-difference gradient of :func:`_objective`, all rows at once."""
    step = 1e-6
    gradient = np.empty_like(weights)
    for column in range(weights.shape[1]):
        moved = weights.copy()
        moved[:, column] += step
        gradient[:, column] = (_objective(moved, target_lab) - base) / step
    return gradient


def _simplex_lattice(parts: int, size: int = OPAQUE_COUNT) -> np.ndarray:
    """All mixtures with fractions in steps of 1/parts over ``size`` materials (stars and bars)."""
    bars = np.array(list(itertools.combinations(range(parts + size - 1), size - 1)))
    edges = np.hstack([np.full((len(bars), 1), -1), bars, np.full((len(bars), 1), parts + size - 1)])
    return (np.diff(edges, axis=1) - 1) / parts


def solve_opaque_fractions(target_srgb: np.ndarray, iterations: int = 250) -> np.ndarray:
    """Opaque mixtures (P, 5) whose predicted colour is nearest (CIELAB) to each sRGB target (P, 3).

    Starts every target from the best point of a simplex lattice, then runs projected gradient
    descent with a per-target adaptive step (accept and grow on improvement, else halve).
    """
    target_lab = srgb_to_lab(np.asarray(target_srgb, dtype=np.float64).reshape(-1, 3))
    lattice = _simplex_lattice(10)
    lattice_lab = linear_to_lab(_mix_linear(lattice))
    distance = ((target_lab[:, None, :] - lattice_lab[None, :, :]) ** 2).sum(axis=2)
    weights = lattice[np.argmin(distance, axis=1)].copy()
    cost = _objective(weights, target_lab)
    step = np.full(len(weights), 1e-4)
    for _ in range(iterations):
        trial = project_to_simplex(weights - step[:, None] * _gradient(weights, target_lab, cost))
        trial_cost = _objective(trial, target_lab)
        better = trial_cost < cost
        weights[better], cost[better] = trial[better], trial_cost[better]
        step = np.where(better, step * 1.5, step * 0.5)
    return weights


def solve_lut(grid_size: int = DEFAULT_GRID) -> np.ndarray:
    """Solve the analytic table: (N, N, N, 6) float32, clear column 0, axes r, g, b."""
    axis = np.linspace(0.0, 1.0, grid_size)
    nodes = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    opaque = solve_opaque_fractions(nodes)
    table = np.zeros((len(nodes), 6))
    table[:, :OPAQUE_COUNT] = opaque
    return table.reshape(grid_size, grid_size, grid_size, 6).astype(np.float32)


# --- table files -------------------------------------------------------------------------------

def cache_dir() -> Path:
    """wfab's cache folder: ``$WFAB_CACHE_DIR`` or ``~/.cache/wfab``."""
    return Path(os.environ.get("WFAB_CACHE_DIR", Path.home() / ".cache" / "wfab"))


def lut_to_json(table: np.ndarray, identity: str, path: Path) -> None:
    """Write a table as a ``wfab-color-lut`` JSON file (atomic rename)."""
    record = {"_source": "Generated by wfab.compilers.inkjet.color.solve_lut: CIELAB-nearest "
                         "fractions under the Yule-Nielsen model with the formats.md reference colours; "
                         "regenerate, never edit.",
              "format": LUT_FORMAT, "version": 1, "model_id": identity, "axes": ["r", "g", "b"],
              "materials": list(COLOR_MATERIALS), "grid_size": int(table.shape[0]),
              "fractions": np.round(table.astype(np.float64), 6).tolist()}
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(json.dumps(record, separators=(",", ":")))
    temporary.replace(path)


def _read_table(path: Path) -> tuple[np.ndarray, str]:
    """Raw table and model id from a .json or .npy file; unreadable files raise VolumeReadError."""
    hint = "Give a .json (wfab-color-lut) or .npy file holding an (N, N, N, 6) array."
    try:
        if path.suffix.lower() == ".npy":
            return np.load(path, allow_pickle=False), f"file:{path.name}"
        record = json.loads(path.read_text())
        return np.asarray(record["fractions"], dtype=np.float64), str(record.get("model_id", path.name))
    except FileNotFoundError as error:
        raise VolumeReadError("Colour lookup table file not found.", str(path), hint) from error
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise VolumeReadError(f"Colour lookup table cannot be read ({error}).", str(path), hint) from error


def check_table(table: np.ndarray, where: str) -> np.ndarray:
    """Validate an (N, N, N, 6) table of fractions; returns it as float32 rows summing to 1."""
    table = np.asarray(table, dtype=np.float64)
    shape_ok = table.ndim == 4 and table.shape[3] == 6 and len(set(table.shape[:3])) == 1
    if not shape_ok or table.shape[0] < 2:
        raise DesignError(f"Colour lookup table has shape {table.shape}, expected (N, N, N, 6), N >= 2.",
                          where, "Axes are r, g, b grid nodes; the last axis the six colour materials.")
    if not np.all(np.isfinite(table)) or table.min() < -1e-6 or table.max() > 1 + 1e-6:
        raise DesignError("Colour lookup table holds fractions outside [0, 1] or non-finite values.",
                          where, "Every entry must be a volume fraction between 0 and 1.")
    sums = table.sum(axis=3)
    if np.max(np.abs(sums - 1.0)) > 1e-3:
        worst = np.unravel_index(np.argmax(np.abs(sums - 1.0)), sums.shape)
        raise DesignError(f"Colour lookup table row {tuple(map(int, worst))} sums to "
                          f"{sums[worst]:.4f}, expected 1.", where, "Normalise each node's fractions.")
    table = np.clip(table, 0.0, 1.0)
    return (table / table.sum(axis=3, keepdims=True)).astype(np.float32)


def _analytic_table(grid_size: int) -> np.ndarray:
    """The analytic table: shipped file if current, else the disk cache, else solved and cached."""
    identity = model_id(grid_size)
    if grid_size == DEFAULT_GRID and SHIPPED_LUT.exists():
        table, shipped_id = _read_table(SHIPPED_LUT)
        if shipped_id == identity:
            return check_table(table, str(SHIPPED_LUT))
    cached = cache_dir() / f"color_lut_{identity}.npy"
    if cached.exists():
        return check_table(np.load(cached), str(cached))
    table = solve_lut(grid_size)
    cached.parent.mkdir(parents=True, exist_ok=True)
    temporary = cached.with_name(cached.name + ".tmp.npy")
    np.save(temporary, table)
    temporary.replace(cached)
    return table


# --- the model ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class ColorModel:
    """RGBA -> six colour-material fractions by trilinear lookup in an (N, N, N, 6) table.

    Attributes:
        table: float32 (N, N, N, 6), axes r, g, b, last axis ``COLOR_MATERIALS``.
        identity: cache id (analytic model) or the file it came from.
    """

    table: np.ndarray
    identity: str

    @classmethod
    def analytic(cls, grid_size: int = DEFAULT_GRID) -> ColorModel:
        """The built-in J750 model (Yule-Nielsen appearance, CIELAB-nearest table)."""
        return cls(_analytic_table(grid_size), model_id(grid_size))

    @classmethod
    def from_file(cls, path: str | Path) -> ColorModel:
        """A user table (.json ``wfab-color-lut`` or .npy (N, N, N, 6)) replacing the analytic one."""
        path = Path(path)
        table, identity = _read_table(path)
        return cls(check_table(table, str(path)), identity)

    @property
    def material_names(self) -> tuple[str, ...]:
        """Names of the six output fractions, in order."""
        return COLOR_MATERIALS

    def rgba_to_fractions(self, rgba: np.ndarray) -> np.ndarray:
        """Fractions (..., 6) float64 of straight-alpha sRGB colours (..., 4) (or (..., 3), alpha 1)."""
        return rgba_to_fractions(rgba, self.table)

    def device_table(self, device: str | None = None) -> wp.array:
        """The table as a Warp ``array4d(float32)`` on ``device``, for :func:`lut_fraction`."""
        return wp.array(self.table, dtype=wp.float32, device=device)

    def rgba_to_fractions_device(self, rgba: wp.array, table: wp.array | None = None) -> wp.array:
        """Warp lookup: rgba ``array2d(float32)`` (P, 4) -> fractions ``array2d(float32)`` (P, 6)."""
        if rgba.ndim != 2 or rgba.shape[1] != 4:
            raise DesignError(f"Device colours have shape {rgba.shape}, expected (P, 4).",
                              "ColorModel.rgba_to_fractions_device", "Flatten the colours to rows.")
        table = self.device_table(rgba.device) if table is None else table
        out = wp.empty((rgba.shape[0], 6), dtype=wp.float32, device=rgba.device)
        wp.launch(rgba_to_fractions_kernel, dim=rgba.shape[0], inputs=[table, rgba, out], device=rgba.device)
        return out


def _check_last_axis(values: np.ndarray, sizes: int | tuple[int, ...], where: str) -> np.ndarray:
    """Raise DesignError unless the last axis has one of ``sizes`` entries."""
    sizes = (sizes,) if isinstance(sizes, int) else sizes
    if values.ndim == 0 or values.shape[-1] not in sizes:
        raise DesignError(f"Last axis has {values.shape[-1:] or 'no'} entries, expected {sizes}.", where,
                          "Pass an array of shape (..., channels).")
    return values


def rgba_to_fractions(rgba: np.ndarray, table: np.ndarray | None = None) -> np.ndarray:
    """Numpy reference lookup: straight-alpha sRGB (..., 4) -> fractions (..., 6), trilinear.

    Args:
        rgba: floats 0..1 (clamped); a (..., 3) array means alpha 1.
        table: (N, N, N, 6) table; the analytic J750 table when None.
    """
    rgba = _check_last_axis(np.asarray(rgba, dtype=np.float64), (3, 4), "rgba_to_fractions(rgba)")
    table = ColorModel.analytic().table if table is None else table
    size = table.shape[0]
    position = np.clip(rgba[..., :3], 0.0, 1.0) * (size - 1)
    low = np.minimum(np.floor(position).astype(np.int64), size - 2)
    t = position - low
    result = np.zeros(rgba.shape[:-1] + (6,))
    for corner in np.ndindex(2, 2, 2):
        weight = np.prod([t[..., a] if corner[a] else 1.0 - t[..., a] for a in range(3)], axis=0)
        node = table[low[..., 0] + corner[0], low[..., 1] + corner[1], low[..., 2] + corner[2]]
        result += weight[..., None] * node
    alpha = np.clip(rgba[..., 3], 0.0, 1.0) if rgba.shape[-1] == 4 else np.ones(rgba.shape[:-1])
    result *= alpha[..., None]
    result[..., CLEAR_INDEX] += 1.0 - alpha
    return result


# --- Warp --------------------------------------------------------------------------------------

@wp.func
def lut_fraction(table: wp.array4d(dtype=wp.float32), rgba: wp.vec4, channel: int) -> float:
    """Fraction ``channel`` (0..5) of a straight-alpha sRGB colour; same maths as rgba_to_fractions."""
    size = table.shape[0]
    scale = float(size - 1)
    pr = wp.clamp(rgba[0], 0.0, 1.0) * scale
    pg = wp.clamp(rgba[1], 0.0, 1.0) * scale
    pb = wp.clamp(rgba[2], 0.0, 1.0) * scale
    ir = wp.min(int(wp.floor(pr)), size - 2)
    ig = wp.min(int(wp.floor(pg)), size - 2)
    ib = wp.min(int(wp.floor(pb)), size - 2)
    tr = pr - float(ir)
    tg = pg - float(ig)
    tb = pb - float(ib)
    value = float(0.0)  # noqa: UP018 (Warp: a mutable loop-carried local)
    for corner in range(8):
        dr = corner // 4
        dg = (corner // 2) % 2
        db = corner % 2
        weight = wp.where(dr == 1, tr, 1.0 - tr) * wp.where(dg == 1, tg, 1.0 - tg)
        weight = weight * wp.where(db == 1, tb, 1.0 - tb)
        value += weight * table[ir + dr, ig + dg, ib + db, channel]
    alpha = wp.clamp(rgba[3], 0.0, 1.0)
    value = value * alpha
    if channel == 5:
        value += 1.0 - alpha
    return value


@wp.kernel(enable_backward=False)
def rgba_to_fractions_kernel(table: wp.array4d(dtype=wp.float32), rgba: wp.array2d(dtype=wp.float32),
                             out: wp.array2d(dtype=wp.float32)):
    """One thread per colour row: out[i, m] = lut_fraction(table, rgba[i], m)."""
    i = wp.tid()
    colour_row = wp.vec4(rgba[i, 0], rgba[i, 1], rgba[i, 2], rgba[i, 3])
    for channel in range(6):
        out[i, channel] = lut_fraction(table, colour_row, channel)
