"""Path ordering within a layer: groups (tool, then feature order), nearest neighbour, then 2-opt (mm).

The nearest-neighbour cost is travel distance plus ``thermal_weight`` mm per °C of change in the paths'
mean requested temperature (``temperature_of(paths)`` gives one per path), so a layer sweeps through its
temperature field instead of jumping about. Closed loops start at their seam: the vertex nearest to where
the nozzle is (``nearest``) or the rearmost vertex (largest y, ``aligned``), so seams line up from layer
to layer. Open paths may run either way.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import groupby

import numpy as np

from .paths import ToolPath

TWO_OPT_LIMIT = 600
TWO_OPT_PASSES = 2


def order_layer(paths: list[ToolPath], position: np.ndarray, seam: str = "nearest",
                temperature_of: Callable[[list[ToolPath]], np.ndarray] | None = None,
                thermal_weight: float = 0.0, improve: bool = True, by_feature: bool = True) -> list[ToolPath]:
    """All of a layer's paths in printing order, starting from ``position`` (x, y mm); ``improve`` runs 2-opt
    over open paths after the nearest-neighbour order; without ``by_feature`` the features of a group are not
    kept apart (the nearest path comes next, whatever its type)."""
    ordered: list[ToolPath] = []
    here = np.asarray(position, float)
    key = (lambda p: (p.tool, p.order)) if by_feature else (lambda p: p.tool)  # noqa: E731
    for _, group in groupby(sorted(paths, key=key), key=key):
        group = list(group)
        temps = temperature_of(group) if temperature_of and thermal_weight else None
        chain = _nearest_neighbour(group, here, seam, temps, thermal_weight)
        if improve and temps is None and not any(p.closed for p in chain):
            chain = two_opt(chain, here)
        ordered += chain
        here = ordered[-1].end if ordered else here
    return ordered


def _nearest_neighbour(group: list[ToolPath], here: np.ndarray, seam: str, temps: np.ndarray | None,
                       weight: float) -> list[ToolPath]:
    starts = np.array([p.start for p in group])
    ends = np.array([p.end for p in group])
    closed = np.array([p.closed for p in group])
    distances = _EndDistances(starts, ends, closed) if temps is None and len(group) <= PRECOMPUTED else None
    taken = np.zeros(len(group))  # inf once a path is in the chain
    current_t = None
    chain = []
    at = None  # the path end the nozzle is at (index into the precomputed rows), when it is one
    for _ in range(len(group)):
        if distances is not None and at is not None:
            d_start, d_end, nearest = distances.row(at)
            cost = nearest + taken
        else:
            d_start = np.hypot(starts[:, 0] - here[0], starts[:, 1] - here[1])
            d_end = np.where(closed, np.inf, np.hypot(ends[:, 0] - here[0], ends[:, 1] - here[1]))
            cost = np.minimum(d_start, d_end) + taken
        if temps is not None and current_t is not None:
            cost = cost + weight * np.abs(temps - current_t)
        i = int(np.argmin(cost))
        taken[i] = np.inf
        path = group[i]
        if path.closed:
            path, at = with_seam(path, here, seam), None
        elif d_end[i] < d_start[i]:
            path, at = _reversed(path), i  # it ends at its original start
        else:
            at = len(group) + i
        chain.append(path)
        here = path.end
        current_t = temps[i] if temps is not None else None
    return chain


PRECOMPUTED = 120  # paths in a group up to which the distances between their ends are computed at once (beyond,
# the per-step work is dominated by the arithmetic, which the table would only repeat)


class _EndDistances:
    """Distances from every path end (rows: starts, then ends) to every start and end, as the nearest-neighbour
    step computes them from one point (``np.hypot`` of the same differences), computed for all at once."""

    def __init__(self, starts: np.ndarray, ends: np.ndarray, closed: np.ndarray):
        points = np.vstack([starts, ends])
        self.to_start = np.hypot(starts[None, :, 0] - points[:, None, 0], starts[None, :, 1] - points[:, None, 1])
        to_end = np.hypot(ends[None, :, 0] - points[:, None, 0], ends[None, :, 1] - points[:, None, 1])
        self.to_end = np.where(closed[None, :], np.inf, to_end)
        self.nearest = np.minimum(self.to_start, self.to_end)

    def row(self, at: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.to_start[at], self.to_end[at], self.nearest[at]


def _reversed(path: ToolPath) -> ToolPath:
    return ToolPath(path.kind, path.points[::-1].copy(), path.closed, path.order, path.tool, path.width)


def with_seam(path: ToolPath, here: np.ndarray, seam: str) -> ToolPath:
    """The loop rotated to start at its seam vertex."""
    ring = path.points[:-1]
    if seam == "aligned":
        i = int(np.argmax(ring[:, 1] - 1e-3 * ring[:, 0]))
    else:
        i = int(np.argmin(np.linalg.norm(ring - here, axis=1)))
    rotated = np.vstack([ring[i:], ring[:i], ring[i:i + 1]])
    return ToolPath(path.kind, rotated, path.closed, path.order, path.tool, path.width)


def travel_length(chain: list[ToolPath], here: np.ndarray) -> float:
    """Total travel (mm) from ``here`` through the chain."""
    total, point = 0.0, np.asarray(here, float)
    for path in chain:
        total += float(np.linalg.norm(path.start - point))
        point = path.end
    return total


def two_opt(chain: list[ToolPath], here: np.ndarray) -> list[ToolPath]:
    """Improve an order of open paths by reversing runs (each reversed path runs backwards)."""
    n = len(chain)
    if n < 3 or n > TWO_OPT_LIMIT:
        return chain
    starts = np.array([p.start for p in chain])
    ends = np.array([p.end for p in chain])
    order = np.arange(n)
    flipped = np.zeros(n, bool)
    for _ in range(TWO_OPT_PASSES):
        improved = False
        for i in range(n - 1):
            s, e = _ends(starts, ends, order, flipped)
            before = here if i == 0 else e[i - 1]
            j = np.arange(i + 1, n)
            after_ok = j + 1 < n
            nxt = np.where(after_ok[:, None], s[np.minimum(j + 1, n - 1)], e[j])
            old = np.linalg.norm(s[i] - before) + np.where(after_ok, np.linalg.norm(nxt - e[j], axis=1), 0)
            new = np.linalg.norm(e[j] - before, axis=1) + np.where(after_ok, np.linalg.norm(nxt - s[i], axis=1), 0)
            gain = old - new
            best = int(np.argmax(gain))
            if gain[best] > 1e-6:
                k = j[best]
                order[i:k + 1] = order[i:k + 1][::-1].copy()
                flipped[i:k + 1] = ~flipped[i:k + 1][::-1]
                improved = True
        if not improved:
            break
    return [_oriented(chain[o], f) for o, f in zip(order, flipped, strict=True)]


def _ends(starts, ends, order, flipped):
    s = np.where(flipped[:, None], ends[order], starts[order])
    e = np.where(flipped[:, None], starts[order], ends[order])
    return s, e


def _oriented(path: ToolPath, flipped: bool) -> ToolPath:
    if not flipped:
        return path
    return _reversed(path)
