"""Lookup-table expression ops (``lookup1d``, ``lookup2d``): Warp lowering and numpy reference.

* ``lookup1d``: ``Node("lookup1d", (interpolation, count), x_breakpoints + y_values, (input,))``, width 1.
  The table's numbers are kernel params; interpolation ``linear`` or ``step``, clamped to the end values
  outside the breakpoints (range policies are applied by the translation node, see ``wfab.translation.model``).
* ``lookup2d``: ``Node("lookup2d", (table_id, width, "vec", (), x_log, y_log, nx, ny), (x_low, x_high, y_low,
  y_high), (x_input, y_input))``. Axis ends are in axis coordinates (log10 of the value for a log axis).
  The ``(nx, ny, width)`` values and the cell-validity mask are kernel input arrays (``add_input``),
  found by ``table_id`` (a content hash) in this module's table store, so a new calibration of the same
  shape reuses the compiled kernel. Defined where the point lies on the table inside a cell whose four
  corners are valid (the edge rule of :meth:`wfab.translation.calibration.tables.Table2D.evaluate`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wfab.design.extensions import register_expression_op
from wfab.design.fields import Field, as_field
from wfab.design.ir import Node
from wfab.errors import DesignError
from wfab.kernels import table_funcs

from .calibration.model_info import parameters_hash
from .calibration.tables import Table1D, Table2D

TABLE_FUNCS = table_funcs  # the @wp.funcs table ops call


@dataclass(frozen=True)
class StoredTable2D:
    """Arrays of a 2-D table as the kernel reads them (float32 values, uint8 cell mask)."""

    values: np.ndarray
    cells: np.ndarray


_TABLES_2D: dict[str, StoredTable2D] = {}


def store_table2d(table: Table2D) -> str:
    """Keep ``table``'s arrays for kernels and return its content id."""
    values = np.ascontiguousarray(np.nan_to_num(table.values), dtype=np.float32)
    cells = np.ascontiguousarray(table.cell_valid(), dtype=np.uint8)
    table_id = parameters_hash({"values": values, "cells": cells})
    _TABLES_2D.setdefault(table_id, StoredTable2D(values, cells))
    return table_id


def stored_table2d(table_id: str, where: str) -> StoredTable2D:
    """The arrays stored under ``table_id``."""
    if table_id not in _TABLES_2D:
        raise DesignError(f"2-D table {table_id} is not loaded in this process", where,
                          "rebuild the translation with its model (wfab.translate(design, model))")
    return _TABLES_2D[table_id]


def lookup1d(table: Table1D, value, column: int = 0) -> Field:
    """Field: column ``column`` of ``table`` interpolated at ``value`` (clamped to the table's ends)."""
    ys = table.y.reshape(table.x.size, -1)[:, column]
    node = Node("lookup1d", (table.interpolation, int(table.x.size)), (*table.x, *ys), (as_field(value).node,),
                site="wfab")
    return Field(node)


def lookup2d(table: Table2D, x_value, y_value) -> Field:
    """Vector field of ``table``'s outputs at ``(x_value, y_value)`` (undefined off the valid cells)."""
    axes = (table.x_axis, table.y_axis)
    ends = [float(axis.coordinate(end)) for axis in axes for end in (axis.start, axis.stop)]
    width = len(table.output_names)
    static = (store_table2d(table), width, "vec", (), int(table.x_axis.spacing == "log10"),
              int(table.y_axis.spacing == "log10"), table.x_axis.count, table.y_axis.count)
    node = Node("lookup2d", static, ends, (as_field(x_value).node, as_field(y_value).node), site="wfab")
    return Field(node)


# -- Warp lowering -------------------------------------------------------------------------------------
def reserve_params(lowering, values) -> int:
    """Append ``values`` to the kernel params without loading them; returns their first index."""
    offset = len(lowering.params)
    lowering.params.extend(float(v) for v in values)
    return offset


def _lower_lookup1d(lowering, node: Node, p: str, d: str, args: tuple):
    (value,), valid = lowering.expression(node.children[0], p, d, args)
    interpolation, count = node.static
    offset = reserve_params(lowering, node.params)
    lowering.add_import(TABLE_FUNCS)
    call = f"table1d_{interpolation}(params, {offset}, {offset + count}, {count}, {value})"
    return [lowering.emit(call)], valid


