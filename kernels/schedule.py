"""The slab scheduler every target uses: independent slabs of layers, delivered in layer order.

On the CPU, slabs run on a thread pool (Warp's CPU launches release the GIL) with a bounded number in
flight, so memory stays bounded at any print size; on CUDA they run one after another on the device's
stream (the kernel is rarely the bottleneck there). Progress is reported as ``progress(stage, fraction)``
when each slab is delivered; on any exception (Ctrl-C included) pending slabs are cancelled.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TypeVar

from wfab.errors import PlanError

T = TypeVar("T")
Progress = Callable[[str, float], None]


def _silent(stage: str, fraction: float) -> None:
    """Progress that goes nowhere."""


@dataclass(frozen=True)
class SlabPlan:
    """Layers ``[first, layers)`` cut into slabs of ``slab_layers`` (the last may be shorter)."""

    layers: int
    slab_layers: int
    first: int = 0

    @classmethod
    def from_budget(cls, layers: int, bytes_per_layer: int, budget_bytes: int, multiple: int = 1,
                    layers_cap: int | None = None) -> SlabPlan:
        """Slabs whose outputs stay within ``budget_bytes``, a multiple of ``multiple`` layers."""
        per_slab = budget_bytes // max(1, bytes_per_layer) // multiple * multiple
        cap = layers_cap if layers_cap is not None else -(-layers // multiple) * multiple
        return cls(layers, int(min(max(multiple, per_slab), max(cap, multiple))))

    @property
    def starts(self) -> list[int]:
        return list(range(self.first, self.layers, self.slab_layers))

    def window(self, k0: int, k1: int, multiple: int = 1) -> SlabPlan:
        """Slabs of the same size over layers ``[k0, k1)`` only (the first starts at ``k0``, a multiple of
        ``multiple``)."""
        if not self.first <= k0 <= k1 <= self.layers or k0 % multiple:
            raise PlanError(f"layers [{k0}, {k1}) are not a z-range of {self} starting on a multiple of {multiple}",
                            "SlabPlan.window", f"split jobs at multiples of {multiple} layers within the grid")
        return SlabPlan(k1, self.slab_layers, k0)

    def extent(self, z0: int) -> int:
        """How many layers the slab starting at ``z0`` holds."""
        return min(self.slab_layers, self.layers - z0)

    def __len__(self) -> int:
        return len(self.starts)


def split_layers(layers: int, parts: int, multiple: int) -> list[tuple[int, int]]:
    """Layers ``[0, layers)`` as at most ``parts`` z-ranges ``[k0, k1)`` in order, each starting on a
    multiple of ``multiple`` layers (so windows of that many layers never straddle two ranges)."""
    blocks = -(-layers // multiple)
    parts = max(1, min(parts, blocks))
    edges = [min(layers, (blocks * index // parts) * multiple) for index in range(parts + 1)]
    return [(k0, k1) for k0, k1 in zip(edges, edges[1:], strict=False) if k1 > k0]


def run_slabs(plan: SlabPlan, run: Callable[[int, int], T], device: str = "cpu", workers: int | None = None,
              progress: Progress | None = None, stage: str = "sample") -> Iterator[T]:
    """Yield ``run(z0, nz)`` for every slab of ``plan`` in layer order.

    Args:
        plan: The slabs.
        run: Evaluates one slab (thread-safe on the CPU).
        device: ``cpu`` runs slabs on a pool of ``workers`` threads (default: every core), at most
            ``workers + 1`` in flight; other devices run them in order.
        progress: Told ``(stage, fraction of slabs delivered)``.
        stage: The stage name for progress.
    """
    progress = progress or _silent
    starts, total = plan.starts, max(1, len(plan))
    if device != "cpu":
        for index, z0 in enumerate(starts):
            yield run(z0, plan.extent(z0))
            progress(stage, (index + 1) / total)
        return
    workers = workers or os.cpu_count() or 1
    with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="wfab-slab") as pool:
        pending: deque = deque()
        delivered = 0
        try:
            for z0 in starts:
                pending.append(pool.submit(run, z0, plan.extent(z0)))
                if len(pending) > workers:
                    yield pending.popleft().result()
                    delivered += 1
                    progress(stage, delivered / total)
            while pending:
                yield pending.popleft().result()
                delivered += 1
                progress(stage, delivered / total)
        except BaseException:
            for job in pending:
                job.cancel()
            raise
