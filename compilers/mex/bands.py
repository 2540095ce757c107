"""Band planning: a layer's paths cut into bands of its process field and printed in monotone order.

A nozzle cannot follow a temperature (or mixing ratio) that changes faster than its time constant, so the
order of printing, not only the commands, must make the field printable. The layer's process field ``f``
(requested nozzle temperature in °C, or a mixing fraction) is cut into bands ``[origin + k w, origin +
(k + 1) w)`` of width ``w`` (the band tolerance). Every path is cut where it crosses a band edge (the
crossing found by linear interpolation between samples ``step`` mm apart), pieces shorter than
``min_piece`` mm join their neighbour, and the layer prints band by band in monotone order of ``f``:
descending on even layers and ascending on odd ones, so each layer starts in the band where the last one
ended and the request changes by at most one band between consecutive bands. Inside a band the nearest
piece comes next, whatever its feature (a band is a strip across the part, which feature by feature
would be crossed several times); consecutive infill pieces are joined into one connected line where the
connection is short and runs inside the infill region and the band.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .band_cuts import cut_paths
from .layers import LayerFrame, bilinear
from .paths import INTERNAL_INFILL, SKIRT, SOLID_INFILL, ToolPath

INFILL_KINDS = (SOLID_INFILL, INTERNAL_INFILL)
LEAVES_AT = -0.25  # of a line width: a travel passing this close to the outline crosses the external perimeter


@dataclass(frozen=True)
class BandField:
    """A layer's process field on the layer grid and how it is banded (field units: °C or a fraction)."""

    values: np.ndarray
    width: float
    origin: float = 0.0

    def band_of(self, frame: LayerFrame, points: np.ndarray) -> np.ndarray:
        return np.floor((bilinear(self.values, frame, points) - self.origin) / self.width).astype(np.int64)


def split_paths(paths: list[ToolPath], field: BandField, frame: LayerFrame, step: float,
                min_piece: float) -> list[tuple[int, ToolPath]]:
    """Every path as ``(band, piece)`` pairs; skirt and brim stay whole (band of their start).

    All paths are sampled in one pass; those whose samples span more than one band are cut
    (:func:`~.band_cuts.cut_paths`, all at once)."""
    if not paths:
        return []
    points, is_vertex, counts = _samples_of_all(paths, step)
    values = bilinear(field.values, frame, points)
    band = np.floor((values - field.origin) / field.width).astype(np.int64)
    firsts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    low, high = np.minimum.reduceat(band, firsts), np.maximum.reduceat(band, firsts)
    whole = [path.kind == SKIRT or low[i] == high[i] or len(path.points) < 2 for i, path in enumerate(paths)]
    cut = [i for i, w in enumerate(whole) if not w]
    pieces = iter(cut_paths([paths[i] for i in cut], points, is_vertex, values, band, firsts[cut], counts[cut],
                            field.origin, field.width, min_piece))
    out = []
    for i, path in enumerate(paths):
        if whole[i]:
            out.append((int(band[firsts[i]]), path))
        else:
            out += next(pieces)
    return out


