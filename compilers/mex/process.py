"""Process state along the paths: attributes sampled with the polyline kernel, moves split where state changes.

All of a layer's paths are sampled in one :func:`wfab.sample_polyline` call (every vertex plus every
``step`` mm) for ``temperature`` (°C), ``flow_rate`` (multiplier) and, on mixing or multi-tool printers,
``volume_fractions`` over the printer's filaments. A path becomes moves at its vertices and wherever the
state leaves its tolerance bin (``temperature_tol`` °C, ``flow_tol``, ``fraction_tol``); each move takes
the mean state of its samples. Extrusion per move is ``E = length × cross-section × flow / filament area``
with the cross-section of a rounded bead, ``(w - h) h + π h² / 4`` (mm²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import wfab as wf
from wfab.translation.defined import require_defined

from .paths import ToolPath


def bead_area(width: float, height: float) -> float:
    """Cross-section (mm²) of an extruded bead: a rectangle with semicircular sides."""
    return (width - height) * height + math.pi * height * height / 4.0


def bead_spacing(width: float, height: float) -> float:
    """Centre distance (mm) of neighbouring beads that fill a layer: ``w - h (1 - π/4)`` (the rounded sides
    overlap), as slicers space solid lines and perimeters."""
    return width - height * (1.0 - math.pi / 4.0)


@dataclass(frozen=True)
class ProcessFields:
    """Which attributes to sample and the defaults when the design carries no process intent."""

    attributes: tuple[str, ...]
    default_temperature: float
    filaments: tuple[str, ...] = ()
    step: float = 0.5
    temperature_tol: float = 0.5
    flow_tol: float = 0.005
    fraction_tol: float = 0.02

    channels: dict[str, int] | None = None

    def channel_matrix(self, materials: tuple[str, ...]) -> np.ndarray:
        """(materials, filaments) 0/1 matrix summing each design material into the filament that prints it."""
        matrix = np.zeros((len(materials), len(self.filaments)))
        for row, material in enumerate(materials):
            matrix[row, (self.channels or {})[material]] = 1.0
        return matrix

    @property
    def has_temperature(self) -> bool:
        return "temperature" in self.attributes


@dataclass
class PathMoves:
    """One path as moves: ``points`` (m + 1, 2) mm, and per move ``length`` (mm), ``temperature`` (°C),
    ``flow``, ``fractions`` (m, k) over the printer's filaments (k = 0 without them)."""

    path: ToolPath
    points: np.ndarray
    length: np.ndarray
    temperature: np.ndarray
    flow: np.ndarray
    fractions: np.ndarray
    flow_deviation: float
    modelled: np.ndarray | None = None
    requested_flow: np.ndarray | None = None


def layer_moves(design, paths: list[ToolPath], z: float, fields: ProcessFields, device=None) -> list[PathMoves]:
    """Sample the layer's paths at height ``z`` (mm) and split them into moves (see the module docstring)."""
    if not paths:
        return []
    flat = np.vstack([p.points for p in paths])
    vertices = np.column_stack([flat, np.full(len(flat), z)])
    sample = wf.sample_polyline(design, vertices, list(fields.attributes), step=fields.step, device=device)
    bounds = np.cumsum([0] + [len(p.points) for p in paths])
    first_sample = _first_samples(sample.segment, len(vertices))
    own = _own_samples(sample.segment, bounds)
    _check_defined(design, sample, own, fields)
    state = _state(sample, fields)
    breaks = _breaks(sample.segment, state, fields)
    starts, ends = first_sample[bounds[:-1]], first_sample[bounds[1:] - 1]
    return _split_moves(paths, sample.points[:, :2].astype(np.float64), state, breaks & own, starts, ends)


