"""Warp's CPU compiler with its precompiled header kept between processes.

Warp's CPU compiler (its embedded Clang) parses ``builtin.h`` into a precompiled header before the first
module it compiles, about 4 s of one core, and keeps it in a temporary folder per thread that goes with
the process. Every wfab process that compiled a kernel paid for it again, and once more for every thread
that compiled one (a slab worker compiling a mesh kernel while the main thread compiled the design).

:func:`keep_precompiled_header` points the compiler at one folder inside Warp's kernel cache instead,
named by the Warp version and its native headers, so the header is built once per machine and reused by
every later process and thread. Nothing in the compiled code depends on where the header was parsed: the
kernels, and so every output byte, are the same. Clang checks the header against the files it was made
from and against the compile flags; a header that does not match (Warp reinstalled, another CPU) makes
Warp compile without it and delete it, and the next compile makes a new one.

Only the first thread to compile while no header exists builds it; others wait for it rather than
building the same file at the same time. ``WFAB_WARP_PCH=temp`` keeps Warp's own per-thread behaviour.
"""

from __future__ import annotations

import functools
import hashlib
import os
import threading
from pathlib import Path

import warp as wp

_LOCK = threading.Lock()
_INSTALLED = False


def header_folder() -> Path:
    """The folder for precompiled headers: in Warp's kernel cache, one per Warp build and native headers."""
    native = Path(wp.__file__).parent / "native"
    stamp = [wp.config.version, str(native)]
    for name in ("builtin.h", "tile.h", "array.h"):
        path = native / name
        if path.exists():
            info = path.stat()
            stamp.append(f"{name}:{info.st_size}:{info.st_mtime_ns}")
    key = hashlib.sha256("\n".join(stamp).encode()).hexdigest()[:16]
    return Path(wp.config.kernel_cache_dir) / f"wfab_pch_{key}"


def _has_header(folder: Path) -> bool:
    return any(folder.glob("*.pch"))


def keep_precompiled_header() -> bool:
    """Make Warp's CPU builds share one precompiled header kept in the kernel cache (after ``wp.init``).

    Returns whether it is in place (False where ``WFAB_WARP_PCH=temp``, Warp has no kernel cache folder or
    this Warp builds differently).
    """
    global _INSTALLED
    with _LOCK:
        if _INSTALLED:
            return True
        if os.environ.get("WFAB_WARP_PCH", "").lower() == "temp" or not wp.config.kernel_cache_dir:
            return False
        try:
            from warp._src import build
        except ImportError:  # another Warp layout: keep its own behaviour
            return False
        original = getattr(build, "build_cpu", None)
        if original is None or getattr(original, "_wfab_shared_pch", False):
            _INSTALLED = original is not None
            return _INSTALLED
        folder = header_folder()
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError:  # a read-only cache: Warp's temporary folders still work
            return False
        build.build_cpu = _sharing_header(original, folder)
        _INSTALLED = True
        return True


def _sharing_header(build_cpu, folder: Path):
    """``build_cpu`` compiling against the header in ``folder``; the first build without one holds a lock."""
    building = threading.Lock()

    @functools.wraps(build_cpu)
    def build(*args, **kwargs):
        if not kwargs.get("use_precompiled_headers") or not kwargs.get("pch_dir"):
            return build_cpu(*args, **kwargs)
        kwargs["pch_dir"] = str(folder)
        if not _has_header(folder):
            with building:  # the first compile makes the header; the others wait for it, then use it
                if not _has_header(folder):
                    return build_cpu(*args, **kwargs)
        return build_cpu(*args, **kwargs)

    build._wfab_shared_pch = True
    return build