def _samples_of_all(paths: list[ToolPath], step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points no more than ``step`` apart along every path at once, which of them are its vertices, and the
    count per path."""
    vertices = np.vstack([p.points for p in paths])
    sizes = np.array([len(p.points) for p in paths])
    last = np.cumsum(sizes) - 1
    nxt = np.minimum(np.arange(len(vertices)) + 1, len(vertices) - 1)
    nxt[last] = last  # a path's last vertex is a sample of its own
    lengths = np.linalg.norm(vertices[nxt] - vertices, axis=1)
    per = np.where(nxt == np.arange(len(vertices)), 1, np.maximum(1, np.ceil(lengths / step).astype(np.int64)))
    base = np.repeat(np.arange(len(vertices)), per)
    k = np.arange(per.sum()) - np.repeat(np.cumsum(per) - per, per)
    t = k / np.repeat(per, per)
    points = vertices[base] + (vertices[nxt[base]] - vertices[base]) * t[:, None]
    counts = np.add.reduceat(per, np.concatenate([[0], last[:-1] + 1]))
    return points, k == 0, counts


def band_order(bands: list[int], layer: int) -> list[int]:
    """The layer's bands in printing order: descending on even layers, ascending on odd ones."""
    unique = sorted(set(bands))
    return unique[::-1] if layer % 2 == 0 else unique


def connect_infill(chain: list[ToolPath], planar: np.ndarray, frame: LayerFrame, level: float,
                   reach: dict[str, float], field: BandField | None = None, band: int | None = None) -> list[ToolPath]:
    """Consecutive infill pieces of one kind joined where the gap is at most ``reach[kind]`` mm and the
    connection stays where infill may run (``planar < level``) and, with a band ``field``, inside ``band``
    (both checked at five points along it)."""
    return connect_chains([chain], planar, frame, level, reach, field, [band])[0]


def connect_chains(chains: list[list[ToolPath]], planar: np.ndarray, frame: LayerFrame, level: float,
                   reach: dict[str, float], field: BandField | None = None,
                   bands: list[int | None] | None = None) -> list[list[ToolPath]]:
    """:func:`connect_infill` of several chains (chain ``c`` inside band ``bands[c]``), probed all at once."""
    pairs = [(c, i) for c, chain in enumerate(chains) for i in range(len(chain) - 1)]
    if not pairs:
        return [list(chain) for chain in chains]
    ends = np.array([chains[c][i].end for c, i in pairs])
    starts = np.array([chains[c][i + 1].start for c, i in pairs])
    gap = np.linalg.norm(starts - ends, axis=1)
    t = np.linspace(0.0, 1.0, 5)
    probes = (ends[:, None, :] + (starts - ends)[:, None, :] * t[None, :, None]).reshape(-1, 2)
    inside = (bilinear(planar, frame, probes).reshape(len(gap), 5) < level).all(axis=1)
    if field is not None:
        wanted = np.array([bands[c] for c, _ in pairs], np.int64)
        inside &= (field.band_of(frame, probes).reshape(len(gap), 5) == wanted[:, None]).all(axis=1)
    joins = (inside & (gap <= np.array([reach.get(chains[c][i + 1].kind, 0.0) for c, i in pairs]))).tolist()
    out, at = [], 0
    for chain in chains:
        out.append(_joined(chain, joins[at:at + max(len(chain) - 1, 0)]))
        at += max(len(chain) - 1, 0)
    return out


def _joined(chain: list[ToolPath], joinable: list[bool]) -> list[ToolPath]:
    """The chain with each run of joinable infill pieces made one path (their points one after the other)."""
    if not chain:
        return []
    runs = [[chain[0]]]
    for ok, path in zip(joinable, chain[1:], strict=True):
        last = runs[-1][0]
        if (ok and path.kind in INFILL_KINDS and last.kind == path.kind and not last.closed and not path.closed
                and last.tool == path.tool):
            runs[-1].append(path)
        else:
            runs.append([path])
    return [run[0] if len(run) == 1 else replace(run[0], points=np.vstack([p.points for p in run])) for run in runs]


def travels_leaving_body(planar: np.ndarray, frame: LayerFrame, starts: np.ndarray, ends: np.ndarray,
                         width: float) -> np.ndarray:
    """Per straight travel ``starts[i] -> ends[i]`` (mm), whether it comes within a quarter line of the body's
    outline (over the outer half of the external perimeter, or out of the body) away from its two ends; one
    pass for all."""
    distance = np.linalg.norm(ends - starts, axis=1)
    long = distance > 2 * width
    if not long.any():
        return long
    index = np.flatnonzero(long)
    counts = np.maximum(3, np.ceil(distance[index] / (0.5 * width)).astype(np.int64))
    which = np.repeat(np.arange(len(index)), counts)
    k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    d = distance[index][which]
    t = width / d + (1 - 2 * width / d) * k / np.maximum(np.repeat(counts, counts) - 1, 1)
    a, b = starts[index][which], ends[index][which]
    outside = bilinear(planar, frame, a + (b - a) * t[:, None]) > LEAVES_AT * width
    hits = np.zeros(len(index), bool)
    np.logical_or.at(hits, which, outside)
    result = np.zeros(len(starts), bool)
    result[index] = hits
    return result


def filled(values: np.ndarray) -> np.ndarray:
    """A layer field with its undefined (NaN) cells set to the nearest defined cell's value."""
    missing = ~np.isfinite(values)
    if not missing.any() or missing.all():
        return np.nan_to_num(values)
    from scipy import ndimage

    index = ndimage.distance_transform_edt(missing, return_distances=False, return_indices=True)
    return values[tuple(index)]