def _lower_lookup2d(lowering, node: Node, p: str, d: str, args: tuple):
    table_id, width, _, _, x_log, y_log, nx, ny = node.static
    stored = stored_table2d(table_id, node.label())
    (x_value,), x_valid = lowering.expression(node.children[0], p, d, args)
    (y_value,), y_valid = lowering.expression(node.children[1], p, d, args)
    x_low, x_high, y_low, y_high = lowering.load_params(node)
    lowering.add_import(TABLE_FUNCS)
    values = lowering.add_input(f"{table_id}:values", "wp.array3d(dtype=wp.float32)",
                                lambda device: device_array(stored.values, device))
    cells = lowering.add_input(f"{table_id}:cells", "wp.array2d(dtype=wp.uint8)",
                               lambda device: device_array(stored.cells, device))
    u = lowering.emit(f"table_axis_index({x_value}, {x_log}, {x_low}, {x_high}, {nx})")
    v = lowering.emit(f"table_axis_index({y_value}, {y_log}, {y_low}, {y_high}, {ny})")
    i, j = lowering.emit(f"table2d_cell({u}, {nx})", "i"), lowering.emit(f"table2d_cell({v}, {ny})", "i")
    ok = lowering.emit(f"table2d_defined({cells}, {u}, {v}, {i}, {j})", "ok")
    comps = [lowering.emit(f"table2d_blend({values}, {u}, {v}, {i}, {j}, {k})") for k in range(width)]
    valid = " and ".join(flag for flag in (x_valid, y_valid, ok) if flag)
    return comps, valid


def device_array(array: np.ndarray, device: str):
    import warp as wp

    dtype = wp.uint8 if array.dtype == np.uint8 else wp.float32
    return wp.array(array, dtype=dtype, device=device)


# -- numpy reference -----------------------------------------------------------------------------------
def _reference_lookup1d(reference, node: Node, p, d, args):
    (value,), valid = reference.expression(node.children[0], p, d, args)
    interpolation, count = node.static
    xs, ys = np.asarray(node.params[:count]), np.asarray(node.params[count:])
    value = np.asarray(value, dtype=np.float64)
    if interpolation == "linear":
        result = np.interp(value, xs, ys)
    else:
        result = ys[np.clip(np.searchsorted(xs, value, side="right") - 1, 0, count - 1)]
    return [np.where(np.isfinite(value), result, np.nan)], valid


def _reference_lookup2d(reference, node: Node, p, d, args):
    table_id, width, _, _, x_log, y_log, nx, ny = node.static
    stored = stored_table2d(table_id, node.label())
    (x_value,), x_valid = reference.expression(node.children[0], p, d, args)
    (y_value,), y_valid = reference.expression(node.children[1], p, d, args)
    x_low, x_high, y_low, y_high = node.params
    u = axis_index(x_value, x_log, x_low, x_high, nx)
    v = axis_index(y_value, y_log, y_low, y_high, ny)
    u, v = np.broadcast_arrays(u, v)
    i = np.clip(np.floor(np.nan_to_num(u, nan=0.0, posinf=nx, neginf=0.0)), 0, nx - 2).astype(np.int64)
    j = np.clip(np.floor(np.nan_to_num(v, nan=0.0, posinf=ny, neginf=0.0)), 0, ny - 2).astype(np.int64)
    on_table = (u >= 0) & (u <= nx - 1) & (v >= 0) & (v <= ny - 1)
    defined = on_table & stored.cells[i, j].astype(bool)
    fu, fv = np.clip(u - i, 0.0, 1.0), np.clip(v - j, 0.0, 1.0)
    table = stored.values.astype(np.float64)
    comps = []
    for k in range(width):
        low = (1 - fu) * table[i, j, k] + fu * table[i + 1, j, k]
        high = (1 - fu) * table[i, j + 1, k] + fu * table[i + 1, j + 1, k]
        comps.append((1 - fv) * low + fv * high)
    return comps, x_valid & y_valid & defined


def axis_index(value, log_axis: int, low: float, high: float, count: int) -> np.ndarray:
    value = np.asarray(value, dtype=np.float64)
    if log_axis:
        with np.errstate(divide="ignore", invalid="ignore"):
            value = np.where(value > 0, np.log10(np.where(value > 0, value, 1.0)), -1.0e30)
    return (value - low) / (high - low) * (count - 1)


register_expression_op("lookup1d", _lower_lookup1d, _reference_lookup1d)
register_expression_op("lookup2d", _lower_lookup2d, _reference_lookup2d)
