"""Kernels loaded once per device, on the CPU possibly in the background: a job can start compiling the
kernels it will launch before it needs them (while it imports, reads files or runs other kernels), and
the launch then waits for that compile instead of starting a second one.

Warp compiles distinct modules in parallel (its native compile runs without the GIL), so two kernels
started here compile on two cores at once. CUDA kernels load in the calling thread, where the device's
context is, as Warp would on the first launch.
"""

from __future__ import annotations

import threading
from concurrent.futures import Future

import warp as wp

_LOCK = threading.Lock()
_LOADS: dict[tuple[int, str], tuple[object, Future]] = {}  # the kernel kept with its load, so ids stay its


def _device_name(device) -> str:
    return device if isinstance(device, str) else wp.get_device(device).alias


def start_loading(kernel, device, background: bool = True) -> Future:
    """Compile (or load from Warp's cache) ``kernel``'s module for ``device``, once per process.

    Returns a future of the kernel; on the CPU with ``background`` the compile runs in a thread of its own.
    """
    name = _device_name(device)
    key = (id(kernel), name)
    with _LOCK:
        entry = _LOADS.get(key)
        if entry is not None:
            return entry[1]
        future: Future = Future()
        _LOADS[key] = (kernel, future)
    if background and name == "cpu":
        threading.Thread(target=_load_into, args=(future, kernel, name), name=f"wfab-load-{kernel.key}",
                         daemon=True).start()
    else:
        _load_into(future, kernel, name)
    return future


def loaded(kernel, device):
    """``kernel``, loaded on ``device`` (waiting for a load under way, or loading it here)."""
    return start_loading(kernel, device, background=False).result()


def _load_into(future: Future, kernel, device: str) -> None:
    try:
        wp.load_module(kernel.module, device=device)
    except BaseException as error:  # handed to the thread that launches the kernel
        future.set_exception(error)
    else:
        future.set_result(kernel)
