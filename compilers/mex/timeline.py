"""A layer's timeline: the travel before each path and each of its moves, as arrays over the whole layer.

Entry ``firsts[k] + k`` is the travel to path ``k``, followed by that path's moves. Per entry: duration (s,
at the path's feed), request (°C; NaN on travels), the path's own request to steer the nozzle by (its
length-weighted median), length (mm), melt volume (mm³ of filament) and the printer's filament fractions.
The feed of a path is its feature's speed, capped so the melt throughput stays within the filament's cap
for the flow it may need, and slowed for the profile's minimum layer time. Everything is array work over
the layer; per-path sums are taken as numpy sums each path (:mod:`.batch`), so the figures are the same
doubles path by path.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .bands import travels_leaving_body
from .batch import path_sums
from .paths import INSIDE_TYPES
from .process import PathMoves


@dataclass(frozen=True)
class LayerArrays:
    """The layer's moves path after path: ``counts[k]`` moves of path ``k`` from ``firsts[k]``."""

    counts: np.ndarray
    firsts: np.ndarray
    length: np.ndarray
    temperature: np.ndarray
    flow: np.ndarray

    @classmethod
    def of(cls, moves: list[PathMoves]) -> LayerArrays:
        counts = np.array([len(m.length) for m in moves], np.int64)
        if not moves:
            return cls(counts, counts.copy(), np.zeros(0), np.zeros(0), np.zeros(0))
        return cls(counts, np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64),
                   np.concatenate([m.length for m in moves]), np.concatenate([m.temperature for m in moves]),
                   np.concatenate([m.flow for m in moves]))

    @cached_property
    def path_lengths(self) -> np.ndarray:
        """Each path's length (mm), as ``m.length.sum()`` gives it."""
        return path_sums(self.length, self.counts)

    @property
    def travel_entries(self) -> np.ndarray:
        """Timeline index of the travel before each path."""
        return self.firsts + np.arange(len(self.counts))

    @property
    def move_entries(self) -> np.ndarray:
        """Timeline index of every move."""
        return np.repeat(self.travel_entries + 1 - self.firsts, self.counts) + np.arange(len(self.length))

    def per_move(self, values) -> np.ndarray:
        return np.repeat(np.asarray(values), self.counts, axis=0)


def weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    if len(values) == 0:
        return float("nan")
    order = np.argsort(values)
    cumulative = np.cumsum(weights[order] + 1e-12)
    return float(values[order][np.searchsorted(cumulative, cumulative[-1] / 2)])


def path_medians(moves: list[PathMoves], arrays: LayerArrays) -> np.ndarray:
    """Each path's length-weighted median request, as :func:`weighted_median` gives it.

    All paths at once: moves sorted by request within each path, the weights summed along each path. Equal
    requests may be ordered otherwise than ``argsort`` orders them, and the layer-long sum differs from a
    path's own in the last bits, which can only matter where half the path's weight falls within rounding
    of a sum of whole moves: those paths are done one by one."""
    out = np.full(len(moves), np.nan)
    counts, firsts = arrays.counts, arrays.firsts
    some = np.flatnonzero(counts > 0)
    if not len(some):
        return out
    path_of = np.repeat(np.arange(len(counts)), counts)
    order = np.lexsort((arrays.temperature, path_of))
    weights = arrays.length[order] + 1e-12
    running = np.cumsum(weights)
    before = np.concatenate([[0.0], running])[firsts]  # the sum of the paths before
    cumulative = running - before[path_of]
    lasts = firsts + counts - 1
    half = cumulative[lasts[some]] / 2
    reached = cumulative >= _per_path(half, some, counts)[path_of]
    index = np.where(reached, np.arange(len(order)), len(order))
    pick = np.minimum.reduceat(index, firsts[some])
    out[some] = arrays.temperature[order[np.minimum(pick, len(order) - 1)]]
    # the layer-long sum's rounding (at most one half-ulp of the layer's total per addition) and the path's own
    slack = 1e-9 * (cumulative[lasts[some]] + 1.0) + 2 * len(order) * np.finfo(float).eps * running[-1]
    previous = np.where(pick > firsts[some], cumulative[np.maximum(pick - 1, 0)], -np.inf)
    close = (np.abs(cumulative[np.minimum(pick, len(order) - 1)] - half) <= slack) | (np.abs(previous - half) <= slack)
    for k in some[close | (pick >= firsts[some] + counts[some])].tolist():
        out[k] = weighted_median(moves[k].temperature, moves[k].length)
    return out


