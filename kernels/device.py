"""Device choice, in one place: ``auto``/None picks CUDA when present, else the CPU."""

from __future__ import annotations

import threading

import warp as wp

from wfab.errors import PlanError
from wfab.native_output import native_stderr_without

from .compile_cache import keep_precompiled_header

wp.config.quiet = True
_INIT_LOCK = threading.Lock()
_INITIALISED = False
_DRIVER_MISSING = "Could not find or load the NVIDIA CUDA driver"


def init_warp() -> None:
    """Initialise Warp once per process (quietly: no CUDA-driver warning on a CPU-only machine)."""
    global _INITIALISED
    with _INIT_LOCK:
        if not _INITIALISED:
            with native_stderr_without(_DRIVER_MISSING):
                wp.init()
            keep_precompiled_header()
            _INITIALISED = True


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
