"""The ``wfab`` command line: info, sample, explain, compile, models.

Errors print one line (what, where, hint) and exit 1; ``--debug`` shows the traceback. Ctrl-C cancels a
compile cleanly (no output left looking complete) and exits 130.
"""

from __future__ import annotations

import argparse
import logging
import re
import signal
import sys
import threading
import time
import warnings
from contextlib import contextmanager

from wfab import start_up
from wfab.cli.options import parse_vector, target_in
from wfab.errors import WfabError

VECTOR_OPTIONS = ("--at", "--voxel")
_NUMBERS = re.compile(r"^-[0-9.]")


def _join_negative_vectors(argv: list[str]) -> list[str]:
    """``--at -60,0,0`` -> ``--at=-60,0,0``: argparse would take a value starting with ``-`` for an option."""
    joined: list[str] = []
    index = 0
    while index < len(argv):
        token = argv[index]
        if token in VECTOR_OPTIONS and index + 1 < len(argv) and _NUMBERS.match(argv[index + 1]):
            joined.append(f"{token}={argv[index + 1]}")
            index += 2
            continue
        joined.append(token)
        index += 1
    return joined


DESIGN_HELP = ("design file: a .py file that sets `design = ...` (it is run: load only files you trust) "
               "or a saved .json design (never runs code)")


def build_parser(target: str | None = None, compiling: bool = True) -> argparse.ArgumentParser:
    """The parser; with ``target`` the compile command also takes that target's own flags. ``compiling=False``
    (any other command) leaves the compilers unimported: their flags and names are only needed to compile."""
    parser = argparse.ArgumentParser(prog="wfab", description="Compile heterogeneous 3D-printing designs.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("info", help="bounds, attributes, node count and key of a design")
    p.add_argument("design", help=DESIGN_HELP)

    p = sub.add_parser("sample", help="evaluate a design at a point")
    p.add_argument("design", help=DESIGN_HELP)
    p.add_argument("--at", required=True, action="append", type=parse_vector,
                   help="x,y,z in mm, e.g. --at -60,0,0 (repeatable)")
    p.add_argument("--attr", action="append", default=[], help="attribute name (repeatable; default: all)")
    p.add_argument("--device", default="cpu", help="Warp device: cpu, cuda, cuda:N or auto (default cpu)")

    p = sub.add_parser("explain", help="node tree, attributes, keys, translation chain and generated source")
    p.add_argument("design", help=DESIGN_HELP)
    p.add_argument("--source", action="store_true", help="print the generated Warp source")
    p.add_argument("--target", help="show the translation chain the resolver picks for this compiler")
    p.add_argument("--workflow", help="workflow tag for the resolver")

    p = sub.add_parser("compile", help="compile a design for a fabrication target")
    p.add_argument("design", help=DESIGN_HELP)
    p.add_argument("--target", required=True, help="fabrication target, e.g. inkjet (`wfab targets` lists them)")
    p.add_argument("-o", "--out", required=True, help="output folder (written atomically)")
    p.add_argument("--force", action="store_true", help="replace a previous wfab output at --out")
    p.add_argument("--workflow", help="workflow tag (material system), e.g. j750, foaming-tpu")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="any other compiler option")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--cluster", metavar="ADDRESS|local[:N]",
                   help="run on a Dask cluster: a scheduler address (tcp://HOST:8786) or local worker processes")
    p.add_argument("--resume", action="store_true",
                   help="inkjet: continue an interrupted compile of the same job from its records (and keep this "
                   "one's on Ctrl-C)")
    p.add_argument("--allow-empty", action="store_true", help="write the output even when the design holds nothing")
    p.add_argument("--allow-open-mesh", action="store_true",
                   help="compile a mesh that is open and encloses no volume (e.g. a single triangle)")
    if compiling:
        _add_target_flags(p, target)

    p = sub.add_parser("send", help="stream a G-code file to a printer over a serial port")
    p.add_argument("gcode")
    p.add_argument("--port", required=True, help="serial port, e.g. /dev/ttyUSB0 (or a pyserial URL)")
    from wfab.compilers.mex.sender_cli import add_send_arguments

    add_send_arguments(p)

    p = sub.add_parser("preview", help="render a design's surface coloured by an attribute (PNG or a window)")
    p.add_argument("design", help=DESIGN_HELP)
    p.add_argument("--attr", help="attribute to colour by (default: geometry only)")
    p.add_argument("--material", help="for fractions: which material's fraction to show")
    p.add_argument("--resolution", type=int, default=96, help="voxels along the longest side")
    p.add_argument("-o", "--out", default="preview.png")
    p.add_argument("--show", action="store_true", help="open an interactive window instead of a PNG")
    p.add_argument("--view", default="iso", choices=("iso", "top", "front", "section"),
                   help="camera: isometric, top (-z), front (+y), or a section through the centre")
    p.add_argument("--proof", action="store_true",
                   help="soft proof: the colour print as the inkjet colour model predicts it from above, "
                        "out-of-gamut hatched, beside the request; also OUT_delta_e00.png and OUT.json")
    p.add_argument("--color-profile", help="with --proof: CMYK printer ICC profile (or wfab-j750)")
    p.add_argument("--source-profile", help="with --proof: ICC profile of the design's colours (sRGB if unset)")
    p.add_argument("--intent", default="relative", help="with --proof and a profile: perceptual, relative, "
                                                        "saturation or absolute")

    from wfab.cli.view import add_view_parser

    add_view_parser(sub)
    p = sub.add_parser("color-profile", help="write the inkjet colour model's J750 printer profile (ICC v2, CMYK)")
    p.add_argument("out", help="the .icc file to write")
    sub.add_parser("models", help="list the registered translation models")
    sub.add_parser("targets", help="list the registered compilers")
    return parser


