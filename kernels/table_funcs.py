"""Warp helpers for calibrated lookup tables, called from generated kernels (see ``wfab.translation.table_ops``).

1-D tables live in the kernel's ``params`` array (breakpoints at ``x_at``, values at ``y_at``, ``count`` of
each), so editing a calibration changes numbers, never code. 2-D tables are kernel input arrays:
``values[i, j, k]`` (axis 0 = x, axis 1 = y, axis 2 = outputs; invalid nodes stored as 0) and
``cells[i, j]`` (uint8, 1 where all four corners of cell ``(i, j)`` are valid).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def table1d_segment(params: wp.array(dtype=wp.float32), x_at: int, count: int, x: float) -> int:
    """Largest ``i`` in ``[0, count - 2]`` with ``x_i <= x`` (binary search, ``wp.lower_bound``)."""
    first = wp.lower_bound(params, x_at, x_at + count, x) - x_at  # first i with x_i >= x
    if first < count and params[x_at + first] == x:
        return wp.min(first, count - 2)
    return wp.clamp(first - 1, 0, count - 2)


@wp.func
def table1d_linear(params: wp.array(dtype=wp.float32), x_at: int, y_at: int, count: int, x: float) -> float:
    """Piecewise-linear interpolation, clamped to the end values outside the breakpoints."""
    if not wp.isfinite(x):
        return x
    if x <= params[x_at]:
        return params[y_at]
    if x >= params[x_at + count - 1]:
        return params[y_at + count - 1]
    i = table1d_segment(params, x_at, count, x)
    x0 = params[x_at + i]
    t = (x - x0) / (params[x_at + i + 1] - x0)
    y0 = params[y_at + i]
    return y0 + t * (params[y_at + i + 1] - y0)


@wp.func
def table1d_step(params: wp.array(dtype=wp.float32), x_at: int, y_at: int, count: int, x: float) -> float:
    """Step interpolation: ``y_i`` on ``[x_i, x_{i+1})``, the end values outside."""
    if not wp.isfinite(x):
        return x
    if x < params[x_at + 1]:
        return params[y_at]
    if x >= params[x_at + count - 1]:
        return params[y_at + count - 1]
    return params[y_at + table1d_segment(params, x_at, count, x)]


@wp.func
def table_axis_index(value: float, log_axis: int, low: float, high: float, count: int) -> float:
    """Fractional node index of ``value`` on a regular axis (``low``/``high`` in axis coordinates)."""
    coordinate = value
    if log_axis != 0:
        if value > 0.0:
            coordinate = wp.log10(value)
        else:
            coordinate = -1.0e30
    return (coordinate - low) / (high - low) * float(count - 1)


@wp.func
def table2d_cell(index: float, count: int) -> int:
    """The cell of a fractional index: ``clamp(floor(index), 0, count - 2)`` (0 for NaN)."""
    if not wp.isfinite(index):
        if index > 0.0:
            return count - 2
        return 0
    return int(wp.clamp(wp.floor(index), 0.0, float(count - 2)))


@wp.func
def table2d_defined(cells: wp.array2d(dtype=wp.uint8), u: float, v: float, i: int, j: int) -> bool:
    """On the table and inside a cell whose four corners are valid."""
    nx = cells.shape[0] + 1
    ny = cells.shape[1] + 1
    on_table = u >= 0.0 and u <= float(nx - 1) and v >= 0.0 and v <= float(ny - 1)
    return on_table and cells[i, j] != wp.uint8(0)


@wp.func
def table2d_blend(values: wp.array3d(dtype=wp.float32), u: float, v: float, i: int, j: int, k: int) -> float:
    """Bilinear blend of output ``k`` in cell ``(i, j)`` at fractional indices ``(u, v)``."""
    fu = wp.clamp(u - float(i), 0.0, 1.0)
    fv = wp.clamp(v - float(j), 0.0, 1.0)
    low = (1.0 - fu) * values[i, j, k] + fu * values[i + 1, j, k]
    high = (1.0 - fu) * values[i, j + 1, k] + fu * values[i + 1, j + 1, k]
    return (1.0 - fv) * low + fv * high
