"""The shapes every calibrated model is expressed in, with float64 numpy reference evaluators.

A translation model is DATA in one of these shapes, so a Warp emitter can generate code for it and
a user can supply their own calibration file of the same shape:

- :class:`Table1D`: piecewise-linear or step table ``x -> y`` (``y`` may have several outputs).
- :class:`Table2D`: regular 2-D table on a linear or log10 axis pair, ``values[i, j, k]`` with a
  validity mask; bilinear, defined only where all four corners of the cell are valid.
- :class:`PolynomialFit`: bridged 1-D polynomial on a normalised input (the J750 Shore fit).
- :class:`PolynomialSurface`: polynomial in two inputs, optionally giving ``log10`` of the output.

Axis convention of :class:`Table2D`: axis 0 (``i``) is ``x_axis``, axis 1 (``j``) is ``y_axis``,
axis 2 (``k``) the outputs. Reading and writing these shapes is in :mod:`.table_files`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wfab.errors import DesignError

INTERPOLATIONS = ("linear", "step")
SPACINGS = ("linear", "log10")


def _as_increasing(values: np.ndarray, what: str, where: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1 or array.size < 2:
        raise DesignError(f"{what} needs at least 2 points in a 1-D list, got shape {array.shape}", where)
    if not np.all(np.isfinite(array)) or not np.all(np.diff(array) > 0):
        raise DesignError(
            f"{what} must be finite and strictly increasing",
            where,
            "sort the rows by their first column and remove duplicates",
        )
    return array


@dataclass(frozen=True)
class Table1D:
    """Piecewise table ``x -> y``.

    Attributes:
        name: Table name (also its file stem for built-ins).
        x: ``(n,)`` strictly increasing breakpoints.
        y: ``(n,)`` or ``(n, k)`` values at the breakpoints.
        x_units: Units of ``x``.
        y_units: Units of ``y`` (all outputs share them).
        interpolation: ``"linear"`` or ``"step"`` (``y[i]`` holds on ``[x[i], x[i+1])``).
        provenance: ``source``, ``range`` and free notes, kept with the data.
        x_name: Input attribute name.
        y_names: Output names, one per column of ``y``.
        out_of_range: Default policy for inputs outside ``[x[0], x[-1]]``.
    """

    name: str
    x: np.ndarray
    y: np.ndarray
    x_units: str
    y_units: str
    interpolation: str = "linear"
    provenance: dict = field(default_factory=dict, compare=False)
    x_name: str = "x"
    y_names: tuple[str, ...] = ("y",)
    out_of_range: str = "clamp"

    def __post_init__(self) -> None:
        x = _as_increasing(self.x, "table x", self.name)
        y = np.asarray(self.y, dtype=np.float64)
        if y.shape[:1] != x.shape or y.ndim not in (1, 2) or not np.all(np.isfinite(y)):
            raise DesignError(f"table y must be finite with {x.size} rows, got shape {y.shape}", self.name)
        outputs = 1 if y.ndim == 1 else y.shape[1]
        if len(self.y_names) != outputs:
            raise DesignError(f"{outputs} output columns but {len(self.y_names)} names", self.name)
        if self.interpolation not in INTERPOLATIONS:
            raise DesignError(
                f"unknown interpolation {self.interpolation!r}",
                self.name,
                f"use one of {', '.join(INTERPOLATIONS)}",
            )
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "y_names", tuple(self.y_names))

    @property
    def x_range(self) -> tuple[float, float]:
        """The calibrated input range ``(x[0], x[-1])``."""
        return float(self.x[0]), float(self.x[-1])

    def evaluate(self, values: np.ndarray) -> np.ndarray:
        """Float64 reference: interpolate at ``values`` (clamped to the end points).

        Args:
            values: Inputs of any shape; range policy is the caller's (see ``apply_range_policy``).

        Returns:
            Array of shape ``values.shape`` (one output) or ``values.shape + (k,)``.
        """
        inputs = np.asarray(values, dtype=np.float64)
        columns = self.y.reshape(self.x.size, -1)
        if self.interpolation == "step":
            index = np.clip(np.searchsorted(self.x, inputs, side="right") - 1, 0, self.x.size - 1)
            result = columns[index]
        else:
            result = np.stack([np.interp(inputs, self.x, column) for column in columns.T], axis=-1)
        return result[..., 0] if self.y.ndim == 1 else result


@dataclass(frozen=True)
class AxisSpec:
    """A regular table axis.

    Attributes:
        name: Input attribute name.
        units: Units of the input (the axis is in these units even when log-spaced).
        start: First node value.
        stop: Last node value.
        count: Number of nodes (>= 2).
        spacing: ``"linear"`` (nodes equally spaced in the value) or ``"log10"`` (equally spaced in
            ``log10(value)``; interpolation is then linear in ``log10(value)``).
    """

    name: str
    units: str
    start: float
    stop: float
    count: int
    spacing: str = "linear"

    def __post_init__(self) -> None:
        if self.spacing not in SPACINGS or self.count < 2 or not self.stop > self.start:
            raise DesignError(
                f"bad axis {self.name}: need spacing in {SPACINGS}, count >= 2, stop > start", self.name
            )
        if self.spacing == "log10" and self.start <= 0:
            raise DesignError(f"log10 axis {self.name} must start above 0, got {self.start}", self.name)

    def coordinate(self, values: np.ndarray) -> np.ndarray:
        """Map values to the coordinate the axis is uniform in (value or log10 value)."""
        array = np.asarray(values, dtype=np.float64)
        if self.spacing == "linear":
            return array
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(array > 0, np.log10(np.where(array > 0, array, 1.0)), -np.inf)

    def fractional_index(self, values: np.ndarray) -> np.ndarray:
        """Continuous node index of ``values`` (0 at ``start``, ``count - 1`` at ``stop``)."""
        low, high = self.coordinate(self.start), self.coordinate(self.stop)
        return (self.coordinate(values) - low) / (high - low) * (self.count - 1)

    def nodes(self) -> np.ndarray:
        """The ``count`` node values."""
        if self.spacing == "linear":
            return np.linspace(self.start, self.stop, self.count)
        return np.logspace(np.log10(self.start), np.log10(self.stop), self.count)


@dataclass(frozen=True)
class Table2D:
    """Regular 2-D table with a validity mask.

    Attributes:
        name: Table name.
        x_axis: Axis of index ``i``.
        y_axis: Axis of index ``j``.
        values: ``(nx, ny, k)`` outputs at the nodes (NaN where invalid).
        valid: ``(nx, ny)`` bool, True where the node holds a solution.
        output_names: ``k`` names.
        output_units: Units of the outputs.
        provenance: ``source``, ``range``, notes.
    """

    name: str
    x_axis: AxisSpec
    y_axis: AxisSpec
    values: np.ndarray
    valid: np.ndarray
    output_names: tuple[str, ...]
    output_units: str
    provenance: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        values = np.asarray(self.values, dtype=np.float64)
        valid = np.asarray(self.valid, dtype=bool)
        shape = (self.x_axis.count, self.y_axis.count)
        if values.shape != shape + (len(self.output_names),) or valid.shape != shape:
            raise DesignError(
                f"table values {values.shape} / mask {valid.shape} do not match axes {shape} "
                f"and {len(self.output_names)} outputs",
                self.name,
            )
        if not np.all(np.isfinite(values[valid])):
            raise DesignError("valid table cells must hold finite values", self.name)
        values = np.where(valid[..., None], values, np.nan)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "valid", valid)
        object.__setattr__(self, "output_names", tuple(self.output_names))

    def cell_valid(self) -> np.ndarray:
        """``(nx - 1, ny - 1)`` bool: True where all four corners of cell ``(i, j)`` are valid."""
        valid = self.valid
        return valid[:-1, :-1] & valid[1:, :-1] & valid[:-1, 1:] & valid[1:, 1:]

    def evaluate(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Float64 reference: bilinear interpolation with the edge rule.

        The cell of a point is ``i = clamp(floor(u), 0, nx - 2)`` (``u`` its fractional index, same
        for ``j``). The point is defined when it lies on the table (``0 <= u <= nx - 1``, same for
        ``v``) AND all four corners of its cell are valid: an invalid corner is never blended in
        (not even with weight 0), so the defined region is the union of fully valid cells. Weights
        are linear in the axis coordinate (log10 for a log axis).

        Args:
            x: Values on ``x_axis`` (any shape).
            y: Values on ``y_axis`` (broadcast with ``x``).

        Returns:
            ``(outputs, defined)``: outputs ``shape + (k,)`` (NaN where undefined), defined ``shape``.
        """
        u, v = np.broadcast_arrays(self.x_axis.fractional_index(x), self.y_axis.fractional_index(y))
        nx, ny = self.valid.shape
        on_table = (u >= 0) & (u <= nx - 1) & (v >= 0) & (v <= ny - 1)
        i = np.clip(np.floor(np.nan_to_num(u, nan=0.0, posinf=nx, neginf=0.0)), 0, nx - 2).astype(np.int64)
        j = np.clip(np.floor(np.nan_to_num(v, nan=0.0, posinf=ny, neginf=0.0)), 0, ny - 2).astype(np.int64)
        defined = on_table & self.cell_valid()[i, j]
        fu = np.clip(u - i, 0.0, 1.0)[..., None]
        fv = np.clip(v - j, 0.0, 1.0)[..., None]
        table = np.nan_to_num(self.values)
        blended = (
            (1 - fu) * (1 - fv) * table[i, j]
            + fu * (1 - fv) * table[i + 1, j]
            + (1 - fu) * fv * table[i, j + 1]
            + fu * fv * table[i + 1, j + 1]
        )
        return np.where(defined[..., None], blended, np.nan), defined


