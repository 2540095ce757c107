"""Progress reporting: one signature ``progress(stage, fraction)`` for every long job.

:class:`ProgressDisplay` draws a rich progress bar (stage, fraction, ETA) on a terminal. On a pipe or a log
file it prints a line when a stage starts, every 10 %, when it ends, and at least every ``heartbeat_s``
seconds while a stage runs (a heartbeat thread), so a long first slab (kernel compile, mesh BVH) never
looks like a hang. The ETA is elapsed / fraction × (1 − fraction), measured from the stage's start; it
is shown only once some fraction is done ("ETA --" before).
"""

from __future__ import annotations

import sys
import threading
import time


class ProgressDisplay:
    """Context manager and callable ``(stage, fraction)`` that shows progress with an ETA."""

    def __init__(self, enabled: bool = True, heartbeat_s: float = 5.0, stream=None):
        self.enabled = enabled
        self.heartbeat_s = heartbeat_s
        self.stream = stream or sys.stderr
        self._bar = None
        self._tasks: dict[str, int] = {}
        self._last: dict[str, float] = {}
        self._started: dict[str, float] = {}
        self._current: tuple[str, float] | None = None
        self._printed_at = time.perf_counter()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> ProgressDisplay:
        if not self.enabled:
            return self
        if self.stream.isatty():
            from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeRemainingColumn

            self._bar = Progress(TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(),
                                 TimeRemainingColumn(), transient=False)
            self._bar.start()
        elif self.heartbeat_s > 0:
            self._thread = threading.Thread(target=self._beat, name="wfab-progress", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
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
        with self._lock:
            now = time.perf_counter()
            self._started.setdefault(stage, now)
            self._current = (stage, fraction)
            last = self._last.get(stage)
            if last is None or fraction - last >= 0.1 or (fraction >= 1.0 > last):
                self._last[stage] = fraction
                self._print(stage, fraction, now)

    def _line(self, stage: str, fraction: float, now: float, beat: bool) -> str:
        elapsed = now - self._started[stage]
        if fraction <= 0.0:
            return f"[{stage}]   0.0 %  {elapsed:6.1f} s  ETA --" if beat else f"[{stage}] started"
        if fraction >= 1.0:
            return f"[{stage}] done in {elapsed:.1f} s"
        eta = elapsed / fraction * (1 - fraction)
        return f"[{stage}] {fraction * 100:5.1f} %  {elapsed:6.1f} s  ETA {eta:6.1f} s"

    def _print(self, stage: str, fraction: float, now: float, beat: bool = False) -> None:
        print(self._line(stage, fraction, now, beat), file=self.stream, flush=True)
        self._printed_at = now

    def _beat(self) -> None:
        while not self._stop.wait(min(1.0, self.heartbeat_s)):
            with self._lock:
                now = time.perf_counter()
                if self._current and now - self._printed_at >= self.heartbeat_s and self._current[1] < 1.0:
                    self._print(*self._current, now, beat=True)
