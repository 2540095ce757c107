"""Checks that an attribute a consumer requires is defined wherever it needs it, with errors that name the
attribute, a point, the node holding it and the fixes (or the translation that rejected an input there)."""

from __future__ import annotations

import numpy as np

from wfab.analysis.reference import nodes_containing
from wfab.design.geometry import root_node
from wfab.errors import UndefinedAttributeError
from wfab.translation.model import raise_if_out_of_range


def require_defined(design, name: str, defined: np.ndarray, points: np.ndarray, consumer: str = "") -> None:
    """Raise :class:`UndefinedAttributeError` if ``defined`` is False anywhere (inside the body).

    Args:
        design: The design (for naming the node that lacks the attribute).
        name: Attribute name.
        defined: Bool mask of where it is defined, for the points where it is required.
        points: The matching (N, 3) points in mm (or a callable mapping flat indices to points).
        consumer: Who requires it (compiler or model name) for the message.
    """
    missing = np.flatnonzero(~np.asarray(defined).ravel())
    if missing.size == 0:
        return
    point = np.asarray(points(missing[0]) if callable(points) else np.asarray(points).reshape(-1, 3)[missing[0]])
    raise_if_out_of_range(design, name, point)

    holders = nodes_containing(root_node(design), point)
    where = f"at ({point[0]:.3f}, {point[1]:.3f}, {point[2]:.3f}) mm"
    if holders:
        where += f" inside {holders[0].label()}"
    who = f" {consumer}" if consumer else " a consumer"
    raise UndefinedAttributeError(
        f"attribute {name!r} is undefined at {missing.size} required sample(s);{who} needs it there",
        where=where,
        hint=f"attach a default field for {name!r}, add a parent-level override over that region, "
             f"or register/apply a translation that derives {name!r} (see `wfab explain DESIGN --target ...`)")


def check_defined(design, name: str, defined: np.ndarray, points, consumer: str = "") -> None:
    """:func:`wfab.require_defined`, first explaining undefined samples caused by out-of-range inputs.

    Raises:
        OutOfRangeError: A translation with policy ``error`` rejected the input at the first undefined
            sample (value, range, model, point in mm).
        UndefinedAttributeError: Otherwise, where the attribute is undefined.
    """
    missing = np.flatnonzero(~np.asarray(defined).ravel())
    if missing.size:
        point = points(missing[0]) if callable(points) else np.asarray(points).reshape(-1, 3)[missing[0]]
        raise_if_out_of_range(design, name, point)
    require_defined(design, name, defined, points, consumer)
