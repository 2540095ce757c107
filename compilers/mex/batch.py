"""Per-path figures from a layer's concatenated per-move arrays, equal to the bit to ``path_values.sum()``.

The report adds each path's sum to its totals; numpy sums arrays of 8 or more elements pairwise, so a
segmented sum (``np.add.reduceat``, sequential) would not give the same doubles. Short paths (the most)
are summed here column by column, in order, as numpy sums them; longer ones by numpy itself.
"""

from __future__ import annotations

import numpy as np

SEQUENTIAL = 8  # numpy sums fewer elements than this one after the other


def path_sums(values: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``[values[a:b].sum() for each path]`` for consecutive paths of ``counts`` elements."""
    counts = np.asarray(counts, np.int64)
    firsts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    out = np.zeros(len(counts))
    short = np.flatnonzero((counts > 0) & (counts < SEQUENTIAL))
    if len(short):
        total = values[firsts[short]].astype(np.float64)
        for k in range(1, SEQUENTIAL - 1):
            more = counts[short] > k
            total[more] += values[firsts[short][more] + k]
        out[short] = total
    for i in np.flatnonzero(counts >= SEQUENTIAL).tolist():
        out[i] = values[firsts[i]:firsts[i] + counts[i]].sum()
    return out


def accumulate(total: float, sums: np.ndarray) -> float:
    """``total`` plus each of ``sums`` in turn (as ``total += s`` in a loop)."""
    for value in sums.tolist():
        total += value
    return total
