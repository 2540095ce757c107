"""The CPU error-diffusion scan on several threads, with the labels of the one-thread scan, byte for byte.

Each layer is scanned by the kernel of :mod:`diffusion_scan` in bands of rows; layer ``lz`` goes to thread
``lz % threads``. A band of a layer runs once what it reads from the layer below is final, so every voxel sees
the integers the one-thread scan gives it, in the same order (what is computed does not depend on timing):

- Scan row r of a layer reads the downward error of rows r and r + 1 of the layer below (the push-down fused
  into the scan) and its depth-in-body column counters, and overwrites row r's downward error after the layer
  below has read it. So rows ``[r0, r1)`` may run once the layer below has finished its rows up to r1
  (:func:`rows_needed`): the layer follows the one below. Its first band waits one band longer than it
  must, so the follower stays one to two bands behind and seldom waits again (each wait is a thread
  wake-up, slow on a loaded machine).
- Only layers scanned in the same row order can follow: the row order flips every second layer (y reversed
  when ``z & 2``), so layers go in pairs, a pair's second layer one band behind its first, and the next pair
  starts when the second has finished. Two threads do nearly twice the work of one; more cannot help.
- A layer may follow only when no row carry can be pending at its start (:func:`following_layers`, from the
  inside mask alone): the layer below has inside voxels (it spreads every carry that came to it) and none of
  them is uncovered (error sent down with no inside target above would go to a row carry, which moves along
  the whole layer before the next layer starts). Other layers wait for the layer below to finish.
- Each thread keeps the error in flight of its layer in its own ring of four rows; the downward error, depth
  and carries are shared (the order above keeps their readers and writers apart).

On CUDA the wavefront schedule of :mod:`error_diffusion` is used instead.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

MAX_USEFUL_THREADS = 2
"""At most two layers are scanned at once (the row order flips every second layer)."""


def following_layers(inside: np.ndarray, z0: int) -> np.ndarray:
    """(nz,) bool per slab layer: whether it may follow the layer below (same row order, no row carry possible
    at its start). A slab's first layer never follows (the slab before it has finished)."""
    nz = inside.shape[0]
    follows = np.zeros(nz, bool)
    for lz in range(1, nz):
        z = z0 + lz
        if (z >> 1) & 1 != ((z - 1) >> 1) & 1:
            continue
        below, here = inside[lz - 1], inside[lz]
        follows[lz] = bool(below.any()) and not uncovered_below(below, here)
    return follows


def uncovered_below(below: np.ndarray, here: np.ndarray) -> bool:
    """Whether an inside (non-zero) voxel of ``below`` has no inside voxel in its plus stencil (centre and the
    four sides) in the layer above, ``here``."""
    if not np.greater(below, here).any():  # the usual case, one pass: every voxel below is covered from above
        return False
    below, here = below != 0, here != 0
    covered = here.copy()
    covered[1:] |= here[:-1]
    covered[:-1] |= here[1:]
    covered[:, 1:] |= here[:, :-1]
    covered[:, :-1] |= here[:, 1:]
    return bool((below & ~covered).any())


def rows_needed(r1: int, ny: int) -> int:
    """Rows of the layer below that must be finished before a following layer scans its rows up to ``r1``
    (exclusive): rows r and r + 1 below feed row r."""
    return min(r1 + 1, ny)


def bands(ny: int, band_rows: int, follows: bool) -> list[tuple[int, int]]:
    """Row bands ``[r0, r1)`` of a layer. A following layer's bands end one row earlier than a leading layer's,
    so each waits for exactly one band of the layer below."""
    edges = list(range(band_rows - 1 if follows and band_rows > 1 else band_rows, ny, band_rows))
    edges = [0, *edges, ny]
    return list(zip(edges[:-1], edges[1:], strict=True))


@dataclass(frozen=True)
class Band:
    """Scan rows ``[r0, r1)`` of slab layer ``layer`` once the layer below has finished ``rows_below`` rows;
    ``carries`` 0 where no row carry can be pending at the layer's start."""

    layer: int
    r0: int
    r1: int
    carries: int
    rows_below: int


class LayerPipeline:
    """Runs ``scan(layer, r0, r1, carries, thread)`` for every band of every layer of a slab on ``threads``
    threads, each band once its rows of the layer below are done (:func:`rows_needed`); ``thread`` is the
    index of the thread (of its ring of error in flight), 0 the calling thread. :meth:`run` returns the CPU
    seconds of the other threads.
    """

    def __init__(self, scan: Callable[[int, int, int, int, int], None], threads: int, band_rows: int):
        self.scan, self.threads, self.band_rows = scan, max(1, int(threads)), max(1, int(band_rows))

    def work(self, inside: np.ndarray, z0: int) -> list[list[Band]]:
        """Each thread's bands of the slab whose inside mask is ``inside`` (nz, ny, nx) and first global layer
        ``z0``, in order (layer lz on thread lz % threads)."""
        follows, ny = following_layers(inside, z0), inside.shape[1]
        queues: list[list[Band]] = [[] for _ in range(min(self.threads, len(follows)))]
        for lz, following in enumerate(bool(f) for f in follows):
            for r0, r1 in bands(ny, self.band_rows, following):
                below = 0 if lz == 0 else rows_needed(r1, ny) if following else ny
                if following and r0 == 0:  # start a band later than needed: slack, so it seldom waits again
                    below = min(below + self.band_rows, ny)
                queues[lz % len(queues)].append(Band(lz, r0, r1, 0 if following else 1, below))
        return queues

    def run(self, inside: np.ndarray, z0: int) -> float:
        """Scans every band of the slab (see :meth:`work`) on the threads; the helper threads' CPU seconds."""
        queues = self.work(inside, z0)
        self._done = [0] * inside.shape[0]  # rows finished per layer
        self._failed: BaseException | None = None
        self._ready = threading.Condition()
        self._helper_seconds = 0.0
        workers = [threading.Thread(target=self._work, args=(t, queues[t]), name=f"wfab-diffusion-{t}")
                   for t in range(1, len(queues))]
        try:
            for worker in workers:
                worker.start()
            self._work(0, queues[0])
            for worker in workers:
                worker.join()
        except BaseException as error:  # Ctrl-C at any moment of this thread: the helpers must not wait on
            self._fail(error)           # a band it will never scan (they would keep the process from ending)
            for worker in workers:
                if worker.is_alive():
                    worker.join()
            raise
        if self._failed is not None:
            raise self._failed
        return self._helper_seconds

    def _fail(self, error: BaseException) -> None:
        with self._ready:
            self._failed = self._failed or error
            self._ready.notify_all()

    def _work(self, thread: int, queue: list[Band]) -> None:
        tick = time.thread_time() if thread else 0.0
        try:
            for band in queue:
                if band.layer > 0 and not self._wait(band.layer - 1, band.rows_below):
                    return
                self.scan(band.layer, band.r0, band.r1, band.carries, thread)
                with self._ready:
                    self._done[band.layer] = band.r1
                    self._ready.notify_all()
        except BaseException as error:  # noqa: BLE001 (re-raised by run on the calling thread)
            self._fail(error)
        finally:
            if thread:
                with self._ready:
                    self._helper_seconds += time.thread_time() - tick

    def _wait(self, layer: int, rows: int) -> bool:
        """Waits until ``layer`` has finished ``rows`` rows; False when another thread failed."""
        with self._ready:
            self._ready.wait_for(lambda: self._failed is not None or self._done[layer] >= rows)
            return self._failed is None
