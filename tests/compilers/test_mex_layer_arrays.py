"""The mex target's whole-layer array work against the one-at-a-time computation it replaces.

The G-code must not change by a byte when a layer is computed at once instead of path by path, so each piece
is checked against a plain reference written here: ``G1``/``G0`` lines against Python's own ``%.Nf``
formatting (halves, negatives, non-finite and large values included), per-path sums against numpy's own
``sum`` of each path, band cuts against a per-path cutter (cut at band changes, loops rejoined across the
seam, short pieces merged, near-duplicate points dropped), weighted medians and the ``M104`` walk against
their loops, nearest-neighbour ordering with and without its distance table, and the planning thread's
order, errors and early stop.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import shapely

from wfab.compilers.mex import ordering
from wfab.compilers.mex.bands import BandField, split_paths
from wfab.compilers.mex.batch import path_sums
from wfab.compilers.mex.formatting import move_lines, travel_lines
from wfab.compilers.mex.layers import LayerFrame, bilinear, contours, iso_lines
from wfab.compilers.mex.paths import PERIMETER, SOLID_INFILL, ToolPath
from wfab.compilers.mex.pipeline import planned_ahead
from wfab.compilers.mex.process import PathMoves
from wfab.compilers.mex.thermal import SETTLED, NozzleModel
from wfab.compilers.mex.timeline import LayerArrays, path_medians


def _lines(text: str, at: np.ndarray) -> list[str]:
    return [text[a:b] for a, b in zip(at[:-1].tolist(), at[1:].tolist(), strict=True)]


def test_move_lines_are_pythons_formatting_byte_for_byte():
    rng = np.random.default_rng(1)
    n = 20000
    x = rng.random(n) * 300
    x[:2000] = np.arange(2000) * 0.0005  # decimal halves, and values just off them
    x[2000:2100] = rng.integers(0, 4000, 100) / 2 ** 12  # exact binary halves: Python rounds these to even
    y = rng.random(n) * 300
    e = rng.random(n) * 0.08
    e[:50] = rng.integers(0, 50, 50) / 2 ** 17
    feed = rng.integers(0, 20000, n)
    show = rng.random(n) < 0.3
    text, at = move_lines(x, y, e, feed, show)
    want = [f"G1 X{a:.3f} Y{b:.3f} E{c:.5f}" + (f" F{f}" if s else "") + "\n"
            for a, b, c, f, s in zip(x.tolist(), y.tolist(), e.tolist(), feed.tolist(), show.tolist(), strict=True)]
    assert _lines(text, at) == want and text == "".join(want)
    odd = np.array([0.0, -0.0001, -5.0, 1e20, np.inf, 999.9995, 1e-9, 123.4565] * 10)
    text, at = move_lines(odd, odd[::-1], np.abs(odd), np.arange(len(odd)), np.ones(len(odd), bool))
    columns = zip(odd.tolist(), odd[::-1].tolist(), np.abs(odd).tolist(), range(len(odd)), strict=True)
    assert _lines(text, at) == [f"G1 X{a:.3f} Y{b:.3f} E{c:.5f} F{f}\n" for a, b, c, f in columns]
    text, at = travel_lines(x, y, " F9000")
    assert _lines(text, at) == [f"G0 X{a:.3f} Y{b:.3f} F9000\n" for a, b in zip(x.tolist(), y.tolist(), strict=True)]


def test_path_sums_are_numpys_own_sum_of_each_path():
    rng = np.random.default_rng(2)
    counts = rng.integers(0, 300, 3000)
    counts[:200] = rng.integers(0, 9, 200)
    values = rng.random(counts.sum()) * rng.choice([1e-3, 1.0, 1e3])
    firsts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    want = [values[a:a + c].sum() for a, c in zip(firsts, counts, strict=True)]
    assert path_sums(values, counts).tolist() == want


def _reference_split(paths, field: BandField, frame, step: float, min_piece: float):
    """Path by path: sample, cut at band changes, rejoin a loop's ends, merge short pieces, drop close points."""
    out = []
    for path in paths:
        seg = np.diff(path.points, axis=0)
        per = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / step).astype(int))
        pts = [path.points[i] + seg[i] * (k / per[i]) for i in range(len(seg)) for k in range(per[i])]
        vertex = [k == 0 for i in range(len(seg)) for k in range(per[i])] + [True]
        pts = np.vstack(pts + [path.points[-1:]])
        values = bilinear(field.values, frame, pts)
        band = np.floor((values - field.origin) / field.width).astype(int)
        if path.kind == "Skirt/Brim" or band.min() == band.max():
            out.append((int(band[0]), path))
            continue
        pieces, head, first = [], pts[0], 0
        for i in range(len(pts) - 1):
            if band[i] != band[i + 1]:
                edge = field.origin + field.width * max(band[i], band[i + 1])
                t = np.clip(np.nan_to_num((edge - values[i]) / (values[i + 1] - values[i]), nan=0.5), 0, 1)
                cross = pts[i] + (pts[i + 1] - pts[i]) * t
                inner = [p for p, v in zip(pts[first:i + 1], vertex[first:i + 1], strict=True) if v]
                pieces.append([int(band[first]), np.vstack([head, *inner, cross])])
                head, first = cross, i + 1
        inner = [p for p, v in zip(pts[first:], vertex[first:], strict=True) if v]
        pieces.append([int(band[first]), np.vstack([head, *inner, pts[-1]])])
        if path.closed and len(pieces) > 1 and pieces[0][0] == pieces[-1][0]:
            last = pieces.pop()
            pieces[0][1] = np.vstack([last[1], pieces[0][1][1:]])
        lengths = [float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) for _, p in pieces]
        while len(pieces) > 1 and min(lengths) < min_piece:
            i = int(np.argmin(lengths))
            j = i - 1 if i > 0 else 1
            a, b = sorted((i, j))
            pieces[a] = [pieces[j][0], np.vstack([pieces[a][1], pieces[b][1][1:]])]
            lengths[a] = lengths[i] + lengths[j]
            del pieces[b], lengths[b]
        for b, p in pieces:
            keep = np.r_[True, np.linalg.norm(np.diff(p, axis=0), axis=1) > 0.02]
            if not keep[-1]:
                kept = np.flatnonzero(keep)
                if len(kept) > 1:
                    keep[kept[-1]] = False
                keep[-1] = True
            if keep.sum() >= 2:
                out.append((b, ToolPath(path.kind, p[keep], False, path.order, path.tool, path.width)))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_band_cuts_equal_a_path_by_path_cutter(seed):
    rng = np.random.default_rng(seed)
    frame = LayerFrame((-30.0, -30.0), (0.5, 0.5), (120, 120))
    rows, cols = np.mgrid[0:120, 0:120]
    for _ in range(60):
        field = BandField((np.sin(cols * rng.random() * 0.2) * 5 + rows * rng.random() * 0.1).astype(np.float32), 1.5)
        paths = []
        for _ in range(rng.integers(1, 8)):
            scale = rng.random() * 4 if rng.random() < 0.6 else 0.03  # some paths of near-duplicate points
            points = np.cumsum(rng.normal(size=(rng.integers(2, 30), 2)) * scale, axis=0)
            closed = bool(rng.random() < 0.5)
            points = np.vstack([points, points[:1]]) if closed else points
            paths.append(ToolPath(PERIMETER, points, closed, order=int(rng.integers(0, 3))))
        got, want = split_paths(paths, field, frame, 0.2, 0.9), _reference_split(paths, field, frame, 0.2, 0.9)
        assert [b for b, _ in got] == [b for b, _ in want]
        for (_, a), (_, b) in zip(got, want, strict=True):
            assert a.points.shape == b.points.shape and np.array_equal(a.points, b.points)
            assert (a.kind, a.closed, a.order) == (b.kind, b.closed, b.order)


