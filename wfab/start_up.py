"""Ctrl-C while the ``wfab`` command is still starting (importing NumPy, Warp, the compilers).

Imported first by the package: when the process is the ``wfab`` command (``wfab ...`` or ``python -m
wfab ...``), a Ctrl-C before the command's own handling is in place ends the process at once with exit
code 130 and one line, instead of a traceback from the middle of an import (nothing has been read or
written yet). :func:`release` restores the previous handler; the CLI calls it as it starts, and a library
import never installs the handler at all.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

_previous = None


def is_cli() -> bool:
    """Whether this process is the ``wfab`` command."""
    if Path(sys.argv[0]).name in ("wfab", "wfab.exe"):
        return True
    orig = list(getattr(sys, "orig_argv", []))
    return "-m" in orig and orig.index("-m") + 1 < len(orig) and orig[orig.index("-m") + 1] == "wfab"


def _stop(signum, frame) -> None:
    print("wfab: stopped while starting (nothing was read or written)", file=sys.stderr, flush=True)
    os._exit(130)


def hand_over(handler) -> object:
    """Put ``handler`` in place of the start-up stop in one step (no moment without either), for a command
    that keeps stopping at once while it starts; returns the handler to restore once it is started."""
    global _previous
    current = signal.signal(signal.SIGINT, handler)
    restore = _previous if _previous is not None else current
    _previous = None
    return restore


def release() -> None:
    """Put back the handler that was there before (the CLI's own Ctrl-C handling takes over)."""
    global _previous
    if _previous is not None:
        signal.signal(signal.SIGINT, _previous)
        _previous = None


if is_cli():
    try:
        _previous = signal.signal(signal.SIGINT, _stop)
    except ValueError:  # not the main thread
        _previous = None
