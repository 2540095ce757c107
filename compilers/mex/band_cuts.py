"""Paths cut at the band edges of a process field, for a whole layer at once (see :mod:`.bands`).

Every path is sampled ``step`` mm apart; where two consecutive samples lie in different bands the path is
cut at the edge (linear interpolation between them). A piece runs from one crossing (or the path's start)
through the path's vertices to the next crossing (or its end). A closed loop's last and first pieces are
one piece when they lie in the same band; pieces shorter than ``min_piece`` join the neighbour before them
(after them for the first one), the shortest first; points closer than ``MIN_STEP`` to the one before are
dropped (the piece's end stays where it was). The crossings, pieces, lengths and the dropping are array
work over every cut path of the layer; only the joining of short pieces goes piece by piece.
"""

from __future__ import annotations

import numpy as np

from .batch import path_sums
from .paths import ToolPath

MIN_STEP = 0.02  # mm: shorter moves are merged (G-code coordinates have 0.001 mm steps)


def cut_paths(paths: list[ToolPath], points: np.ndarray, is_vertex: np.ndarray, values: np.ndarray,
              band: np.ndarray, firsts: np.ndarray, counts: np.ndarray, origin: float, width: float,
              min_piece: float) -> list[list[tuple[int, ToolPath]]]:
    """Per path (each spanning more than one band), its ``(band, piece)`` pairs.

    Args:
        paths: The paths to cut.
        points, is_vertex, values, band: Every sample of every layer path (mm), whether it is a vertex, the
            field there and its band.
        firsts, counts: Each of ``paths``' samples: ``firsts[i]`` to ``firsts[i] + counts[i]``.
        origin, width: The bands (field units).
        min_piece: Shorter pieces join a neighbour (mm).
    """
    if not paths:
        return []
    firsts, counts = np.asarray(firsts, np.int64), np.asarray(counts, np.int64)
    flat, piece_band, piece_at, piece_path = _pieces(points, is_vertex, values, band, firsts, counts, origin, width)
    ranges = [[] for _ in paths]
    for p, (start, stop, j) in enumerate(zip(piece_at[:-1].tolist(), piece_at[1:].tolist(), piece_path.tolist(),
                                             strict=True)):
        ranges[j].append([int(piece_band[p]), [(start, stop)]])
    for j, path in enumerate(paths):
        if path.closed:
            ranges[j] = _join_wrap(ranges[j])
    lengths = _lengths(flat, [r for pieces in ranges for _, r in pieces])
    out, at = [], 0
    for pieces in ranges:
        count = len(pieces)
        out.append(_merge_short(pieces, lengths[at:at + count], min_piece))
        at += count
    return _assembled(paths, flat, out)