@dataclass(frozen=True)
class PolynomialFit:
    """Bridged polynomial on a normalised, clamped input (closed form).

    ``t = (clamp(x, low, high) - low) / (high - low)``;
    ``y = clamp(base[0] + base[1] t + t (1 - t) sum_i c[i] t^i, out_low, out_high)``.

    Attributes:
        name: Fit name.
        input_name: Input attribute, e.g. ``"shore_hardness"``.
        input_units: Units of the input.
        input_range: ``(low, high)`` calibrated input range.
        base: ``(b0, b1)`` straight line the bridge term is added to.
        coefficients: ``c[0..m]`` of the bridge polynomial, lowest power first.
        output_name: Output attribute.
        output_units: Units of the output.
        output_clamp: ``(out_low, out_high)``.
        provenance: ``source``, ``range``, notes.
    """

    name: str
    input_name: str
    input_units: str
    input_range: tuple[float, float]
    base: tuple[float, float]
    coefficients: tuple[float, ...]
    output_name: str
    output_units: str
    output_clamp: tuple[float, float]
    provenance: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        low, high = self.input_range
        if not high > low or len(self.base) != 2 or not self.coefficients:
            raise DesignError(
                "fit needs input_range low < high, 2 base terms and >= 1 coefficient", self.name
            )

    def evaluate(self, values: np.ndarray) -> np.ndarray:
        """Float64 reference value of the fit (input clamped to the range, as the formula says)."""
        low, high = self.input_range
        t = (np.clip(np.asarray(values, dtype=np.float64), low, high) - low) / (high - low)
        bridge = np.polynomial.polynomial.polyval(t, np.asarray(self.coefficients, dtype=np.float64))
        raw = self.base[0] + self.base[1] * t + t * (1.0 - t) * bridge
        return np.clip(raw, *self.output_clamp)


