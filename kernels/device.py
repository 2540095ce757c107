"""Device choice, in one place: ``auto``/None picks CUDA when present, else the CPU."""

from __future__ import annotations

import os
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager

import warp as wp

from wfab.errors import PlanError

wp.config.quiet = True
_INIT_LOCK = threading.Lock()
_INITIALISED = False
_DRIVER_MISSING = "Could not find or load the NVIDIA CUDA driver"


def init_warp() -> None:
    """Initialise Warp once per process (quietly: no CUDA-driver warning on a CPU-only machine)."""
    global _INITIALISED
    with _INIT_LOCK:
        if not _INITIALISED:
            with _without_driver_warning():
                wp.init()
            _INITIALISED = True


@contextmanager
def _without_driver_warning() -> Iterator[None]:
    """Drop the native "Could not find or load the NVIDIA CUDA driver" line Warp prints on every CPU-only
    machine (fd 2 is captured for the duration); any other output is passed on. ``WFAB_WARP_VERBOSE=1`` keeps all."""
    if os.environ.get("WFAB_WARP_VERBOSE"):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as capture:
        os.dup2(capture.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            capture.seek(0)
            lines = capture.read().decode(errors="replace").splitlines(keepends=True)
            kept = "".join(line for line in lines if _DRIVER_MISSING not in line)
            if kept:
                sys.stderr.write(kept)
                sys.stderr.flush()


def default_device() -> str:
    """``cuda:0`` when CUDA is available, else ``cpu``."""
    init_warp()
    return "cuda:0" if wp.is_cuda_available() else "cpu"


def resolve_device(device: str | None) -> str:
    """A Warp device name for a user's choice (``None``/``auto``/``cpu``/``cuda``/``cuda:N``).

    Raises:
        PlanError: CUDA was asked for where there is none, or the name is not a device.
    """
    if device in (None, "auto"):
        return default_device()
    name = str(device)
    if name == "cpu":
        return name
    if name == "cuda" or name.startswith("cuda:"):
        init_warp()
        if not wp.is_cuda_available():
            raise PlanError(f"device {name!r} was asked for but no CUDA device is available here", "device",
                            "use --device cpu (or auto), or run on a machine with an NVIDIA GPU and driver")
        name = "cuda:0" if name == "cuda" else name
        if name not in {d.alias for d in wp.get_cuda_devices()}:
            raise PlanError(f"no CUDA device {name!r}", "device",
                            f"devices here: {', '.join(d.alias for d in wp.get_cuda_devices())}")
        return name
    raise PlanError(f"unknown device {name!r}", "device", "use cpu, cuda, cuda:N or auto")
