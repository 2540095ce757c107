"""Identity and input range of a calibrated translation model, and the out-of-range policies.

Every built-in model carries a :class:`ModelInfo`: its name, version, a hash of the calibration data
it was built from (so a user-supplied calibration file gives a different cache id), its units and
its calibrated input range. :func:`apply_range_policy` is the one place where a model decides what
to do with inputs outside that range.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from wfab.errors import DesignError, OutOfRangeError

RANGE_POLICIES = ("error", "clamp", "undefined")


def parameters_hash(parameters: Any) -> str:
    """Return a short, stable hash of JSON-able model parameters.

    Args:
        parameters: Nested dicts/lists/numbers/strings (numpy arrays are converted to lists).

    Returns:
        The first 16 hex digits of the SHA-256 of the canonical JSON text.
    """
    text = json.dumps(_jsonable(parameters), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return [_jsonable(item) for item in value.tolist()]
    if isinstance(value, dict):
        return {str(key): _jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(item) for item in value]
    if isinstance(value, (np.floating, float)):
        return None if not np.isfinite(value) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


@dataclass(frozen=True)
class ModelInfo:
    """What identifies a calibrated model and what it accepts.

    Attributes:
        name: Stable model name, e.g. ``"j750_shore"``.
        version: Integer bumped whenever the formula (not the data) changes.
        params_hash: :func:`parameters_hash` of the calibration data in use.
        inputs: Input attribute names, in argument order.
        input_units: Units of each input.
        input_range: ``(low, high)`` per input, the calibrated domain.
        outputs: Output attribute names.
        output_units: Units of each output.
    """

    name: str
    version: int
    params_hash: str
    inputs: tuple[str, ...]
    input_units: tuple[str, ...]
    input_range: tuple[tuple[float, float], ...]
    outputs: tuple[str, ...]
    output_units: tuple[str, ...]

    @property
    def cache_id(self) -> str:
        """``name@version:hash``, the key generated kernels are cached under."""
        return f"{self.name}@{self.version}:{self.params_hash}"


def describe_location(index: int, where: str | None, points: np.ndarray | None) -> str:
    """Say where sample ``index`` is, for an error message.

    Args:
        index: Flat index of the sample in the caller's array.
        where: Caller's own label (node name, file:line), or None.
        points: Optional ``(n, 3)`` world positions in millimetres of the samples.

    Returns:
        For example ``"sample 17 at (12, 3.5, 0) mm, gauge_region"``.
    """
    text = f"sample {index}"
    if points is not None:
        position = np.asarray(points, dtype=np.float64).reshape(-1, 3)[index]
        text += " at (" + ", ".join(f"{coordinate:g}" for coordinate in position) + ") mm"
    if where:
        text += f", {where}"
    return text


def apply_range_policy(
    values: np.ndarray,
    low: float,
    high: float,
    policy: str,
    *,
    quantity: str,
    units: str,
    model: str,
    where: str | None = None,
    points: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Apply an out-of-range policy to model inputs.

    Args:
        values: Input values (any shape), converted to float64.
        low: Lowest calibrated input.
        high: Highest calibrated input.
        policy: ``"error"`` raises on the first value outside ``[low, high]`` (or NaN);
            ``"clamp"`` clamps to the range (NaN stays undefined); ``"undefined"`` clamps but marks
            values that were outside as undefined.
        quantity: Input name for messages, e.g. ``"Shore hardness"``.
        units: Input units for messages.
        model: Model cache id or name, part of the location in messages.
        where: Caller's label for where the values come from.
        points: Optional ``(n, 3)`` positions (mm) of the samples, named in messages.

    Returns:
        ``(clamped values, defined mask)`` with the shape of ``values``.

    Raises:
        OutOfRangeError: ``policy == "error"`` and a value lies outside the range.
        DesignError: The policy is unknown.
    """
    if policy not in RANGE_POLICIES:
        raise DesignError(
            f"unknown out-of-range policy {policy!r}", model, f"use one of {', '.join(RANGE_POLICIES)}"
        )
    array = np.asarray(values, dtype=np.float64)
    inside = (array >= low) & (array <= high)
    if policy == "error" and not np.all(inside):
        index = int(np.flatnonzero(~inside.ravel())[0])
        bad = array.ravel()[index]
        raise OutOfRangeError(
            f"{quantity} {bad:g} {units} is outside the calibrated range {low:g}-{high:g} {units}",
            f"{model}, {describe_location(index, where, points)}",
            "request a value inside the calibrated range, or choose policy 'clamp' or 'undefined'",
        )
    clamped = np.clip(array, low, high)
    defined = inside if policy == "undefined" else ~np.isnan(array)
    return clamped, defined
