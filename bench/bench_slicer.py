"""Benchmark: time to each slicer project on this machine, and optionally PrusaSlicer's own slicing time.

Jobs: the paper's colour benchmark (example 15: a 149 x 106 x 10 mm mountain plate halftoned across four
filaments, 1 mm halftone cell) and the foaming-TPU calibration bar as a temperature project (example 16:
100 x 30 x 10 mm, 0.5 mm region grid). Per job it prints wall and CPU seconds, region-grid samples/s,
bytes written and peak RSS (from ``budget.Run``), the stages (sample / mesh / write), region count,
triangles and the tiling check (regions' volume against the body's).
Usage: python bench/bench_slicer.py [--jobs mountain,tpu] [--target prusaslicer|orcaslicer] [--voxel MM]
       [--slice] (also run ``prusa-slicer --export-gcode`` on each project and time it)
"""

from __future__ import annotations

import argparse
import runpy
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from budget import Run

import wfab as wf

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def jobs() -> dict[str, tuple[object, dict]]:
    """Name -> (design, compile options) of each benchmark job."""
    mountain = runpy.run_path(str(EXAMPLES / "15_mountain_colour.py"))
    tpu = runpy.run_path(str(EXAMPLES / "16_tpu_bar_project.py"))
    return {"mountain": (mountain["design"], {"filaments": mountain["FILAMENTS"]}),
            "tpu": (tpu["design"], {"workflow": tpu["SLICER_WORKFLOW"], "regions": 5})}


def run_job(name: str, design, options: dict, target: str, voxel: float | None, folder: Path, slice_it: bool):
    """Compile one job (after a warm-up that loads the kernel) and print its budget."""
    out = folder / f"{name}.3mf"
    extra = {"voxel": voxel} if voxel else {}
    wf.compile(design, target, folder / f"{name}-warm.3mf", coarse=True, **options)
    with Run() as run:
        manifest = wf.compile(design, target, out, **extra, **options)
    data = manifest.data
    samples = data["grid"]["shape_xyz"][0] * data["grid"]["shape_xyz"][1] * data["grid"]["shape_xyz"][2]
    print(f"{name} ({target}): {run.summary(samples, out.stat().st_size)}")
    stages = "  ".join(f"{key} {value:.2f}" for key, value in data["timings"].items())
    triangles = sum(r["triangles"] for r in data["regions"])
    volume = data["volume"]
    print(f"  grid {data['grid']['shape_xyz']} at {data['grid']['voxel_mm'][0]} mm = {samples / 1e6:.2f} M samples; "
          f"stages (s): {stages}")
    print(f"  {len(data['regions'])} regions, {triangles / 1e6:.2f} M triangles; regions "
          f"{volume['regions_mesh_volume_mm3']:.0f} mm3 vs body {volume['body_mesh_volume_mm3']:.0f} mm3 "
          f"({100 * volume['relative_difference']:+.4f} %)")
    if slice_it and shutil.which("prusa-slicer") and target == "prusaslicer":
        tick = time.perf_counter()
        result = subprocess.run(["prusa-slicer", "--export-gcode", str(out), "--output", str(folder / f"{name}.gcode")],
                                capture_output=True, text=True)
        print(f"  prusa-slicer --export-gcode: {time.perf_counter() - tick:.1f} s (exit {result.returncode})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", default="mountain,tpu")
    parser.add_argument("--target", default="prusaslicer", choices=("prusaslicer", "orcaslicer"))
    parser.add_argument("--voxel", type=float, help="region grid pitch in mm (the target's default if omitted)")
    parser.add_argument("--slice", action="store_true", help="also slice each project with prusa-slicer")
    args = parser.parse_args()
    table = jobs()
    with tempfile.TemporaryDirectory() as folder:
        for name in args.jobs.split(","):
            design, options = table[name]
            run_job(name, design, options, args.target, args.voxel, Path(folder), args.slice)


if __name__ == "__main__":
    main()
