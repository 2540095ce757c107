"""Radiodensity (HU) models: transfer functions to RGBA, HU -> mechanics, HU -> RadioMatrix/TissueMatrix.

- RGBA: control-point :class:`~wfab.translation.calibration.tables.Table1D` presets ``bone`` (W1800 L400),
  ``soft_tissue`` (W400 L40) and ``lung`` (W1500 L-600) in ``data/hu_rgba_*.json``; users pass their
  own JSON of the same shape, or build one with :func:`window_level_transfer_function`.
- Mechanics (``data/hu_mechanics.json``): HU -> apparent density by a linear CT calibration, then
  Morgan et al. 2003 ``E = a rho^b`` and toughness ``0.5 E eps_y^2`` (elastic energy to yield).
- RadioMatrix / TissueMatrix (``data/radiomatrix_hu_anchors.csv``): per-kV anchors, percent =
  ``(HU - intercept) / slope``. Above the RadioMatrix intercept the mix is RadioMatrix + base, below
  the TissueMatrix intercept TissueMatrix + base, in between (the two anchors' 0 % points, a few HU
  apart) pure base. ``base`` is the resin the percentages are of.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from wfab.errors import DesignError, DesignFileError
from wfab.translation.calibration.model_info import ModelInfo, apply_range_policy, parameters_hash
from wfab.translation.calibration.table_files import load_table1d, read_csv_records, table1d_to_json
from wfab.translation.calibration.tables import Table1D

DATA_DIR = Path(__file__).parent / "data"
RGBA_PRESETS = ("bone", "soft_tissue", "lung")
MECHANICS_FILE = DATA_DIR / "hu_mechanics.json"
ANCHORS_FILE = DATA_DIR / "radiomatrix_hu_anchors.csv"
MODEL_VERSION = 1
CT_RANGE = (-1024.0, 3071.0)


@cache
def load_transfer_function(preset_or_path: str) -> Table1D:
    """A built-in preset by name (``RGBA_PRESETS``) or a user's ``wfab.table1d`` JSON/CSV path."""
    if preset_or_path in RGBA_PRESETS:
        return load_table1d(DATA_DIR / f"hu_rgba_{preset_or_path}.json")
    table = load_table1d(preset_or_path)
    if table.y_names != ("red", "green", "blue", "alpha"):
        raise DesignFileError(
            f"transfer function outputs must be red, green, blue, alpha, got {table.y_names}",
            str(preset_or_path),
        )
    return table


def window_level_transfer_function(
    window: float,
    level: float,
    low_rgb: tuple[float, float, float],
    high_rgb: tuple[float, float, float],
    name: str = "hu_rgba_custom",
) -> Table1D:
    """Transfer function ramping colour and alpha (0 -> 1) across ``[level -+ window / 2]``.

    Args:
        window: Window width in HU (> 0).
        level: Window centre in HU.
        low_rgb: Linear RGB at the bottom of the window.
        high_rgb: Linear RGB at the top.
        name: Table name.
    """
    if not window > 0:
        raise DesignError(f"window must be > 0 HU, got {window}", name)
    low, high = level - window / 2.0, level + window / 2.0
    x = [low, high]
    y = [[*low_rgb, 0.0], [*high_rgb, 1.0]]
    if low > CT_RANGE[0]:
        x.insert(0, CT_RANGE[0])
        y.insert(0, y[0])
    if high < CT_RANGE[1]:
        x.append(CT_RANGE[1])
        y.append(y[-1])
    return Table1D(
        name,
        np.array(x),
        np.array(y),
        "HU",
        "1",
        provenance={"window": window, "level": level},
        x_name="radiodensity",
        y_names=("red", "green", "blue", "alpha"),
    )


def hu_to_rgba(hu: np.ndarray, transfer: str | Table1D = "soft_tissue") -> np.ndarray:
    """Float64 reference: HU -> RGBA ``(..., 4)`` (clamped outside the table)."""
    table = transfer if isinstance(transfer, Table1D) else load_transfer_function(transfer)
    return table.evaluate(np.clip(np.asarray(hu, dtype=np.float64), *table.x_range))


