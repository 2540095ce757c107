"""The ``wfab`` command line: its commands, per-target flags, ``wfab view`` and ``wfab explain``."""

from .commands import build_parser, main

__all__ = ["build_parser", "main"]
