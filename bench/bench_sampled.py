"""Sampled-volume and mesh-SDF throughput through the generated kernels (wf.sample_grid), next to analytic
geometry. Prints M samples/s, wall time and peak RSS.

    python bench/bench_sampled.py [--device cpu|cuda:0] [--grid 96] [--workers N]
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np
import trimesh
import warp as wp

import wfab as wf
from wfab.sampled import sources as sampled

ROCKS = os.path.join(os.path.dirname(wp.__file__), "examples", "assets", "rocks.nvdb")


def designs() -> dict:
    """Name -> (design, attributes) of comparable size (about 80 mm across)."""
    rng = np.random.default_rng(0)
    ct = sampled.volume(rng.normal(size=(128, 128, 128)).astype(np.float32), attribute="radiodensity",
                        spacing=80 / 128, origin=(-40 + 40 / 128,) * 3)
    icosphere = trimesh.creation.icosphere(subdivisions=5, radius=40.0)
    return {
        "analytic sphere": (wf.sphere(40), []),
        "analytic sphere + linear field": (wf.sphere(40).with_attribute("density", wf.X / 80 + 0.5), ["density"]),
        "dense 128^3 volume attribute": (ct, ["radiodensity"]),
        "threshold (sampled sdf) geometry": (sampled.volume(_ball(), attribute="density", spacing=80 / 96,
                                                            origin=(-40,) * 3).threshold(0.0), []),
        "NanoVDB rocks attribute": (sampled.volume(ROCKS).scale(2.0), ["surface"]),
        f"mesh sphere ({len(icosphere.faces)} tris), banded": (sampled.mesh(icosphere), []),
        "mesh sphere, exact everywhere": (sampled.mesh(icosphere, exact_within=np.inf), []),
    }


def _ball() -> np.ndarray:
    axis = np.arange(96) * 80 / 96 - 40
    z, y, x = np.meshgrid(axis, axis, axis, indexing="ij")
    return (35.0 - np.sqrt(x * x + y * y + z * z)).astype(np.float32)


def measure(design, names, n: int, device: str, workers) -> tuple[float, float]:
    lo, hi = (np.asarray(b) for b in design.bounds())
    grid = wf.Grid(tuple(lo), tuple((hi - lo) / n), (n, n, n))
    list(wf.sample_grid(design, wf.Grid(grid.origin, grid.voxel, (8, 8, 2)), names, device=device))  # compile
    start = time.perf_counter()
    inside = sum(int(slab.inside.sum()) for slab in wf.sample_grid(design, grid, names, device=device,
                                                                     workers=workers))
    seconds = time.perf_counter() - start
    return grid.count / seconds / 1e6, seconds if inside >= 0 else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--grid", type=int, default=96, help="samples per axis")
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    print(f"device {args.device}, grid {args.grid}^3 = {args.grid**3:.2e} samples per design")
    baseline = None
    for label, (design, names) in designs().items():
        rate, seconds = measure(design, names, args.grid, args.device, args.workers)
        baseline = baseline or rate
        print(f"{label:<40} {rate:9.2f} M samples/s  {seconds:7.3f} s  ({rate / baseline:6.1%} of analytic)")
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
