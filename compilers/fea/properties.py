"""Element properties: the design's fields sampled at element centres (requested), and the inkjet allocation's
voxels counted per element and homogenised (realised: what will be printed).

Requested modulus comes from the design's ``modulus`` (authored, or through the resolver's translation chain),
or, where the design states only ``volume_fractions``, from the fractions through the mixture rule; Poisson ratio
and density likewise from ``poisson_ratio`` / ``density``, else the fractions, else the options' defaults.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wfab.compilers.inkjet.slab_kernel import TILE, InkjetKernel
from wfab.compilers.shared.voxel_run import VoxelRun
from wfab.kernels.grid import Grid
from wfab.kernels.sampling import sample_grid
from wfab.translation.calibration.mechanics import homogenise, load_mechanics
from wfab.translation.calibration.modulus_toughness import load_forward_model
from wfab.translation.defined import require_defined

FRACTIONS = "volume_fractions"
PROPERTY_NAMES = ("modulus", "poisson_ratio", "density")


@dataclass
class ElementProperties:
    """Per element (mesh order): modulus MPa, Poisson ratio, density g/cm^3, where each came from, extra fields."""

    modulus: np.ndarray
    poisson_ratio: np.ndarray
    density: np.ndarray
    sources: dict[str, str]
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def fields(self, suffix: str = "") -> dict[str, np.ndarray]:
        return {f"{name}{suffix}": getattr(self, name) for name in PROPERTY_NAMES}


def sample_elements(design, grid: Grid, names: list[str], device: str, workers: int | None, progress=None):
    """The element grid's inside mask [k, j, i], and each named attribute over the inside elements (mesh order)
    with where it is defined."""
    inside, values, defined = [], {n: [] for n in names}, {n: [] for n in names}
    for slab in sample_grid(design, grid, names, device=device, workers=workers, progress=progress):
        mask = slab.sdf < 0.0
        inside.append(mask)
        for name in names:
            values[name].append(slab.values[name][mask])
            defined[name].append(slab.defined[name][mask])
    inside = np.concatenate(inside)
    return inside, {n: np.concatenate(v).astype(np.float64) for n, v in values.items()}, \
        {n: np.concatenate(d) for n, d in defined.items()}


def requested_properties(design, grid: Grid, inside: np.ndarray, values: dict[str, np.ndarray],
                         defined: dict[str, np.ndarray], materials: tuple[str, ...], options,
                         chains: dict[str, str]) -> ElementProperties:
    """Element properties from the sampled attributes, element by element: the property itself where the design
    defines it, else the fractions through the mixture rule, else (Poisson ratio, density) the option default."""
    mechanics, count = load_mechanics(options.mechanics), int(inside.sum())
    have_fractions = defined.get(FRACTIONS, np.zeros(count, bool))
    mixed = _mixed(values, have_fractions, defined.get("modulus", np.zeros(count, bool)), materials, options,
                   mechanics) if FRACTIONS in values else {}
    defaults = {"modulus": np.nan, "poisson_ratio": options.poisson_ratio, "density": options.density}
    result, sources = {}, {}
    for name in PROPERTY_NAMES:
        own = defined.get(name, np.zeros(count, bool))
        from_fractions = ~own & have_fractions
        result[name] = np.where(own, values.get(name, 0.0), np.where(from_fractions, mixed.get(name, 0.0),
                                                                      defaults[name]))
        sources[name] = _source_text(name, own, from_fractions, materials, options, chains)
    missing = ~np.isfinite(result["modulus"])
    if missing.any():
        centres = np.asarray(grid.origin) + (np.argwhere(inside)[:, ::-1] + 0.5) * np.asarray(grid.voxel)
        require_defined(design, "modulus", ~missing, centres, consumer="the fea compiler")
    return ElementProperties(**result, sources=sources)


def _mixed(values, have_fractions, have_modulus, materials, options, mechanics) -> dict[str, np.ndarray]:
    """Mixture properties of the fractions: density and Poisson ratio wherever they are defined, the modulus only
    where the design gives none (so a calibrated rule is never asked outside its range needlessly)."""
    share = np.where(have_fractions[:, None], values[FRACTIONS], 1.0)
    mixed = homogenise(share, materials, "voigt", mechanics)
    wanted = have_fractions & ~have_modulus
    mixed["modulus"] = np.zeros(len(share))
    if wanted.any():
        mixed["modulus"][wanted] = homogenise(share[wanted], materials, options.homogenise, mechanics)["modulus"]
    return mixed


def _source_text(name: str, own: np.ndarray, from_fractions: np.ndarray, materials, options, chains) -> str:
    parts = []
    if own.any():
        parts.append(f"{chains.get(name, f'design attribute {name}')} ({int(own.sum())} elements)")
    if from_fractions.any():
        parts.append(f"volume_fractions({', '.join(materials)}) by the {options.homogenise} mixture rule "
                     f"({int(from_fractions.sum())} elements)")
    rest = int((~own & ~from_fractions).sum())
    if rest:
        parts.append(f"option default {getattr(options, name, '')} ({rest} elements)")
    return "; ".join(parts)


def count_realised(inkjet_plan, cells: tuple[int, int, int], element_shape: tuple[int, int, int], progress,
                   workers: int | None) -> np.ndarray:
    """Voxels of each label (0 empty, m + 1 material m) per element of the element grid: [k, j, i, label]."""
    labels_count = len(inkjet_plan.materials) + 1
    ex, ey, ez = element_shape
    cx, cy, cz = cells
    nz, ny, nx = inkjet_plan.grid_zyx
    layer_elements = (np.arange(ny)[:, None] // cy * ex + np.arange(nx)[None, :] // cx).astype(np.int64)
    counts = np.zeros(ez * ey * ex * labels_count, np.int64)
    run = VoxelRun(inkjet_plan, InkjetKernel(inkjet_plan), progress, TILE)
    for slab in run.slabs(workers or 1):
        for offset, layer in enumerate(slab.labels):
            element = (slab.z0 + offset) // cz * ey * ex + layer_elements
            counts += np.bincount((element * labels_count + layer).ravel(), minlength=counts.size)
    return counts.reshape(ez, ey, ex, labels_count)


def realised_properties(counts: np.ndarray, materials: list[str], options) -> ElementProperties:
    """Homogenised properties of the elements' allocated voxels ``counts`` (E, 1 + M) in mesh order."""
    filled = counts[:, 1:].sum(axis=1)
    share = counts[:, 1:] / np.maximum(filled, 1)[:, None]
    mixed = homogenise(np.where(filled[:, None] > 0, share, 1.0), materials, options.homogenise,
                       load_mechanics(options.mechanics), clamp_liquid=True)
    rule = f"realised allocation ({options.dither}, seed {options.seed}) by the {options.homogenise} mixture rule"
    extra = {"fill_fraction": filled / np.maximum(counts.sum(axis=1), 1)}
    if "liquid" in materials and options.homogenise == "calibrated":  # halftone noise beyond the calibrated band
        liquid_max = load_forward_model().liquid_max
        extra["elements_beyond_liquid_limit"] = int((share[:, materials.index("liquid")] > liquid_max).sum())
    extra.update({f"fraction_{name}_realised": share[:, m] for m, name in enumerate(materials)})
    return ElementProperties(mixed["modulus"], mixed["poisson_ratio"], mixed["density"],
                             dict.fromkeys(PROPERTY_NAMES, rule), extra)
