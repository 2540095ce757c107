"""Progress reporting: one signature ``progress(stage, fraction)`` for every long job.

:class:`ProgressDisplay` draws a rich progress bar (stage, fraction, ETA) on stderr; with a non-terminal
stderr it prints a line per stage and every 10 %.
"""

from __future__ import annotations

import sys
import time


class ProgressDisplay:
    """Context manager and callable ``(stage, fraction)`` that shows progress with an ETA."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self._bar = None
        self._tasks: dict[str, int] = {}
        self._last: dict[str, float] = {}
        self._started: dict[str, float] = {}

    def __enter__(self) -> ProgressDisplay:
        if self.enabled and sys.stderr.isatty():
            from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeRemainingColumn

            self._bar = Progress(TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(),
                                 TimeRemainingColumn(), transient=False)
            self._bar.start()
        return self

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.stop()

    def __call__(self, stage: str, fraction: float) -> None:
        if not self.enabled:
            return
        fraction = min(max(float(fraction), 0.0), 1.0)
        if self._bar is not None:
            if stage not in self._tasks:
                self._tasks[stage] = self._bar.add_task(stage, total=1.0)
            self._bar.update(self._tasks[stage], completed=fraction)
            return
        now = time.perf_counter()
        start = self._started.setdefault(stage, now)
        if stage not in self._last or fraction - self._last[stage] >= 0.1 or fraction >= 1.0 > self._last[stage]:
            self._last[stage] = fraction
            if fraction <= 0.0:
                print(f"[{stage}] started", file=sys.stderr, flush=True)
                return
            eta = (now - start) / fraction * (1 - fraction)
            print(f"[{stage}] {fraction * 100:5.1f} %  ETA {eta:6.1f} s", file=sys.stderr, flush=True)
