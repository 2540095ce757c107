"""``wfab view``: the browser viewer for a design, a compiled slice stack (inkjet/raster output folder) or
a G-code file. Serves on 127.0.0.1 by default and prints the URL; Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from wfab import start_up

GCODE_SUFFIXES = (".gcode", ".gco", ".g")


def add_view_parser(sub) -> None:
    """Register the ``view`` subcommand on the CLI's subparsers."""
    p = sub.add_parser("view", help="interactive viewer in the browser: a design, an output folder or G-code")
    p.add_argument("path", help="design file, compiled output folder (manifest.json) or .gcode file")
    p.add_argument("--target", help="also show the realization attributes this compiler needs")
    p.add_argument("--workflow", help="workflow tag for the resolver")
    p.add_argument("--port", type=int, default=0, help="port to serve on (default: any free port)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--coarse", type=int, default=48, help="voxels on the longest side of the first sampling")
    p.add_argument("--fine", type=int, default=128, help="voxels on the longest side of the refined sampling")
    p.add_argument("--device", help="Warp device for sampling (default: CUDA when present, else cpu)")


def build_view_app(args: argparse.Namespace):
    """The server for ``args.path`` (a session per browser tab): stack, G-code or design viewer."""
    path = Path(args.path)
    if path.is_dir():
        from wfab.viewer.output_app import stack_host
        from wfab.viewer.stack import read_stack

        return stack_host(read_stack(path))
    if path.suffix.lower() in GCODE_SUFFIXES:
        from wfab.viewer.gcode import read_gcode
        from wfab.viewer.output_app import toolpath_host

        return toolpath_host(read_gcode(path))
    from wfab.design_files import load_design
    from wfab.viewer.design_app import design_host
    from wfab.viewer.fields import DesignFields

    fields = DesignFields(load_design(args.path), args.target, args.workflow, args.device)
    return design_host(fields, coarse=args.coarse, fine=args.fine)


def cmd_view(args: argparse.Namespace) -> int:
    """Build the server, serve it until interrupted, and report the stop.

    During start-up (imports, reading, the first sampling) Ctrl-C ends the process at once with exit code
    130: nothing is served or written yet, and leaving straight away (not by an exception unwinding through
    native libraries that are starting threads) is the clean stop."""
    previous = start_up.hand_over(_stop_during_start_up)
    try:
        host = build_view_app(args)
        from wfab.viewer.sessions import quiet_disconnect_logs
    finally:
        signal.signal(signal.SIGINT, previous)
    quiet_disconnect_logs()
    try:
        host.serve(port=args.port, host=args.host)
    except KeyboardInterrupt:
        pass
    print("wfab view: stopped", flush=True)
    return 0


def _stop_during_start_up(signum, frame) -> None:
    print("wfab view: stopped during start-up (nothing was served)", file=sys.stderr, flush=True)
    os._exit(130)