def _reference_contours(sdf, level, frame, tolerance, min_length):
    """Loop by loop: orient (probe left of the longest step), simplify, drop short loops."""
    out = []
    for line in iso_lines(sdf, level):
        loop = frame.to_mm(line)
        steps = np.diff(loop, axis=0)
        i = int(np.argmax(np.einsum("ij,ij->i", steps, steps)))
        normal = np.array([-steps[i, 1], steps[i, 0]]) / max(float(np.linalg.norm(steps[i])), 1e-12)
        probe = (loop[i] + loop[i + 1]) / 2 + normal * 0.25 * min(frame.pitch)
        loop = loop if bilinear(sdf, frame, probe[None, :])[0] < level else loop[::-1].copy()
        coords = shapely.get_coordinates(shapely.simplify(shapely.linearrings(loop), tolerance,
                                                          preserve_topology=True))
        if len(coords) >= 4 and float(np.linalg.norm(np.diff(coords, axis=0), axis=1).sum()) >= min_length:
            out.append(coords)
    return out


def test_contours_of_a_layer_equal_loop_by_loop_contours():
    rng = np.random.default_rng(4)
    frame = LayerFrame((-20.0, -15.0), (0.3, 0.3), (100, 140))
    y, x = np.mgrid[0:100, 0:140] * 0.3 + np.array([-15.0, -20.0])[:, None, None]
    for _ in range(20):
        blobs = [np.hypot(x - cx, y - cy) - r for cx, cy, r in zip(rng.uniform(-15, 15, 6), rng.uniform(-10, 10, 6),
                                                                    rng.uniform(0.5, 6, 6), strict=True)]
        sdf = np.minimum.reduce(blobs).astype(np.float32)
        for level in (0.0, -0.225, -0.6, 1.5):
            got, want = contours(sdf, level, frame, 0.02, 0.9), _reference_contours(sdf, level, frame, 0.02, 0.9)
            assert len(got) == len(want) and all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))