def _cmd_info(args) -> int:
    from wfab.design_files import load_design

    from .explain import info

    print(info(load_design(args.design)))
    return 0


def _cmd_sample(args) -> int:
    import numpy as np

    from wfab.analysis.catalog import attribute_catalog
    from wfab.design_files import load_design
    from wfab.kernels.sampling import sample

    design = load_design(args.design)
    names = args.attr or sorted(attribute_catalog(design.node))
    result = sample(design, np.array(args.at), names, device=args.device)
    for i, point in enumerate(args.at):
        print(f"at {point}: sdf = {result.sdf[i]:.6g} mm ({'inside' if result.sdf[i] <= 0 else 'outside'})")
        for name in result.values:
            value = result.values[name][i]
            text = np.array2string(np.asarray(value), precision=6) if result.defined[name][i] else "undefined"
            mats = f" over {list(result.materials[name])}" if name in result.materials else ""
            print(f"  {name}{mats}: {text}")
    return 0


def _cmd_explain(args) -> int:
    from wfab.design_files import design_workflow, load_design

    from .explain import explain

    design = load_design(args.design)
    print(explain(design, source=args.source))
    if args.target:
        from wfab.compilers.base import get_compiler
        from wfab.translation.resolver import explain_chain

        workflow = args.workflow or design_workflow(args.design)
        print("\n" + explain_chain(design, get_compiler(args.target).requires, workflow))
    return 0


def _add_target_flags(parser: argparse.ArgumentParser, target: str | None) -> None:
    """The target's own flags (``wfab compile --target T --help`` lists them)."""
    from wfab.cli.options import add_target_flags
    from wfab.compilers.base import compiler_names, get_compiler

    if target is None:
        parser.epilog = f"targets: {', '.join(compiler_names())}; `--target T --help` lists T's own options"
        return
    try:
        compiler = get_compiler(target)
    except WfabError:
        return  # reported when the command runs
    add_target_flags(parser, compiler.Options, target)


def _cmd_compile(args) -> int:
    from wfab.cli.options import target_options
    from wfab.compilers.base import compile_design
    from wfab.design_files import design_workflow, load_design
    from wfab.progress import ProgressDisplay

    design = load_design(args.design)
    started = time.perf_counter()
    with _cluster(args) as client, ProgressDisplay(enabled=not args.quiet) as display, \
            _ctrl_c_not_lost(display) as checked:
        workflow = args.workflow or design_workflow(args.design)
        progress = display if client is not None else checked  # Dask reports from its own thread
        manifest = compile_design(design, args.target, args.out, progress=progress, workflow=workflow,
                                  force=args.force, client=client, resume=args.resume,
                                  allow_empty=args.allow_empty, allow_open_mesh=args.allow_open_mesh,
                                  **target_options(args))
    for note in [manifest.data.get("summary"), *manifest.data.get("notes", [])]:
        if note:
            print(note)
    timings = manifest.data.get("timings") or {}
    if timings.get("resumed_tasks"):
        print(f"continued an interrupted compile: {timings['resumed_tasks']} of {timings['local_tasks']} z-ranges "
              "were already done")
    compiled = timings.get("total_wall_s")
    elapsed = time.perf_counter() - started
    inner = (f" (of which the compile {compiled:.1f} s, the rest loading and resolving)"
             if compiled and elapsed - compiled >= 0.05 else "")
    print(f"wrote {len(manifest.files)} file(s) to {manifest.out} in {elapsed:.1f} s wall{inner}")
    return 0


