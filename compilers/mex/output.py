"""Atomic single-file output: write ``.<name>.partial-XXXX`` beside the target and rename it when complete."""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from wfab.compilers.staging import check_output_target, replace_allowed
from wfab.errors import CompileCancelled, OutputError


@contextmanager
def staged_file(out: Path) -> Iterator[Path]:
    """Yield a partial path beside ``out``; renamed to ``out`` on success, deleted on error or Ctrl-C.

    Raises:
        OutputError: ``out`` exists and is not a previous wfab output replaced with ``--force``, or the rename
            fails.
        CompileCancelled: The block was interrupted with Ctrl-C.
    """
    out = check_output_target(out, replace_allowed(out))  # an existing file: ours, and --force given
    try:
        out.parent.mkdir(exist_ok=True)  # only the parent: check_output_target refused a missing grandparent
    except OSError as error:
        raise OutputError(f"cannot create the output's folder: {error.strerror or error}", str(out.parent),
                          "choose a folder you can write to") from error
    partial = out.with_name(f".{out.name}.partial-{secrets.token_hex(4)}")
    try:
        yield partial
    except KeyboardInterrupt as interrupt:
        partial.unlink(missing_ok=True)
        if isinstance(interrupt, CompileCancelled):
            raise
        raise CompileCancelled("compile cancelled; no output was written", str(out),
                               "run it again to produce the output") from interrupt
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    try:
        os.replace(partial, out)
    except OSError as error:
        partial.unlink(missing_ok=True)
        raise OutputError(f"cannot move the finished file into place: {error.strerror or error}", str(out),
                          "check the folder's permissions") from error
