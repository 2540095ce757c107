"""Calibrated translation-model data (as tables, fits and closed forms) and float64 numpy references.

Each model is DATA in one of the shapes of :mod:`wfab.translation.calibration.tables`, loaded from a file in
``wfab/calibration/data/`` (or a user's file of the same shape), plus a reference function that is
the oracle for generated Warp code, and a :class:`~wfab.translation.calibration.model_info.ModelInfo` giving its
cache id, units and input range.
"""

from wfab.translation.calibration.foaming import lwpla_density_to_process, tpu_density_to_process, tpu_shore_to_process
from wfab.translation.calibration.model_info import ModelInfo, apply_range_policy, parameters_hash
from wfab.translation.calibration.modulus_toughness import (
    build_modulus_toughness_table,
    forward_modulus_toughness,
    load_modulus_toughness_table,
    modulus_toughness_to_fractions,
    nearest_reachable,
    solve_fractions,
)
from wfab.translation.calibration.radiodensity import (
    hu_to_modulus_toughness,
    hu_to_radiomatrix_fractions,
    hu_to_rgba,
    load_transfer_function,
    window_level_transfer_function,
)
from wfab.translation.calibration.shore_j750 import j750_shore_to_fractions, load_j750_shore_fit, load_j750_shore_raw
from wfab.translation.calibration.table_files import (
    load_polynomial_fit,
    load_table1d,
    load_table2d,
    save_table1d,
    save_table2d,
)
from wfab.translation.calibration.tables import AxisSpec, PolynomialFit, PolynomialSurface, Table1D, Table2D

__all__ = [
    "AxisSpec",
    "ModelInfo",
    "PolynomialFit",
    "PolynomialSurface",
    "Table1D",
    "Table2D",
    "apply_range_policy",
    "build_modulus_toughness_table",
    "forward_modulus_toughness",
    "hu_to_modulus_toughness",
    "hu_to_radiomatrix_fractions",
    "hu_to_rgba",
    "j750_shore_to_fractions",
    "load_j750_shore_fit",
    "load_j750_shore_raw",
    "load_modulus_toughness_table",
    "load_polynomial_fit",
    "load_table1d",
    "load_table2d",
    "load_transfer_function",
    "lwpla_density_to_process",
    "modulus_toughness_to_fractions",
    "nearest_reachable",
    "parameters_hash",
    "save_table1d",
    "save_table2d",
    "solve_fractions",
    "tpu_density_to_process",
    "tpu_shore_to_process",
    "window_level_transfer_function",
]