def _split_moves(paths, xy, state, breaks, starts, ends) -> list[PathMoves]:
    """All paths' moves at once: from every selected sample to the next within the same path."""
    selected = breaks.copy()
    selected[starts] = selected[ends] = True
    index = np.flatnonzero(selected)
    is_end = np.zeros(len(xy), bool)
    is_end[ends] = True
    a, b = index[:-1][~is_end[index[:-1]]], index[1:][~is_end[index[:-1]]]
    path_of = np.searchsorted(ends, a, side="left")
    means = {k: _run_means(v, a, b) for k, v in state.items()}
    deviation = _move_deviation(state["flow"], a, b, means["flow"])
    worst = np.zeros(len(paths))
    np.maximum.at(worst, path_of, deviation)
    bounds = np.concatenate([[0], np.cumsum(np.bincount(path_of, minlength=len(paths)))]).tolist()
    length = np.linalg.norm(xy[b] - xy[a], axis=1)
    # every path's points: its moves' starts, then its end (one gather for the layer)
    rows = np.insert(a, bounds[1:], ends)
    points = xy[rows]
    out = []
    for p, (path, lo, hi, w) in enumerate(zip(paths, bounds[:-1], bounds[1:], worst.tolist(), strict=True)):
        out.append(PathMoves(path, points[lo + p:hi + p + 1], length[lo:hi], means["temperature"][lo:hi],
                             means["flow"][lo:hi], means["fractions"][lo:hi], w))
    return out


def _first_samples(segment: np.ndarray, vertex_count: int) -> np.ndarray:
    """Index of the sample at each input vertex (each segment's first sample; the last sample for the end)."""
    firsts = np.searchsorted(segment, np.arange(vertex_count - 1), side="left")
    return np.append(firsts, len(segment) - 1)


def _own_samples(segment: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Samples on extrusion segments (not the travel from one path's end to the next path's start)."""
    travel = bounds[1:-1] - 1
    return ~np.isin(segment, travel)


def _state(sample, fields: ProcessFields) -> dict[str, np.ndarray]:
    n = len(sample.s)
    values = sample.values
    state = {"temperature": values["temperature"] if fields.has_temperature
             else np.full(n, fields.default_temperature),
             "flow": values["flow_rate"] if "flow_rate" in values else np.ones(n)}
    if fields.filaments:
        state["fractions"] = values["volume_fractions"] @ fields.channel_matrix(sample.materials["volume_fractions"])
    else:
        state["fractions"] = np.zeros((n, 0))
    return {k: np.asarray(v, np.float64) for k, v in state.items()}


def _check_defined(design, sample, own: np.ndarray, fields: ProcessFields) -> None:
    """Inside the body every attribute must be defined; outside it (skirt, brim) the nearest value is used."""
    inside = own & (sample.sdf <= 0)
    for name in fields.attributes:
        require_defined(design, name, sample.defined[name][inside], sample.points[inside], "the mex compiler")
        sample.values[name] = _nearest_fill(sample.values[name], sample.defined[name])


def _nearest_fill(values: np.ndarray, defined: np.ndarray) -> np.ndarray:
    """Undefined samples take the value of the nearest defined sample along the path (sample order)."""
    if defined.all() or not defined.any():
        return values
    known = np.flatnonzero(defined)
    pick = np.clip(np.searchsorted(known, np.arange(len(values))), 0, len(known) - 1)
    before = known[np.maximum(pick - 1, 0)]
    after = known[pick]
    nearest = np.where(np.abs(np.arange(len(values)) - before) < np.abs(after - np.arange(len(values))), before, after)
    return values[nearest]


def _breaks(segment: np.ndarray, state: dict[str, np.ndarray], fields: ProcessFields) -> np.ndarray:
    """Samples where a new move starts: input vertices and tolerance-bin changes of any state."""
    brk = np.ones(len(segment), bool)
    brk[1:] = segment[1:] != segment[:-1]
    bins = [np.floor(state["temperature"] / fields.temperature_tol), np.floor(state["flow"] / fields.flow_tol)]
    bins += list(np.floor(state["fractions"].T / fields.fraction_tol))
    for b in bins:
        brk[1:] |= b[1:] != b[:-1]
    return brk


def _run_means(values: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mean of ``values[a[i] .. b[i]]`` (both ends included) for every move ``i``."""
    flat = values.ndim == 1
    columns = values[:, None] if flat else values
    total = np.vstack([np.zeros((1, columns.shape[1])), np.cumsum(columns, axis=0)])
    means = (total[b + 1] - total[a]) / (b - a + 1)[:, None]
    return means[:, 0] if flat else means


def _move_deviation(values: np.ndarray, a: np.ndarray, b: np.ndarray, means: np.ndarray) -> np.ndarray:
    """Per move, the largest difference between a sample on it (start to before its end) and its mean."""
    if len(a) == 0:
        return np.zeros(0)
    counts = b - a
    sample = np.repeat(a, counts) + np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    move = np.repeat(np.arange(len(a)), counts)
    worst = np.zeros(len(a))
    np.maximum.at(worst, move, np.abs(values[sample] - means[move]))
    return worst
