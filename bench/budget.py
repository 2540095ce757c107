"""Per-stage budget printing shared by the bench scripts: wall and thread seconds per stage, process CPU
seconds, samples/s, bytes written, peak RSS and the machine's load average beside every figure.

``Run`` wraps one measured job: it reads the process (and children's) CPU time and the load average at both
ends, so a figure taken while other work shares the cores can be told apart from a clean one.
"""

from __future__ import annotations

import os
import resource
import time
from pathlib import Path


def cpu_seconds() -> float:
    """User + system seconds of this process and its waited-for children."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def peak_rss_mib() -> float:
    """Peak resident memory of this process or its largest child, MiB."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return max(own, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024


def folder_bytes(folder: str | Path) -> int:
    """Bytes of the files under ``folder``."""
    return sum(path.stat().st_size for path in Path(folder).rglob("*") if path.is_file())


def load_average() -> str:
    """The 1-minute load average and the core count, e.g. ``load 1.93/2``."""
    return f"load {os.getloadavg()[0]:.2f}/{os.cpu_count()}"


class Run:
    """Measures one job: ``with Run() as run: ...``, then ``run.wall``, ``run.cpu``, ``run.loads``."""

    def __enter__(self) -> Run:
        self.loads = [load_average()]
        self._wall, self._cpu = time.perf_counter(), cpu_seconds()
        return self

    def __exit__(self, *exc) -> None:
        self.wall = time.perf_counter() - self._wall
        self.cpu = cpu_seconds() - self._cpu
        self.loads.append(load_average())

    def summary(self, samples: int, written: int | None = None) -> str:
        """One line: wall, process CPU seconds, samples/s, bytes written, peak RSS and load before/after."""
        parts = [f"wall {self.wall:7.2f} s", f"cpu {self.cpu:7.2f} s",
                 f"{samples / max(self.wall, 1e-9) / 1e6:7.1f} M samples/s"]
        if written is not None:
            parts.append(f"written {written / 1e6:.1f} MB")
        parts += [f"peak RSS {peak_rss_mib():.0f} MiB", " -> ".join(self.loads)]
        return "  ".join(parts)


def stage_table(timings: dict[str, float]) -> str:
    """Stage timings as aligned ``name seconds`` pairs (``_thread_s`` summed over threads, ``_s`` wall)."""
    return "  ".join(f"{name} {seconds:.2f}" for name, seconds in timings.items())