@dataclass(frozen=True)
class PolynomialSurface:
    """Polynomial in two inputs: ``z = sum_m c[m] a^p[m] b^q[m]`` (optionally ``log10`` of the output).

    Attributes:
        name: Surface name.
        exponents: ``((p0, q0), (p1, q1), ...)`` powers of the two inputs per term.
        coefficients: One coefficient per term.
        output_name: Output attribute.
        output_units: Units of the output (of ``10**z`` when ``log10_output``).
        log10_output: True when ``z`` is ``log10`` of the output.
    """

    name: str
    exponents: tuple[tuple[int, int], ...]
    coefficients: tuple[float, ...]
    output_name: str
    output_units: str
    log10_output: bool = True

    def __post_init__(self) -> None:
        if len(self.exponents) != len(self.coefficients) or not self.coefficients:
            raise DesignError(
                f"{len(self.exponents)} exponent pairs for {len(self.coefficients)} coefficients", self.name
            )

    def exponent(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The polynomial value ``z`` (``log10`` of the output when ``log10_output``)."""
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        total = np.zeros(np.broadcast(a, b).shape)
        for (p, q), coefficient in zip(self.exponents, self.coefficients, strict=True):
            total = total + coefficient * a**p * b**q
        return total

    def gradient(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(dz/da, dz/db)`` of the polynomial value."""
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        da = np.zeros(np.broadcast(a, b).shape)
        db = np.zeros_like(da)
        for (p, q), coefficient in zip(self.exponents, self.coefficients, strict=True):
            if p:
                da = da + coefficient * p * a ** (p - 1) * b**q
            if q:
                db = db + coefficient * q * a**p * b ** (q - 1)
        return da, db

    def evaluate(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The output value (``10**z`` when ``log10_output``)."""
        value = self.exponent(a, b)
        return 10.0**value if self.log10_output else value