def transfer_model_info(transfer: str | Table1D) -> ModelInfo:
    """Identity of an RGBA transfer-function model."""
    table = transfer if isinstance(transfer, Table1D) else load_transfer_function(transfer)
    return ModelInfo(
        table.name,
        MODEL_VERSION,
        parameters_hash(table1d_to_json(table)),
        ("radiodensity",),
        ("HU",),
        (table.x_range,),
        table.y_names,
        ("1",) * 4,
    )


@dataclass(frozen=True)
class HuMechanics:
    """HU -> apparent density -> (modulus, toughness) parameters.

    Attributes:
        slope: CT calibration slope, g/cm3 per HU.
        intercept: CT calibration intercept, g/cm3.
        coefficient: Modulus power-law coefficient, MPa.
        exponent: Modulus power-law exponent.
        density_range: ``(low, high)`` apparent density (g/cm3) the power law was fitted over.
        yield_strain: Strain at yield (dimensionless) for the toughness relation.
        document: The whole parameter file (sources), hashed into the cache id.
    """

    slope: float
    intercept: float
    coefficient: float
    exponent: float
    density_range: tuple[float, float]
    yield_strain: float
    document: dict

    @property
    def hu_range(self) -> tuple[float, float]:
        """HU whose apparent density lies in ``density_range``."""
        ends = sorted(round((density - self.intercept) / self.slope, 9) for density in self.density_range)
        return ends[0], ends[1]


def load_hu_mechanics(path: str | Path | None = None) -> HuMechanics:
    """Load the HU mechanics parameter JSON (built-in by default).

    Raises:
        DesignFileError: Naming the file and the bad key.
    """
    path = Path(MECHANICS_FILE if path is None else path)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
        ct, modulus, toughness = document["ct_calibration"], document["modulus"], document["toughness"]
        result = HuMechanics(
            float(ct["slope"]),
            float(ct["intercept"]),
            float(modulus["coefficient"]),
            float(modulus["exponent"]),
            tuple(map(float, modulus["density_range"])),
            float(toughness["yield_strain"]),
            document,
        )
    except json.JSONDecodeError as error:
        raise DesignFileError(f"invalid JSON: {error.msg}", f"{path}:{error.lineno}") from error
    except (OSError, KeyError, TypeError, ValueError) as error:
        raise DesignFileError(
            f"bad HU mechanics file: {error!r}",
            str(path),
            "needs ct_calibration.slope/intercept, modulus.coefficient/exponent/density_range, "
            "toughness.yield_strain",
        ) from error
    if result.slope == 0 or not result.density_range[1] > result.density_range[0] > 0:
        raise DesignFileError("CT slope must be non-zero and density_range 0 < low < high", str(path))
    return result


def hu_mechanics_model_info(parameters: HuMechanics | None = None) -> ModelInfo:
    """Identity of the HU -> modulus + toughness model."""
    parameters = parameters or load_hu_mechanics()
    return ModelInfo(
        "hu_to_modulus_toughness",
        MODEL_VERSION,
        parameters_hash(parameters.document),
        ("radiodensity",),
        ("HU",),
        (parameters.hu_range,),
        ("modulus", "toughness"),
        ("MPa", "MJ/m3"),
    )


