"""Mesh signed-distance throughput: exact point queries (three sign methods), the narrow-band grid with its
+z column classifier and per-tile candidate triangles, and example 22 end to end through ``wfab compile``.

    python bench/bench_mesh_sdf.py [--device cpu] [--grid 128] [--points 200000] [--subdivisions 5]
    python bench/bench_mesh_sdf.py --inkjet [--rows analytic,mesh-sign,mesh-graded] [--repeat 1]

``--inkjet`` compiles example 22's capsule (height 30, radius 8 mm) to the J750 grid, each row in a fresh
process (start-up included), and prints wall and CPU seconds, samples/s and the load before and after:
``analytic`` (``wf.capsule`` with the same Shore field of D), ``analytic-sign`` (the capsule with a field
that does not read D), ``mesh-sign`` (the mesh with that field: only its sign is needed) and
``mesh-graded`` (examples/22_mesh_graded.py itself).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
import warp as wp
from budget import Run

from wfab.kernels.mesh_sdf import MeshSdf
from wfab.sampled.volumes import mesh_from_arrays

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "22_mesh_graded.py"
CAPSULE_MESH = "mesh(trimesh.creation.capsule(height=30.0, radius=8.0, count=[24, 24]))"
BY_DEPTH = "wf.clamp(45.0 - 8.0 * wf.D, 45.0, 85.0)"  # example 22's field
BY_HEIGHT = "wf.clamp(45.0 + 2.0 * wf.Z, 45.0, 85.0)"  # reads no distance: the sign alone decides
DESIGNS = {
    "analytic": f"part = wf.capsule(radius=8.0, length=30.0)\nfield = {BY_DEPTH}",
    "analytic-sign": f"part = wf.capsule(radius=8.0, length=30.0)\nfield = {BY_HEIGHT}",
    "mesh-sign": f"part = {CAPSULE_MESH}\nfield = {BY_HEIGHT}",
    "mesh-graded": None,  # the example file
}
HEADER = "import trimesh\n\nimport wfab as wf\nfrom wfab.sampled.sources import mesh\n\n"


def timed(label: str, samples: int, run) -> None:
    run()  # warm-up (kernel compile / load)
    start = time.perf_counter()
    run()
    wp.synchronize()
    seconds = time.perf_counter() - start
    print(f"{label:<34} {samples / seconds / 1e6:8.2f} M samples/s  {seconds:7.3f} s  ({samples} samples)")


def kernels(args) -> None:
    sphere = trimesh.creation.icosphere(subdivisions=args.subdivisions, radius=40.0)
    sdf = MeshSdf(mesh_from_arrays(sphere.vertices, sphere.faces), device=args.device)
    print(f"device {args.device}, {len(sphere.faces)} triangles")
    points = np.random.default_rng(0).uniform(-50, 50, size=(args.points, 3))
    for sign in ("winding", "normal", "parity"):
        timed(f"exact, sign={sign}", args.points, lambda s=sign: sdf.signed_distance(points, s))
    n = args.grid
    spacing = 100.0 / n
    shape = (n, n, n)
    origin = (-50.0 + spacing / 2,) * 3
    timed("column classifier (inside only)", n**3,
          lambda: sdf.classify_columns(origin, spacing, shape).numpy())
    for band_voxels in (2, 8, 10**9):
        label = "exact everywhere (tiles)" if band_voxels > n else f"narrow band {band_voxels} voxels (tiles)"
        timed(label, n**3, lambda b=band_voxels: sdf.grid_sdf(origin, spacing, shape, min(b * spacing, 1e30)))
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS {peak_mib:.0f} MiB")


def design_file(row: str, folder: Path) -> Path:
    if DESIGNS[row] is None:
        return EXAMPLE
    path = folder / f"{row.replace('-', '_')}.py"
    path.write_text(HEADER + DESIGNS[row] + '\ndesign = part.with_attribute("shore_hardness", field)\n')
    return path


def compile_row(row: str, folder: Path, device: str) -> tuple[Run, dict]:
    out = folder / f"out_{row}"
    command = [sys.executable, "-m", "wfab", "compile", str(design_file(row, folder)), "--target", "inkjet",
               "-o", str(out), "--force", "--quiet", "--set", f"device={device}", "--set", "gcvf=false"]
    with Run() as run:
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return run, json.loads((out / "manifest.json").read_text())


def inkjet(args) -> None:
    rows = args.rows.split(",")
    with tempfile.TemporaryDirectory(prefix="wfab-bench-mesh-") as scratch:
        folder = Path(scratch)
        for row in rows:  # warm the kernel cache (coarse) so no row pays a first compile
            subprocess.run([sys.executable, "-m", "wfab", "compile", str(design_file(row, folder)), "--target",
                            "inkjet", "-o", str(folder / "warm"), "--force", "--quiet", "--set", "coarse=true",
                            "--set", f"device={args.device}"], check=True, stdout=subprocess.DEVNULL)
        print(f"example 22 to inkjet, J750 grid, device {args.device}, each row a fresh `wfab compile`")
        for row in rows * args.repeat:
            run, manifest = compile_row(row, folder, args.device)
            voxels = manifest["voxels"]["grid"]
            timings = manifest["timings"]
            print(f"{row:14s} {voxels:.3e} voxels ({manifest['voxels']['inside']} inside)  {run.summary(voxels)}"
                  f"  compile {timings['total_wall_s']:.2f} s, kernel threads {timings['kernel_thread_s']:.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--grid", type=int, default=128, help="grid size per axis")
    parser.add_argument("--points", type=int, default=200_000)
    parser.add_argument("--subdivisions", type=int, default=5, help="icosphere subdivisions")
    parser.add_argument("--inkjet", action="store_true", help="example 22 through `wfab compile` instead")
    parser.add_argument("--rows", default="analytic,analytic-sign,mesh-sign,mesh-graded")
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    inkjet(args) if args.inkjet else kernels(args)


if __name__ == "__main__":
    main()
