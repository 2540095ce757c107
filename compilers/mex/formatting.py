"""G-code move lines formatted for a whole layer at once, byte for byte as Python's ``%.Nf`` writes them.

A layer has tens of thousands of ``G1 X… Y… E…`` lines; formatting them one by one in Python costs about a
microsecond each. Here every line gets the same columns of one byte matrix, the digits come from
arithmetic on numpy arrays, and the unused columns (leading zeros, an absent feed) are dropped at the end.
A value is rounded to ``N`` decimals from ``value * 10**N``; Python rounds the exact binary value (half to
even), which the product may misstate only within a few ulps of a half: such values, negative ones
(``-0.000``), non-finite and large ones are formatted by Python instead, so every line is exactly what
``f"{value:.Nf}"`` gives.
"""

from __future__ import annotations

import numpy as np

LIMIT = 1e12  # |value * 10**N| at or beyond this is left to Python (digits by float arithmetic stay exact)
HALF_GUARD = 1e-12  # relative distance from a half within which the rounding is left to Python
ZERO = ord("0")
FEW = 64  # fewer lines than this are formatted by Python (the byte matrix has a fixed cost)


def move_lines(x: np.ndarray, y: np.ndarray, e: np.ndarray, feed: np.ndarray,
               show_feed: np.ndarray) -> tuple[str, np.ndarray]:
    """``G1 X{x:.3f} Y{y:.3f} E{e:.5f}`` (plus `` F{feed}`` where ``show_feed``), each ending in a newline, as
    one text and the offset of every line in it (n + 1 offsets: line ``i`` is ``text[at[i]:at[i + 1]]``)."""
    values = [(np.asarray(v, np.float64), d) for v, d in ((x, 3), (y, 3), (e, 5))]
    feed, show_feed = np.asarray(feed, np.float64), np.asarray(show_feed, bool)
    exact = np.logical_and.reduce([_exact(v, d) for v, d in values]) & (feed >= 0) & (feed < LIMIT)
    if len(x) < FEW or not exact.all():  # (not exact: a coordinate off the bed, or within ulps of a half)
        return python_move_lines(x, y, e, feed, show_feed)
    return _laid_out([(b"G1 X", values[0]), (b" Y", values[1]), (b" E", values[2])], (b" F", feed, show_feed))


def python_move_lines(x, y, e, feed, show_feed) -> tuple[str, np.ndarray]:
    """:func:`move_lines` one line at a time, by Python's own formatting."""
    lines = [f"G1 X{a:.3f} Y{b:.3f} E{c:.5f}" + (f" F{int(f)}" if s else "") + "\n" for a, b, c, f, s in
             zip(np.asarray(x).tolist(), np.asarray(y).tolist(), np.asarray(e).tolist(), np.asarray(feed).tolist(),
                 np.asarray(show_feed).tolist(), strict=True)]
    return "".join(lines), np.concatenate([[0], np.cumsum([len(line) for line in lines])]).astype(np.int64)


def travel_lines(x: np.ndarray, y: np.ndarray, suffix: str) -> tuple[str, np.ndarray]:
    """``G0 X{x:.3f} Y{y:.3f}{suffix}`` lines, as :func:`move_lines` gives them."""
    values = [(np.asarray(x, np.float64), 3), (np.asarray(y, np.float64), 3)]
    if len(values[0][0]) < FEW or not (_exact(*values[0]) & _exact(*values[1])).all():
        lines = [f"G0 X{a:.3f} Y{b:.3f}{suffix}\n" for a, b in zip(x.tolist(), y.tolist(), strict=True)]
        return "".join(lines), np.concatenate([[0], np.cumsum([len(line) for line in lines])]).astype(np.int64)
    return _laid_out([(b"G0 X", values[0]), (b" Y", values[1])], None, suffix.encode("ascii"))


def _laid_out(fields, optional, suffix: bytes = b"") -> tuple[str, np.ndarray]:
    """Lines of ``prefix`` + fixed-point value fields, an optional integer field and ``suffix``."""
    n = len(fields[0][1][0])
    if n == 0:
        return "", np.zeros(1, np.int64)
    units = [_units(v, d) for _, (v, d) in fields]
    widths = [_width(u) for u in units]
    feed_width = _width(np.where(optional[2], optional[1], 0.0)) if optional is not None else 0
    total = sum(len(p) + w + 1 + d for (p, (_, d)), w in zip(fields, widths, strict=True)) + len(suffix) + 1
    total += 2 + feed_width if optional is not None else 0
    chars = np.zeros((total, n), np.uint8)  # one row per column of the lines: rows are written whole
    keep = np.ones((total, n), bool)
    col = 0
    for (prefix, (_, d)), u, w in zip(fields, units, widths, strict=True):
        col = _literal(chars, col, prefix)
        whole = np.floor(u / 10.0 ** d)
        col = _digits(chars, keep, col, whole, w, np.ones(n, bool))
        col = _literal(chars, col, b".")
        col = _digits(chars, keep, col, u - whole * 10.0 ** d, d, None)
    if optional is not None:
        prefix, value, shown = optional
        keep[col:col + len(prefix)] = shown
        col = _literal(chars, col, prefix)
        col = _digits(chars, keep, col, value, feed_width, shown)
    col = _literal(chars, col, suffix + b"\n")
    at = np.concatenate([[0], np.cumsum(keep.sum(axis=0))]).astype(np.int64)
    return chars.T[keep.T].tobytes().decode("ascii"), at


def _units(values: np.ndarray, decimals: int) -> np.ndarray:
    """``values`` in units of the last decimal, rounded (rows that are not exact hold 0)."""
    scaled = values * 10.0 ** decimals
    with np.errstate(invalid="ignore"):
        usable = np.isfinite(scaled) & (scaled >= 0) & (scaled < LIMIT)
    return np.rint(np.where(usable, scaled, 0.0))


def _exact(values: np.ndarray, decimals: int) -> np.ndarray:
    """Where the rounding of ``values * 10**decimals`` to an integer is certainly Python's."""
    scaled = values * 10.0 ** decimals
    with np.errstate(invalid="ignore"):
        usable = np.isfinite(scaled) & (scaled >= 0) & (scaled < LIMIT)
        safe = np.where(usable, scaled, 0.0)
        distance = np.abs(safe - np.floor(safe) - 0.5)
    return usable & (distance > HALF_GUARD * np.maximum(safe, 1.0))


def _width(units: np.ndarray) -> int:
    """Digits of the largest integer part (at least 1)."""
    top = float(units.max()) if len(units) else 0.0
    return max(1, len(str(int(min(top, LIMIT)))))


def _literal(chars: np.ndarray, col: int, text: bytes) -> int:
    chars[col:col + len(text)] = np.frombuffer(text, np.uint8)[:, None]
    return col + len(text)


def _digits(chars: np.ndarray, keep: np.ndarray, col: int, whole: np.ndarray, width: int,
            shown: np.ndarray | None) -> int:
    """Write non-negative integers (floats holding integers) right-aligned into ``width`` columns; with
    ``shown`` (rows where the number appears) leading zeros are dropped (0 keeps one digit), else every
    column is kept (zero-padded decimals)."""
    rest = whole
    for j in range(width - 1, -1, -1):
        quotient = np.floor(rest / 10.0)
        chars[col + j] = (rest - 10.0 * quotient + ZERO).astype(np.uint8)
        if shown is not None:
            keep[col + j] = shown & ((j == width - 1) | (whole >= 10.0 ** (width - 1 - j)))
        rest = quotient
    return col + width
