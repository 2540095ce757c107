"""Benchmark: ``wfab view`` start-up of a design, first run (empty Warp and wfab caches) and second run.

Two measurements per run, each in a fresh process:
* ``url_s``: ``python -m wfab view DESIGN`` until it prints its URL (the page can be opened);
* ``first_image_s``: what the viewer does before a tab shows the design, timed inside one process: import,
  load the design, then as ``design_host`` does start the kernel compile and import pyvista, and sample the
  coarse grid (48 voxels on the longest side; ``coarse_s`` from the design loaded to the coarse grid, the
  kernel compile of a first run included) and the fine one (128; ``fine_s``). ``startup_s`` is import + load.

With ``--base SITE`` (the landed main installed in SITE) each run alternates the landed code and this
checkout, each with its own empty caches, ``--rounds`` times. Prints wall, CPU seconds and peak RSS of each
process and the load average. Usage:
    python bench/bench_view_start.py [--design FILE] [--base /tmp/base-site] [--rounds 2]
The default design is example 22 (the graded capsule mesh) written with the public API only, so the
landed code and this checkout read the same file. ``--after-other-design`` makes the "first run" one of a
new design on a machine where wfab compiled before: each variant's caches first see a sphere's view.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from compare import child_result, fresh_caches, measure, report, variants

GRADED_MESH = """import trimesh

import wfab as wf

part = wf.mesh(trimesh.creation.capsule(height=30.0, radius=8.0, count=[24, 24]))
design = part.with_attribute("shore_hardness", wf.clamp(45.0 - 8.0 * wf.D, 45.0, 85.0))
"""
SPHERE = """import wfab as wf

design = wf.sphere(10.0).with_attribute("shore_hardness", wf.linear(40.0, 80.0, (-10, 0, 0), (10, 0, 0)))
"""


def load_design_file(path: str):
    """The design of a design file (the loader moved between releases; the landed one's name first, since
    an editable install of this checkout would otherwise lend the landed code its new module)."""
    try:
        from wfab.design_io import load_design
    except ImportError:
        from wfab.design_files import load_design
    return load_design(path)


def child(args) -> None:
    """One viewer start-up inside this process, timed stage by stage."""
    started = time.perf_counter()
    import wfab  # noqa: F401
    from wfab.viewer.fields import DesignFields

    imported = time.perf_counter()
    from wfab.viewer.headless import import_pyvista

    fields = DesignFields(load_design_file(args.design), None, None, "cpu")
    loaded = time.perf_counter()
    try:  # what design_host does before its sampling starts: the kernel compile (where there is one) meanwhile
        from wfab.kernels.sampling import prepare_grid_sampling
    except ImportError:
        prepare_grid_sampling = None
    if prepare_grid_sampling is not None:
        prepare_grid_sampling(fields.viewed, [e.key for e in fields.entries], "cpu")
    import_pyvista()
    fields.sample_image(args.coarse)
    coarse = time.perf_counter()
    fields.sample_image(args.fine)
    fine = time.perf_counter()
    child_result(import_s=imported - started, startup_s=loaded - started, coarse_s=coarse - loaded,
                 fine_s=fine - coarse, first_image_s=coarse - started)


def time_to_url(variant, design: str, env: dict, timeout: float = 240.0) -> dict:
    """Seconds from starting ``wfab view`` to its URL line (then it is stopped with Ctrl-C)."""
    environ = {**os.environ, **variant.env, **env}
    started = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-m", "wfab", "view", design], cwd=variant.cwd, env=environ,
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, start_new_session=True)
    url_s = None
    try:
        for line in process.stdout:
            if "http://" in line:
                url_s = time.perf_counter() - started
                break
            if time.perf_counter() - started > timeout:
                break
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    if url_s is None:
        raise RuntimeError(f"{variant.name}: wfab view printed no URL")
    return {"url_s": url_s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--design", help="design file (default: example 22's graded mesh)")
    parser.add_argument("--coarse", type=int, default=48)
    parser.add_argument("--fine", type=int, default=128)
    parser.add_argument("--base", help="site folder of the landed main: compare it with this checkout")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--no-url", action="store_true", help="skip the wfab view process (URL time)")
    parser.add_argument("--after-other-design", action="store_true",
                        help="first runs follow a sphere's view on the same caches (a new design, not a new machine)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args)
        return
    first: dict[str, list[dict]] = {}
    second: dict[str, list[dict]] = {}
    with tempfile.TemporaryDirectory(prefix="wfab-view-bench-") as root:
        design = str(Path(args.design).resolve()) if args.design else str(Path(root) / "graded_mesh.py")
        if not args.design:
            Path(design).write_text(GRADED_MESH)
        argv = [__file__, "--child", "--design", design, "--coarse", str(args.coarse), "--fine", str(args.fine)]
        other = str(Path(root) / "sphere.py")
        Path(other).write_text(SPHERE)
        before = [__file__, "--child", "--design", other, "--coarse", "16", "--fine", "16"]
        for _ in range(args.rounds):
            for variant in variants(args.base):
                caches = fresh_caches(root)
                if args.after_other_design:
                    measure(variant, before, caches)
                run = measure(variant, argv, caches)
                first.setdefault(variant.name, []).append(run)
                again = measure(variant, argv, caches)
                if not args.no_url:  # the URL of a second run: caches filled by the runs above
                    again.update(time_to_url(variant, design, caches))
                second.setdefault(variant.name, []).append(again)
                if not args.no_url:  # and of a first run, with caches of its own
                    own = fresh_caches(root)
                    if args.after_other_design:
                        measure(variant, before, own)
                    run.update(time_to_url(variant, design, own))
    keys = ["first_image_s", "coarse_s", "fine_s", "startup_s", "import_s", "url_s", "wall_s", "cpu_s"]
    print(f"wfab view start-up of {Path(design).name} (coarse {args.coarse}, fine {args.fine}), cpu")
    print("first run of a new design (caches saw only a sphere):" if args.after_other_design
          else "first run (empty caches):")
    report(first, keys)
    print("second run (caches filled):")
    report(second, keys)


if __name__ == "__main__":
    main()
