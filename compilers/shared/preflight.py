"""Pre-flight checks every target runs in ``plan`` (before any heavy work): disk, Warp limits, build volume.

Each raises :class:`~wfab.errors.PlanError` naming what does not fit, by how much, and a hint.
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from wfab.errors import PlanError
from wfab.kernels.grid import Grid


def nearest_existing(path: str | Path) -> Path:
    """``path`` or its nearest parent that exists."""
    probe = Path(path).absolute()
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    return probe


def check_free_space(path: str | Path, needed_bytes: int) -> int:
    """Check the disk holding ``path`` (or its nearest existing parent) has ``needed_bytes`` free.

    Returns:
        The free bytes.
    """
    probe = nearest_existing(path)
    free = shutil.disk_usage(probe).free
    if free < needed_bytes:
        raise PlanError(f"the output needs {_size(needed_bytes)} but only {_size(free)} is free on {probe}",
                        str(path), "free disk space, write elsewhere or use a coarser voxel size")
    return free


def check_build_volume(size_mm: Sequence[float], volume_mm: Sequence[float], machine: str, where: str) -> None:
    """Check a body of ``size_mm`` (x, y, z) fits a tray/bed of ``volume_mm``; names the overflow per axis."""
    size, volume = np.asarray(size_mm, float), np.asarray(volume_mm, float)
    over = size - volume
    if np.any(over > 1e-6):
        axes = ", ".join(f"{axis} by {value:.2f} mm" for axis, value in zip("xyz", over, strict=False) if value > 1e-6)
        raise PlanError(f"the design's box {size.round(2).tolist()} mm does not fit the {machine} build volume "
                        f"{volume.round(2).tolist()} mm (over in {axes})", where,
                        "scale the design down, rotate it or split it")


def check_grid(grid: Grid, where: str, volume_mm: Sequence[float] | None = None, machine: str = "") -> None:
    """Warp limits and, when given, the build volume, for a voxel grid."""
    grid.check_warp_limits(where)
    if volume_mm is not None:
        check_build_volume(grid.size_mm, volume_mm, machine, where)


def _size(count: int) -> str:
    return f"{count / 1e9:.2f} GB" if count >= 1e9 else f"{count / 1e6:.1f} MB"
