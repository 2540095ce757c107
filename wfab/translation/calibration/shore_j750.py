"""J750 inkjet: Shore A hardness -> (Agilus30, Vero) volume fractions, and its raw calibration data.

The model is the published inverse fit (a :class:`~wfab.translation.calibration.tables.PolynomialFit`, data in
``data/j750_shore_fit.json``); the five Shore A readings per printed mixture it was fitted to are in
``data/j750_shore_raw.csv``. Soft (Agilus30) and rigid (Vero) are separate outputs, never merged.
A user calibration of the same shape can be passed as ``fit=load_polynomial_fit(path)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wfab.errors import DesignFileError
from wfab.translation.calibration.model_info import ModelInfo, apply_range_policy, parameters_hash
from wfab.translation.calibration.table_files import load_polynomial_fit, polynomial_fit_to_json, read_csv_records
from wfab.translation.calibration.tables import PolynomialFit

DATA_DIR = Path(__file__).parent / "data"
FIT_FILE = DATA_DIR / "j750_shore_fit.json"
RAW_FILE = DATA_DIR / "j750_shore_raw.csv"
MODEL_NAME = "j750_shore"
MODEL_VERSION = 1


@dataclass(frozen=True)
class ShoreMeasurements:
    """Measured Shore A readings per printed mixture.

    Attributes:
        vero_fraction: ``(m,)`` Vero volume fraction of each mixture (Agilus30 = 1 - Vero).
        readings: ``(m, r)`` Shore A readings, one column per specimen.
    """

    vero_fraction: np.ndarray
    readings: np.ndarray


def load_j750_shore_fit(path: str | Path | None = None) -> PolynomialFit:
    """The built-in fit, or a user's fit file of the same shape."""
    return load_polynomial_fit(FIT_FILE if path is None else path)


def load_j750_shore_raw(path: str | Path | None = None) -> ShoreMeasurements:
    """Raw readings CSV (columns ``agilus30_percent, vero_percent, reading_1..n``).

    Raises:
        DesignFileError: Bad file, or a row whose percentages do not add to 100.
    """
    path = Path(RAW_FILE if path is None else path)
    _, header, rows = read_csv_records(path)
    if len(header) < 3:
        raise DesignFileError(
            "raw Shore CSV needs agilus30_percent, vero_percent and >= 1 reading", f"{path}:1"
        )
    for number, values in rows:
        if abs(values[0] + values[1] - 100.0) > 1e-9:
            raise DesignFileError(
                f"percentages {values[0]:g} + {values[1]:g} do not add to 100", f"{path}:{number}"
            )
    data = np.array([values for _, values in rows])
    return ShoreMeasurements(vero_fraction=data[:, 1] / 100.0, readings=data[:, 2:])


def j750_shore_model_info(fit: PolynomialFit | None = None) -> ModelInfo:
    """Identity of the model for ``fit`` (default: the built-in fit)."""
    fit = fit or load_j750_shore_fit()
    return ModelInfo(
        MODEL_NAME,
        MODEL_VERSION,
        parameters_hash(polynomial_fit_to_json(fit)),
        ("shore_hardness",),
        ("shore_A",),
        (fit.input_range,),
        ("agilus30_fraction", "vero_fraction"),
        ("1", "1"),
    )


def j750_shore_to_fractions(
    hardness: np.ndarray,
    policy: str = "error",
    *,
    fit: PolynomialFit | None = None,
    where: str | None = None,
    points: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Float64 reference of the J750 Shore model.

    Args:
        hardness: Requested Shore A hardness, any shape.
        policy: ``"error"`` (raise outside 40.8-91.0 A), ``"clamp"`` or ``"undefined"``.
        fit: Calibration to use (default: the built-in fit).
        where: Caller's label for error messages (node, file:line).
        points: Optional ``(n, 3)`` sample positions in mm, named in error messages.

    Returns:
        ``(agilus30, vero, defined)``; fractions are NaN where undefined.

    Raises:
        OutOfRangeError: ``policy="error"`` and a hardness is outside the calibrated range.
    """
    fit = fit or load_j750_shore_fit()
    low, high = fit.input_range
    clamped, defined = apply_range_policy(
        hardness,
        low,
        high,
        policy,
        quantity="Shore hardness",
        units="A",
        model=j750_shore_model_info(fit).cache_id,
        where=where,
        points=points,
    )
    agilus = np.where(defined, fit.evaluate(np.nan_to_num(clamped, nan=low)), np.nan)
    return agilus, 1.0 - agilus, defined