def test_weighted_medians_of_a_layer_equal_each_paths_own():
    rng = np.random.default_rng(5)
    for _ in range(100):
        moves = []
        for _ in range(rng.integers(1, 50)):
            n = int(rng.integers(0, 12))
            requests = np.round(rng.random(n) * 4, int(rng.integers(0, 3))) + 210  # many equal requests
            lengths = np.full(n, 0.5) if rng.random() < 0.2 else rng.random(n) * rng.choice([0.01, 1, 5])
            moves.append(PathMoves(None, None, lengths, requests, np.ones(n), np.zeros((n, 0)), 0.0))
        got = path_medians(moves, LayerArrays.of(moves))
        for value, m in zip(got.tolist(), moves, strict=True):
            if not len(m.length):
                assert np.isnan(value)
                continue
            order = np.argsort(m.temperature)
            cumulative = np.cumsum(m.length[order] + 1e-12)
            assert value == m.temperature[order][np.searchsorted(cumulative, cumulative[-1] / 2)]


def test_the_m104_walk_equals_the_entry_by_entry_loop():
    rng = np.random.default_rng(6)
    for _ in range(50):
        n = int(rng.integers(1, 3000))
        start = np.cumsum(rng.random(n) * rng.choice([0.05, 1.0, 4.0]))
        goal = np.round(210 + np.cumsum(rng.normal(size=n) * 0.3), 1)
        now = goal + rng.choice([0.0, 0.01, 0.5], n)
        model = NozzleModel(3.0, 4.0, 180, 260, step=1.0, interval=5.0, target=float(goal[0]), since_command=2.0)
        want, last, last_time = {}, model.target, -model.since_command
        for i, (value, request, t) in enumerate(zip(goal.tolist(), now.tolist(), start.tolist(), strict=True)):
            change = abs(value - last)
            if t - last_time < model.interval - 1e-9:
                continue
            if change >= model.step - 1e-9 or (change >= 0.1 - 1e-9 and abs(value - request) < SETTLED):
                want[i], last, last_time = value, value, t
        assert model._issue(goal, now, start) == want


def test_nearest_neighbour_is_the_same_with_and_without_the_distance_table(monkeypatch):
    rng = np.random.default_rng(7)
    paths = []
    for _ in range(90):
        a = rng.random(2) * 100
        if rng.random() < 0.3:
            ring = a + np.array([[0, 0], [3, 0], [3, 2], [0, 2], [0, 0]], float)
            paths.append(ToolPath(PERIMETER, ring, True))
        else:
            paths.append(ToolPath(SOLID_INFILL, np.vstack([a, a + rng.normal(size=2) * 5]), False))
    paths.append(ToolPath(SOLID_INFILL, paths[-1].points.copy(), False))  # a tie
    with_table = ordering.order_layer(paths, np.zeros(2), "nearest", improve=False, by_feature=False)
    monkeypatch.setattr(ordering, "PRECOMPUTED", 0)
    without = ordering.order_layer(paths, np.zeros(2), "nearest", improve=False, by_feature=False)
    assert len(with_table) == len(without) == len(paths)
    assert all(np.array_equal(a.points, b.points) for a, b in zip(with_table, without, strict=True))


def test_planning_ahead_keeps_order_raises_in_place_and_stops_early():
    def slow_square(i):
        time.sleep(0.001 * (i % 3))
        if i == 7:
            raise ValueError("layer 7")
        return i * i

    got = []
    with pytest.raises(ValueError, match="layer 7"):
        for value in planned_ahead(range(20), slow_square):
            got.append(value)
    assert got == [i * i for i in range(7)]
    seen = []

    def record(i):
        seen.append(i)
        return i

    for value in planned_ahead(iter(range(1000)), record, depth=2):
        if value == 3:
            break
    time.sleep(0.3)
    assert len(seen) <= 3 + 2 + 2 and not any(t.name == "wfab-mex-plan" for t in threading.enumerate())
