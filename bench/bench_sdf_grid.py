"""Benchmark: SDF-only dense grid throughput, a smooth box ∪ sphere rotated, sampled on an N³ grid (512³).

Prints samples/s, wall and process CPU seconds, peak RSS and the load average (the kernel load and
compile happen before the timing). Usage: python bench/bench_sdf_grid.py [--device cpu|cuda] [--n 512]
       [--repeat 3] [--workers N]
With ``--base SITE`` (the landed main installed in SITE) it alternates the landed code and this checkout,
``--rounds`` times each in fresh processes, and prints the medians and their ratio.
"""

from __future__ import annotations

import argparse

from budget import Run
from compare import child_result, measure, report, variants

import wfab as wf


def blob():
    """A 40 mm box smoothly united (k = 4 mm) with a 24 mm sphere, rotated 30° about (1, 1, 0)."""
    return wf.union(wf.box((40.0, 40.0, 40.0)), wf.sphere(24.0).translate((18.0, 6.0, 0.0)), k=4.0).rotate(
        30.0, (1.0, 1.0, 0.0))


def run(design, grid, device: str, workers: int | None) -> float:
    """Samples the grid; returns the checksum (sum of inside voxels) so nothing is optimised away."""
    inside = 0
    for slab in wf.sample_grid(design, grid, [], device=device, workers=workers):
        inside += int((slab.sdf <= 0.0).sum())
    return inside


def compare(args) -> None:
    """Alternate the landed code and this checkout, each run in its own process; print the ratio."""
    argv = [__file__, "--child", "--n", str(args.n), "--device", args.device]
    argv += ["--workers", str(args.workers)] if args.workers else []
    results: dict[str, list[dict]] = {}
    for _ in range(args.rounds):
        for variant in variants(args.base):
            results.setdefault(variant.name, []).append(measure(variant, argv))
    print(f"SDF grid {args.n}^3 on {args.device}, workers {args.workers or 'all'}: {args.rounds} rounds")
    report(results, ["msps", "sample_wall_s", "sample_cpu_s", "wall_s"], higher_is_better=("msps",))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--n", type=int, default=512)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--base", help="site folder of the landed main: compare it with this checkout")
    parser.add_argument("--rounds", type=int, default=3, help="alternations with --base")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.base:
        compare(args)
        return
    design = blob()
    coarse = wf.Grid.covering(design, 1.0)
    edge = max(coarse.shape[i] * coarse.voxel[i] for i in range(3))
    centre = [coarse.origin[i] + 0.5 * coarse.shape[i] * coarse.voxel[i] for i in range(3)]
    pitch = edge / args.n
    grid = wf.Grid(tuple(c - 0.5 * edge for c in centre), (pitch,) * 3, (args.n,) * 3)
    run(design, wf.Grid(grid.origin, grid.voxel, (16, 16, 4)), args.device, args.workers)  # load the kernel
    if args.child:  # one measurement for the comparison
        with Run() as timing:
            inside = run(design, grid, args.device, args.workers)
        child_result(msps=grid.count / timing.wall / 1e6, sample_wall_s=timing.wall, sample_cpu_s=timing.cpu,
                     inside=inside)
        return
    print(f"device {args.device}  grid {grid.shape} = {grid.count:.3e} samples")
    for _ in range(args.repeat):
        with Run() as timing:
            inside = run(design, grid, args.device, args.workers)
        print(f"   {timing.summary(grid.count)}  inside {inside}")


if __name__ == "__main__":
    main()
