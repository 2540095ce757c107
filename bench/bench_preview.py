"""Benchmark: ``wfab preview`` of one PNG, first run (empty Warp and wfab caches) and second run.

Per run, in fresh processes:
* ``cli_wall_s``: ``python -m wfab preview DESIGN -o PNG`` from start to exit (``wall_s``/``cpu_s``/peak RSS
  are that process's);
* the same job timed stage by stage inside one process: ``import_s`` (wfab, its viewer and pyvista),
  ``load_s`` (the design file), ``render_s`` (sampling, the kernel compile of a first run included, the
  off-screen render and the PNG); ``startup_s`` is import + load.

With ``--base SITE`` (the landed main installed in SITE) each run alternates the landed code and this
checkout, each with its own empty caches, ``--rounds`` times. Usage:
    python bench/bench_preview.py [--design FILE] [--attr shore_hardness] [--base /tmp/base-site] [--rounds 2]
The default design is example 22 (the graded capsule mesh) written with the public API only.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from bench_view_start import GRADED_MESH, load_design_file
from compare import child_result, fresh_caches, measure, report, variants


def child(args) -> None:
    """One preview inside this process, timed stage by stage."""
    started = time.perf_counter()
    import wfab  # noqa: F401
    from wfab.viewer.headless import import_pyvista
    from wfab.viewer.preview import render_preview

    import_pyvista()
    imported = time.perf_counter()
    design = load_design_file(args.design)
    loaded = time.perf_counter()
    render_preview(design, args.out, args.attr)
    done = time.perf_counter()
    child_result(import_s=imported - started, load_s=loaded - imported, startup_s=loaded - started,
                 render_s=done - loaded, total_s=done - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--design", help="design file (default: example 22's graded mesh)")
    parser.add_argument("--attr", default="shore_hardness", help="attribute to colour by ('' for geometry only)")
    parser.add_argument("--base", help="site folder of the landed main: compare it with this checkout")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        args.attr = args.attr or None
        child(args)
        return
    runs: dict[str, dict[str, list[dict]]] = {"first": {}, "second": {}}
    with tempfile.TemporaryDirectory(prefix="wfab-preview-bench-") as root:
        design = str(Path(args.design).resolve()) if args.design else str(Path(root) / "graded_mesh.py")
        if not args.design:
            Path(design).write_text(GRADED_MESH)
        out = str(Path(root) / "preview.png")
        staged = [__file__, "--child", "--design", design, "--attr", args.attr, "--out", out]
        cli = ["-m", "wfab", "preview", design, "-o", out] + (["--attr", args.attr] if args.attr else [])
        for _ in range(args.rounds):
            for variant in variants(args.base):
                caches = fresh_caches(root)
                for label in ("first", "second"):  # the CLI: a first run, then a second on its caches
                    run = measure(variant, cli, caches)
                    run["cli_wall_s"] = run["wall_s"]
                    runs[label].setdefault(variant.name, []).append(run)
                staged_caches = fresh_caches(root)
                for label in ("first", "second"):  # stage by stage, with caches of its own
                    runs[label][variant.name][-1].update(
                        {k: v for k, v in measure(variant, staged, staged_caches).items()
                         if k.endswith("_s") and k not in ("wall_s", "cpu_s")})
    keys = ["cli_wall_s", "cpu_s", "startup_s", "import_s", "load_s", "render_s", "total_s"]
    print(f"wfab preview of {Path(design).name}, attribute {args.attr or '(geometry)'}, cpu")
    for label, title in (("first", "first run (empty caches)"), ("second", "second run (caches filled)")):
        print(f"{title}:")
        report(runs[label], keys)


if __name__ == "__main__":
    main()