def _pieces(points, is_vertex, values, band, firsts, counts, origin: float, width: float):
    """All paths' pieces as one array of points: ``flat[at[p]:at[p + 1]]`` is piece ``p`` (crossing or start,
    the vertices between, crossing or end), of band ``piece_band[p]`` and path ``piece_path[p]``."""
    path_of = np.repeat(np.arange(len(firsts)), counts)
    samples = _runs(firsts, counts)
    local = samples[:-1][path_of[:-1] == path_of[1:]]  # consecutive samples of one path
    cuts = local[band[local] != band[local + 1]]
    edge = origin + width * np.maximum(band[cuts], band[cuts + 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.nan_to_num((edge - values[cuts]) / (values[cuts + 1] - values[cuts]), nan=0.5), 0, 1)
    crossing = points[cuts] + (points[cuts + 1] - points[cuts]) * t[:, None]
    cut_path = np.searchsorted(firsts + counts, cuts, side="right")
    per_path = np.bincount(cut_path, minlength=len(firsts)) + 1
    piece_path = np.repeat(np.arange(len(firsts)), per_path)
    first_piece = np.concatenate([[0], np.cumsum(per_path)[:-1]])
    k = np.arange(len(piece_path)) - first_piece[piece_path]  # the piece's place in its path
    lasts = firsts + counts - 1
    a = np.where(k > 0, np.concatenate([[0], cuts + 1])[np.minimum(np.arange(len(k)) - piece_path, len(cuts))],
                 firsts[piece_path])
    is_last = k == per_path[piece_path] - 1
    b = np.where(is_last, lasts[piece_path], np.append(cuts, 0)[np.minimum(np.arange(len(k)) - piece_path,
                                                                         max(len(cuts) - 1, 0))])
    vertex_count = np.concatenate([[0], np.cumsum(is_vertex)])
    vertices = np.flatnonzero(is_vertex)
    inner = vertex_count[b + 1] - vertex_count[a]
    size = inner + 2
    at = np.concatenate([[0], np.cumsum(size)])
    flat = np.empty((int(at[-1]), 2))
    cross = np.arange(len(k)) - piece_path  # this piece's tail crossing (its head is the one before)
    flat[at[:-1]] = np.where((k > 0)[:, None], crossing[np.maximum(cross - 1, 0)] if len(cuts) else 0.0,
                             points[firsts[piece_path]])
    flat[at[1:] - 1] = np.where(is_last[:, None], points[lasts[piece_path]],
                                crossing[np.minimum(cross, len(cuts) - 1)] if len(cuts) else 0.0)
    flat[_runs(at[:-1] + 1, inner)] = points[vertices[_runs(vertex_count[a], inner)]]
    return flat, band[a], at, piece_path


def _runs(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``concatenate([arange(s, s + c) for s, c in zip(starts, counts)])``."""
    firsts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    return np.repeat(np.asarray(starts, np.int64) - firsts, counts) + np.arange(int(np.sum(counts)))


def _join_wrap(pieces: list) -> list:
    """A closed loop's last and first pieces are one piece when they lie in the same band."""
    if len(pieces) > 1 and pieces[0][0] == pieces[-1][0]:
        last = pieces.pop()
        pieces[0][1] = last[1] + _without_first(pieces[0][1])
    return pieces


def _without_first(ranges: list[tuple[int, int]]) -> list[tuple[int, int]]:
    (start, stop), rest = ranges[0], ranges[1:]
    return ([(start + 1, stop)] if stop > start + 1 else []) + rest


def _indices(pieces: list[list[tuple[int, int]]]) -> tuple[np.ndarray, np.ndarray]:
    """The point indices of every piece (its ranges one after the other), all pieces concatenated, and the
    number of points of each."""
    ranges = [r for piece in pieces for r in piece]
    starts = np.array([a for a, _ in ranges], np.int64)
    lengths = np.array([b - a for a, b in ranges], np.int64)
    per_piece = np.array([len(piece) for piece in pieces], np.int64)
    sizes = np.add.reduceat(lengths, np.concatenate([[0], np.cumsum(per_piece)[:-1]])) if len(pieces) \
        else np.zeros(0, np.int64)
    return _runs(starts, lengths), sizes


def _lengths(flat: np.ndarray, pieces: list[list[tuple[int, int]]]) -> list[float]:
    """Each piece's length (mm), to the bit as ``norm(diff(points)).sum()`` gives it."""
    index, sizes = _indices(pieces)
    points = flat[index]
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    ends = np.cumsum(sizes) - 1
    within = np.ones(len(steps), bool)
    within[ends[:-1]] = False  # a step from one piece's end to the next piece's start
    return path_sums(steps[within], np.maximum(sizes - 1, 0)).tolist()


def _merge_short(pieces: list, lengths: list[float], min_piece: float) -> list:
    """Pieces shorter than ``min_piece`` join the neighbour before them (after them for the first one)."""
    while len(pieces) > 1:
        i = min(range(len(lengths)), key=lengths.__getitem__)
        if lengths[i] >= min_piece:
            break
        j = i - 1 if i > 0 else 1
        a, b = (pieces[j], pieces[i]) if j < i else (pieces[i], pieces[j])
        pieces[min(i, j)] = [pieces[j][0], a[1] + _without_first(b[1])]
        lengths[min(i, j)] = lengths[i] + lengths[j]
        del pieces[max(i, j)], lengths[max(i, j)]
    return pieces


def _assembled(paths: list[ToolPath], flat: np.ndarray, pieces: list[list]) -> list[list[tuple[int, ToolPath]]]:
    """The pieces' points with near-duplicate points dropped, as open paths of their path's kind."""
    index, sizes = _indices([r for group in pieces for _, r in group])
    points = flat[index]
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    ends = starts + sizes - 1
    keep = np.ones(len(points), bool)
    keep[1:] = np.linalg.norm(np.diff(points, axis=0), axis=1) > MIN_STEP
    keep[starts] = True
    late = np.flatnonzero(~keep[ends])
    if len(late):  # the end moved onto the last point kept before it: that one goes instead
        position = np.where(keep, np.arange(len(points)), -1)
        last_kept = np.maximum.reduceat(position, starts)[late]
        drop = last_kept != starts[late]
        keep[last_kept[drop]] = False
        keep[ends[late]] = True
    kept = np.cumsum(np.concatenate([[0], keep]))
    chosen = points[keep]
    out, p = [], 0
    for path, group in zip(paths, pieces, strict=True):
        row = []
        for band, _ in group:
            piece = chosen[kept[starts[p]]:kept[ends[p] + 1]]
            if len(piece) >= 2:
                row.append((band, ToolPath(path.kind, piece, False, path.order, path.tool, path.width)))
            p += 1
        out.append(row)
    return out