@contextmanager
def _ctrl_c_not_lost(progress):
    """``progress`` that raises ``KeyboardInterrupt`` once Ctrl-C was pressed: Python drops a Ctrl-C that lands
    inside a finalizer ("Exception ignored in ... __del__"), and the compile must stop all the same."""
    pressed = []

    def on_sigint(signum, frame) -> None:
        pressed.append(signum)
        signal.default_int_handler(signum, frame)

    def checked(stage: str, fraction: float) -> None:
        if pressed:
            raise KeyboardInterrupt
        progress(stage, fraction)

    if threading.current_thread() is not threading.main_thread():  # only the main thread may set handlers
        yield progress
        return
    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        yield checked
    finally:
        signal.signal(signal.SIGINT, previous)


@contextmanager
def _cluster(args):
    """The Dask client of ``--cluster`` (its dashboard link printed), or None."""
    if not args.cluster:
        yield None
        return
    from wfab.compilers.cluster import cluster_client

    with cluster_client(args.cluster) as client:
        if client.dashboard_link and not args.quiet:
            print(f"dask dashboard: {client.dashboard_link}", file=sys.stderr)
        yield client


def _cmd_send(args) -> int:
    from wfab.compilers.mex.sender_cli import cmd_send

    return cmd_send(args)


def _cmd_preview(args) -> int:
    from wfab.design_files import load_design
    from wfab.viewer import render_preview

    if args.proof:
        from wfab.compilers.shared.colour_proof import render_proof

        paths, summary = render_proof(load_design(args.design), args.out, max(args.resolution, 2),
                                      args.color_profile, args.source_profile, args.intent)
        print(f"wrote {', '.join(map(str, paths))}: mean dE00 {summary['delta_e00_mean']:.2f}, "
              f"{100 * summary['out_of_gamut_share']:.1f} % out of gamut" if summary["pixels"] else
              f"wrote {paths[0]}: no coloured surface seen from above")
        return 0
    written = render_preview(load_design(args.design), args.out, args.attr, args.resolution, args.material,
                             show=args.show, view=args.view)
    if written:
        print(f"wrote {written}")
    return 0


def _cmd_color_profile(args) -> int:
    from wfab.compilers.inkjet.color_profile import write_printer_profile

    print(f"wrote {write_printer_profile(args.out)}")
    return 0


def _cmd_view(args) -> int:
    from wfab.cli.view import cmd_view

    return cmd_view(args)


def _cmd_models(args) -> int:
    from wfab.translation.library import format_models

    print(format_models())
    return 0


def _cmd_targets(args) -> int:
    from wfab.compilers.base import compiler_names, get_compiler

    for name in compiler_names():
        compiler = get_compiler(name)
        print(f"{name}: requires {', '.join(sorted(compiler.requires)) or 'nothing'} — {compiler.description}")
    return 0


COMMANDS = {"info": _cmd_info, "sample": _cmd_sample, "explain": _cmd_explain, "compile": _cmd_compile,
            "models": _cmd_models, "targets": _cmd_targets, "preview": _cmd_preview, "send": _cmd_send,
            "view": _cmd_view, "color-profile": _cmd_color_profile}


def _quiet_third_party() -> None:
    """Readers' warnings (pydicom, nibabel, trimesh, numpy) are not the user's to act on: wfab's own checks
    name what is wrong. ``--debug`` shows them."""
    warnings.simplefilter("ignore")
    for name in ("pydicom", "nibabel", "trimesh"):
        logging.getLogger(name).setLevel(logging.ERROR)


def main(argv: list[str] | None = None) -> int:
    argv = _join_negative_vectors(sys.argv[1:] if argv is None else list(argv))
    compiling = "compile" in argv
    args = build_parser(target_in(argv) if compiling else None, compiling).parse_args(argv)
    if not args.debug:
        _quiet_third_party()
    if args.command != "view":  # view takes the start-up stop over itself (start_up.hand_over)
        start_up.release()  # from here each command handles Ctrl-C itself
    try:
        return COMMANDS[args.command](args)
    except BrokenPipeError:
        return 0
    except KeyboardInterrupt as interrupt:
        said = " ".join(str(interrupt).split()) if isinstance(interrupt, WfabError) else ""
        print(f"wfab: {said or 'cancelled; no partial output was left in place'}", file=sys.stderr)
        return 130
    except WfabError as error:
        if args.debug:
            raise
        print(f"wfab: error: {type(error).__name__}: {' '.join(str(error).split())}", file=sys.stderr)  # one line
        return 1


if __name__ == "__main__":
    sys.exit(main())
