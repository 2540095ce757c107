"""Foaming filaments (material extrusion): target property -> nozzle temperature -> flow multiplier.

Two chained piecewise-linear :class:`~wfab.translation.calibration.tables.Table1D` models per material, data in
``data/``: foaming TPU (Shore A -> temperature, or density -> temperature; temperature -> flow) and
foaming LW-PLA (density -> temperature -> flow). Each table clamps outside its calibrated range by
default, as the calibration states; pass ``policy="error"`` or ``"undefined"`` to be strict. The
flow multiplier compensates the foaming expansion at that temperature.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np

from wfab.translation.calibration.model_info import ModelInfo, apply_range_policy, parameters_hash
from wfab.translation.calibration.table_files import load_table1d, table1d_to_json
from wfab.translation.calibration.tables import Table1D

DATA_DIR = Path(__file__).parent / "data"
BUILTIN_TABLES = (
    "tpu_shore_to_temperature",
    "tpu_density_to_temperature",
    "tpu_temperature_to_flow",
    "lwpla_density_to_temperature",
    "lwpla_temperature_to_flow",
)
MODEL_VERSION = 1
FLOW_TABLE = {"tpu": "tpu_temperature_to_flow", "lwpla": "lwpla_temperature_to_flow"}


@cache
def load_foaming_table(name: str) -> Table1D:
    """One of :data:`BUILTIN_TABLES` (cached; tables are immutable)."""
    return load_table1d(DATA_DIR / f"{name}.csv")


def evaluate_table(
    table: Table1D,
    values: np.ndarray,
    policy: str | None = None,
    *,
    where: str | None = None,
    points: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Evaluate a table under a range policy (default: the table's own ``out_of_range``).

    Returns:
        ``(outputs, defined)``; outputs are NaN where undefined.
    """
    low, high = table.x_range
    clamped, defined = apply_range_policy(
        values,
        low,
        high,
        policy or table.out_of_range,
        quantity=table.x_name,
        units=table.x_units,
        model=table_model_info(table).cache_id,
        where=where,
        points=points,
    )
    result = table.evaluate(np.nan_to_num(clamped, nan=low))
    return np.where(defined if result.ndim == defined.ndim else defined[..., None], result, np.nan), defined


def table_model_info(table: Table1D) -> ModelInfo:
    """Identity of a single-table model (name = table name)."""
    return ModelInfo(
        table.name,
        MODEL_VERSION,
        parameters_hash(table1d_to_json(table)),
        (table.x_name,),
        (table.x_units,),
        (table.x_range,),
        table.y_names,
        (table.y_units,) * len(table.y_names),
    )


def foaming_process(
    values: np.ndarray,
    first: Table1D,
    flow: Table1D,
    policy: str | None = None,
    *,
    where: str | None = None,
    points: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Chain ``first`` (property -> temperature) and ``flow`` (temperature -> flow multiplier).

    Returns:
        ``(temperature degC, flow multiplier, defined)``.
    """
    temperature, defined = evaluate_table(first, values, policy, where=where, points=points)
    flow_values, flow_defined = evaluate_table(
        flow, np.nan_to_num(temperature, nan=flow.x_range[0]), policy, where=where, points=points
    )
    defined = defined & flow_defined
    return np.where(defined, temperature, np.nan), np.where(defined, flow_values, np.nan), defined


def tpu_shore_to_process(
    hardness: np.ndarray, policy: str | None = None, **location
) -> tuple[np.ndarray, ...]:
    """Foaming TPU: Shore A -> (nozzle temperature degC, flow multiplier, defined)."""
    return foaming_process(
        hardness,
        load_foaming_table("tpu_shore_to_temperature"),
        load_foaming_table(FLOW_TABLE["tpu"]),
        policy,
        **location,
    )


def tpu_density_to_process(
    density: np.ndarray, policy: str | None = None, **location
) -> tuple[np.ndarray, ...]:
    """Foaming TPU: density g/cm3 -> (nozzle temperature degC, flow multiplier, defined)."""
    return foaming_process(
        density,
        load_foaming_table("tpu_density_to_temperature"),
        load_foaming_table(FLOW_TABLE["tpu"]),
        policy,
        **location,
    )


def lwpla_density_to_process(
    density: np.ndarray, policy: str | None = None, **location
) -> tuple[np.ndarray, ...]:
    """Foaming LW-PLA: density g/cm3 -> (nozzle temperature degC, flow multiplier, defined)."""
    return foaming_process(
        density,
        load_foaming_table("lwpla_density_to_temperature"),
        load_foaming_table(FLOW_TABLE["lwpla"]),
        policy,
        **location,
    )