def _per_path(values: np.ndarray, some: np.ndarray, counts: np.ndarray) -> np.ndarray:
    out = np.full(len(counts), np.inf)
    out[some] = values
    return out


def body_entries(moves: list[PathMoves], arrays: LayerArrays) -> np.ndarray:
    """Per entry, whether it is a move of the body (not a travel, skirt or brim)."""
    body = np.zeros(len(arrays.length) + len(moves), bool)
    body[arrays.move_entries] = arrays.per_move([m.path.kind in INSIDE_TYPES for m in moves])
    return body


def volumetric_feeds(arrays: LayerArrays, beads: np.ndarray, cap_mm3_s: float, flow_of, tolerance: float):
    """Per path, the fastest feed (mm/s) that keeps the melt throughput within ``cap_mm3_s`` for the flow the
    path may need at the nozzle's modelled temperature (the request ± ``tolerance``)."""
    some = arrays.counts > 0
    at = arrays.firsts[some]
    flow = np.ones(len(arrays.counts))
    flow[some] = np.maximum.reduceat(arrays.flow, at) if len(at) else flow[some]
    if flow_of is not None and len(at):
        lo, hi = np.minimum.reduceat(arrays.temperature, at), np.maximum.reduceat(arrays.temperature, at)
        needed = flow_of(np.stack([lo - tolerance, lo, hi, hi + tolerance], axis=1)).max(axis=1)
        flow[some] = np.maximum(flow[some], needed)
    return cap_mm3_s / np.maximum(beads * flow, 1e-9)


def layer_timeline(moves: list[PathMoves], here: np.ndarray, arrays: LayerArrays, feeds: np.ndarray,
                   beads: np.ndarray, fractions: int, profile, planar: np.ndarray, frame, width: float,
                   slowdown) -> dict[str, np.ndarray]:
    """The layer's timeline (see the module docstring) from path feeds ``feeds`` (mm/s) and bead areas
    ``beads`` (filament mm per mm at flow 1); ``slowdown(extrude_s, travel_s)`` gives the feed factor."""
    p = profile
    starts = np.array([m.points[0] for m in moves])
    froms = np.vstack([np.asarray(here, float)[None, :]] + [m.points[-1:] for m in moves[:-1]])
    travel = np.linalg.norm(starts - froms, axis=1)
    retract = travels_leaving_body(planar, frame, froms, starts, width) \
        & (travel > p.retraction.get("min_travel_mm", 0))
    r = p.retraction
    overhead = 2 * r.get("length_mm", 0) / r["speed_mm_s"] + 2 * r.get("z_hop_mm", 0) / p.speeds["z"]
    travel_t = travel / p.speeds["travel"] + np.where(retract, overhead, 0.0)
    extrude_t = arrays.path_lengths / np.maximum(feeds, 1e-9)
    factor = slowdown(float(extrude_t.sum()), float(travel_t.sum()))
    feeds = np.where(factor < 1, np.maximum(feeds * factor, np.minimum(feeds, p.fan["min_speed_mm_s"])), feeds)
    entries, travels, steps = len(arrays.length) + len(moves), arrays.travel_entries, arrays.move_entries
    duration, requested, length, volume = np.zeros(entries), np.full(entries, np.nan), np.zeros(entries), \
        np.zeros(entries)
    steering = np.full(entries, np.nan)
    duration[travels] = travel_t
    duration[steps] = arrays.length / arrays.per_move(feeds)
    requested[steps] = arrays.temperature
    steering[steps] = arrays.per_move(path_medians(moves, arrays))
    length[steps] = arrays.length
    volume[steps] = arrays.length * arrays.per_move(beads) * arrays.flow
    mix = np.full((entries, fractions), np.nan)
    if fractions:
        mix[steps] = np.vstack([m.fractions for m in moves])
    start = np.concatenate([[0.0], np.cumsum(duration)[:-1]])
    return {"duration": duration, "start": start, "requested": requested, "length": length, "feeds": feeds,
            "travel": travel, "slowed": np.array(factor < 1), "retract": retract, "volume": volume,
            "fractions": mix, "steering": steering}
