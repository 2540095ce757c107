"""Filtering what native libraries print straight to file descriptor 2 (below Python's ``sys.stderr``).

Warp prints a CUDA-driver warning on every CPU-only machine and libpng prints "libpng error: ..." before
OpenImageIO reports the same failure; wfab turns such failures into one typed error line, so those
duplicates are dropped. ``WFAB_WARP_VERBOSE=1`` (or ``WFAB_NATIVE_VERBOSE=1``) keeps everything.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager

VERBOSE_ENV = ("WFAB_WARP_VERBOSE", "WFAB_NATIVE_VERBOSE")


@contextmanager
def native_stderr_without(*fragments: str) -> Iterator[None]:
    """Capture fd 2 for the block, then pass on every line that contains none of ``fragments``."""
    if any(os.environ.get(name) for name in VERBOSE_ENV):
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
            kept = "".join(line for line in lines if not any(fragment in line for fragment in fragments))
            if kept:
                sys.stderr.write(kept)
                sys.stderr.flush()
