"""Benchmark: sample the 100 x 30 x 10 mm bar with a linear scalar field on the J750 grid.

J750 voxel 0.0423 x 0.0847 x 0.027 mm gives 2364 x 355 x 371 = 3.1e8 samples. Prints samples/s, wall time
and peak RSS. Usage: python bench/bench_sample_grid.py [--device cpu|cuda:0] [--scale 1.0]
With ``--base SITE`` (the landed main installed in SITE) it alternates the landed code and this checkout,
``--rounds`` times each in fresh processes, and prints the medians and their ratio.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
from compare import child_result, measure, report, variants

import wfab as wf


def bar(scale: float):
    return wf.box((100 * scale, 30 * scale, 10 * scale)).with_attribute(
        "shore_hardness", wf.linear(65.0, 85.0, (-38 * scale, 0, 0), (38 * scale, 0, 0)))


def compare(args) -> None:
    """Alternate the landed code and this checkout, each run in its own process; print the ratio."""
    argv = [__file__, "--child", "--scale", str(args.scale), "--device", args.device]
    argv += ["--workers", str(args.workers)] if args.workers else []
    results: dict[str, list[dict]] = {}
    for _ in range(args.rounds):
        for variant in variants(args.base):
            results.setdefault(variant.name, []).append(measure(variant, argv))
    print(f"bar x{args.scale} with a linear field on {args.device}, workers {args.workers or 'all'}")
    report(results, ["msps", "sample_wall_s", "sample_cpu_s", "wall_s"], higher_is_better=("msps",))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--scale", type=float, default=1.0, help="scale the bar (1.0 = full size)")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--base", help="site folder of the landed main: compare it with this checkout")
    parser.add_argument("--rounds", type=int, default=3, help="alternations with --base")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.base:
        compare(args)
        return
    design = bar(args.scale)
    grid = wf.Grid.covering(design, (25.4 / 600, 25.4 / 300, 0.027))
    list(wf.sample_grid(design, wf.Grid(grid.origin, grid.voxel, (16, 16, 4)), ["shore_hardness"],
                        device=args.device))  # compile / load outside the timing
    start, cpu = time.perf_counter(), time.process_time()
    inside, checksum = 0, 0.0
    for slab in wf.sample_grid(design, grid, ["shore_hardness"], device=args.device, workers=args.workers):
        inside += int(slab.defined["shore_hardness"].sum())
        checksum += float(np.float64(slab.values["shore_hardness"][slab.defined["shore_hardness"]].sum()))
    wall = time.perf_counter() - start
    if args.child:
        child_result(msps=grid.count / wall / 1e6, sample_wall_s=wall, sample_cpu_s=time.process_time() - cpu,
                     inside=inside)
        return
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"device {args.device}  grid {grid.shape} = {grid.count:.3e} samples")
    print(f"wall {wall:.2f} s  {grid.count / wall / 1e6:.1f} M samples/s  peak RSS {peak:.0f} MiB")
    print(f"inside {inside}  mean shore {checksum / max(inside, 1):.4f}")


if __name__ == "__main__":
    main()