def hu_to_modulus_toughness(
    hu: np.ndarray,
    policy: str = "error",
    *,
    parameters: HuMechanics | None = None,
    where: str | None = None,
    points: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Float64 reference: HU -> ``(modulus MPa, toughness MJ/m3, defined)``.

    Raises:
        OutOfRangeError: ``policy="error"`` and the density of a sample is outside the fitted range.
    """
    parameters = parameters or load_hu_mechanics()
    low, high = parameters.hu_range
    clamped, defined = apply_range_policy(
        hu,
        low,
        high,
        policy,
        quantity="radiodensity",
        units="HU",
        model=hu_mechanics_model_info(parameters).cache_id,
        where=where,
        points=points,
    )
    density = parameters.intercept + parameters.slope * np.nan_to_num(clamped, nan=low)
    modulus = parameters.coefficient * density**parameters.exponent
    toughness = 0.5 * modulus * parameters.yield_strain**2
    return np.where(defined, modulus, np.nan), np.where(defined, toughness, np.nan), defined


@dataclass(frozen=True)
class HuAnchors:
    """Per-kV ``HU = intercept + slope * percent`` anchors of RadioMatrix and TissueMatrix."""

    kv: float
    radiomatrix_slope: float
    radiomatrix_intercept: float
    tissuematrix_slope: float
    tissuematrix_intercept: float

    @property
    def hu_range(self) -> tuple[float, float]:
        """HU from 100 % TissueMatrix to 100 % RadioMatrix."""
        ends = (
            self.tissuematrix_intercept + 100 * self.tissuematrix_slope,
            self.radiomatrix_intercept + 100 * self.radiomatrix_slope,
        )
        return min(ends), max(ends)


@cache
def load_hu_anchors(path: str | None = None) -> dict[float, HuAnchors]:
    """Anchors by kV from the CSV (``kv, radiomatrix_slope, radiomatrix_intercept, tissuematrix_slope,
    tissuematrix_intercept``)."""
    path = Path(ANCHORS_FILE if path is None else path)
    _, header, rows = read_csv_records(path)
    if len(header) != 5:
        raise DesignFileError(f"anchor CSV needs 5 columns, header has {len(header)}", f"{path}:1")
    anchors = {}
    for number, values in rows:
        if values[1] <= 0 or values[3] >= 0:
            raise DesignFileError(
                "RadioMatrix slope must be > 0 and TissueMatrix slope < 0", f"{path}:{number}"
            )
        anchors[values[0]] = HuAnchors(*values)
    return anchors


def hu_to_radiomatrix_fractions(
    hu: np.ndarray,
    kv: float = 120.0,
    policy: str = "error",
    *,
    anchors: dict[float, HuAnchors] | None = None,
    where: str | None = None,
    points: np.ndarray | None = None,
) -> tuple[np.ndarray, ...]:
    """Float64 reference: HU at tube voltage ``kv`` -> volume fractions of the printed mix.

    Returns:
        ``(radiomatrix, tissuematrix, base, defined)`` fractions in 0-1 (NaN where undefined).

    Raises:
        DesignError: ``kv`` is not one of the calibrated tube voltages.
        OutOfRangeError: ``policy="error"`` and a HU lies outside 100 % TissueMatrix..100 % RadioMatrix.
    """
    table = anchors or load_hu_anchors()
    if kv not in table:
        raise DesignError(
            f"no RadioMatrix/TissueMatrix anchors at {kv:g} kV",
            where or "radiomatrix_hu",
            f"use one of {', '.join(f'{value:g}' for value in sorted(table))} kV",
        )
    anchor = table[kv]
    info = ModelInfo(
        "radiomatrix_hu",
        MODEL_VERSION,
        parameters_hash(vars(anchor)),
        ("radiodensity",),
        ("HU",),
        (anchor.hu_range,),
        ("radiomatrix", "tissuematrix", "base"),
        ("1", "1", "1"),
    )
    clamped, defined = apply_range_policy(
        hu,
        *anchor.hu_range,
        policy,
        quantity="radiodensity",
        units="HU",
        model=f"{info.cache_id} at {kv:g} kV",
        where=where,
        points=points,
    )
    clamped = np.nan_to_num(clamped, nan=anchor.radiomatrix_intercept)
    radio = np.clip((clamped - anchor.radiomatrix_intercept) / anchor.radiomatrix_slope / 100.0, 0.0, 1.0)
    tissue = np.clip((clamped - anchor.tissuematrix_intercept) / anchor.tissuematrix_slope / 100.0, 0.0, 1.0)
    outputs = [np.where(defined, value, np.nan) for value in (radio, tissue, 1.0 - radio - tissue)]
    return (*outputs, defined)
