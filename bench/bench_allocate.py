"""Allocation quality and speed: stochastic vs error diffusion vs blue noise on a gradient bar.

Prints, per method, the overall realised minus requested fraction, the mean absolute error of realised vs
requested rigid fraction in 8x8x8 and 8x8x1 windows, throughput (voxels/s, compile and tile generation
excluded), wall and process CPU seconds (with the load average) and peak RSS. On the CPU it then prints the
error-diffusion budget per stage in thread nanoseconds per voxel (best of ``--repeat``): the row carries
(found for a slab's first layer, moved and spread), the scan, the push-down fused into it and the per-tile
label counts the fidelity report takes. ``--body dome`` clips the bar to a dome (top surfaces everywhere).
``--shape bar`` is a 16-layer slab of the calibration bar's J750 layers (354 x 2362).
Usage: ``python bench/bench_allocate.py [--device cpu|cuda:0] [--shape NZ NY NX | --shape bar] [--body box|dome]
[--slab 16]``
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
import warp as wp
from budget import cpu_seconds, load_average

from wfab.kernels.allocate import make_allocator
from wfab.kernels.allocate.diffusion_scan import ALL_STAGES, CHECK_STAGE, SCAN_STAGE

BAR_SLAB = (16, 354, 2362)
"""16 layers of the calibration bar (100 x 30 mm at the J750's 600 x 300 dpi)."""

METHODS = {"stochastic": ("stochastic", {}),
           "error-diffusion 1 thread": ("error-diffusion", {"schedule": "sequential"}),
           "error-diffusion 2 threads": ("error-diffusion", {"schedule": "pipelined", "threads": 2}),
           "blue-noise": ("blue-noise", {})}
"""Rows of the table: (method, options); the two error-diffusion schedules give the same labels (checked)."""


def gradient_bar(shape: tuple[int, int, int], body: str = "box") -> tuple[np.ndarray, np.ndarray]:
    """Rigid fraction rising linearly along x from 0 to 1; two materials; all inside (``box``) or inside the
    upper half of an ellipsoid filling the grid (``dome``: a top surface in every layer, so row carries)."""
    rigid = np.broadcast_to(np.linspace(0, 1, shape[2], dtype=np.float32), shape)
    inside = np.ones(shape, np.uint8)
    if body == "dome":
        z, y, x = np.ogrid[: shape[0], : shape[1], : shape[2]]
        radii = ((x - shape[2] / 2) / (shape[2] / 2)) ** 2 + ((y - shape[1] / 2) / (shape[1] / 2)) ** 2
        inside = (radii + (z / shape[0]) ** 2 <= 1).astype(np.uint8)
    return np.stack([rigid, 1 - rigid], -1).astype(np.float32), inside


def window_error(labels: np.ndarray, requested: np.ndarray, inside: np.ndarray,
                 window: tuple[int, int, int]) -> float:
    """Mean |realised - requested| rigid fraction of the inside voxels over disjoint windows (wz, wy, wx)
    holding any."""
    cut = tuple(n // w * w for n, w in zip(labels.shape, window, strict=True))
    shape = [v for n, w in zip(cut, window, strict=True) for v in (n // w, w)]

    def blocks(a: np.ndarray) -> np.ndarray:
        return (a * inside)[: cut[0], : cut[1], : cut[2]].reshape(shape).sum((1, 3, 5), dtype=np.float64)

    count = blocks(np.ones(labels.shape))
    used = count > 0
    realised, wanted = blocks(labels == 1)[used], blocks(requested)[used]
    return float(np.mean(np.abs(realised - wanted) / count[used]))


def run(
    method: str, fractions_d: list, inside_d: list, shape, slab: int, device: str, **options
) -> tuple[np.ndarray, float]:
    """Labels the bar slab by slab on the device; returns labels and seconds of allocation."""
    if device != "cpu" and options.get("schedule") in ("sequential", "pipelined"):
        options = {}  # the device's own schedule
    alloc = make_allocator(method, shape, 2, seed=1, device=device, **options)
    warm = make_allocator(method, (2, 8, 8), 2, seed=1, device=device)
    warm.allocate(np.full((2, 8, 8, 2), 0.5, np.float32), np.ones((2, 8, 8), np.uint8), 0)
    outs = [wp.empty(f.shape[:3], dtype=wp.uint8, device=device) for f in fractions_d]
    wp.synchronize_device(device)
    start, cpu, own = time.perf_counter(), cpu_seconds(), time.thread_time()
    for i, (f, m, out) in enumerate(zip(fractions_d, inside_d, outs, strict=True)):
        alloc.allocate(f, m, i * slab, out=out)
    wp.synchronize_device(device)
    seconds = time.perf_counter() - start
    if getattr(alloc, "schedule", "") == "pipelined":  # the critical path: the busier thread's CPU seconds
        print(f"   pipelined threads' CPU s: caller {time.thread_time() - own:.3f}, helper {alloc.helper_seconds:.3f}")
    return np.concatenate([o.numpy() for o in outs]), seconds, cpu_seconds() - cpu


def diffusion_budget(fractions: np.ndarray, inside: np.ndarray, slab: int, repeat: int) -> dict[str, float]:
    """Thread ns per voxel of each stage of the CPU error-diffusion scan (differences of runs of stage subsets;
    best of ``repeat``), labelling the second slab (layers ``[slab, 2 slab)``) after the first."""
    shape = (2 * slab, *inside.shape[1:])
    fractions, inside = np.resize(fractions, (*shape, 2)), np.resize(inside, shape)
    runs = {"check": CHECK_STAGE, "check+scan": CHECK_STAGE | SCAN_STAGE, "all": ALL_STAGES, "all+tiles": ALL_STAGES}
    best = dict.fromkeys(runs, float("inf"))
    alloc = make_allocator("error-diffusion", shape, 2, seed=1, device="cpu", validate=False, schedule="sequential")
    for _ in range(repeat):
        for name, stages in runs.items():
            alloc.stages = ALL_STAGES
            alloc.allocate(fractions[:slab], inside[:slab], 0)
            alloc.stages = stages
            start = time.thread_time()
            if name == "all+tiles":
                alloc.allocate_counting(fractions[slab:], inside[slab:], slab, 8)
            else:
                alloc.allocate(fractions[slab:], inside[slab:], slab)
            best[name] = min(best[name], 1e9 * (time.thread_time() - start) / inside[slab:].size)
    return {"row carries": best["check"], "scan": best["check+scan"] - best["check"],
            "push-down (fused)": best["all"] - best["check+scan"], "tile counts": best["all+tiles"] - best["all"],
            "total": best["all+tiles"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--shape", nargs="+", default=["32", "128", "256"], help="NZ NY NX, or bar")
    parser.add_argument("--slab", type=int, default=16)
    parser.add_argument("--body", default="box", choices=["box", "dome"])
    parser.add_argument("--repeat", type=int, default=3, help="runs per stage of the error-diffusion budget")
    args = parser.parse_args()
    wp.config.quiet = True
    shape = BAR_SLAB if args.shape == ["bar"] else tuple(int(n) for n in args.shape)
    fractions, inside = gradient_bar(shape, args.body)
    fractions_d = [
        wp.array(fractions[z : z + args.slab], device=args.device) for z in range(0, shape[0], args.slab)
    ]
    inside_d = [
        wp.array(inside[z : z + args.slab], device=args.device) for z in range(0, shape[0], args.slab)
    ]
    print(f"gradient bar {shape} (z, y, x), {np.prod(shape) / 1e6:.2f} Mvoxels, device {args.device}")
    print(f"{'method':26s} {'MAE 8x8x8':>10s} {'MAE 8x8x1':>10s} {'fraction':>9s} {'Mvox/s':>9s} {'wall s':>8s} "
          f"{'cpu s':>8s} {'ns/vox cpu':>10s}  load")
    diffused = []
    for name, (method, options) in METHODS.items():
        labels, seconds, cpu = run(method, fractions_d, inside_d, shape, args.slab, args.device, **options)
        if method == "error-diffusion":
            diffused.append(labels)
        print(
            f"{name:26s} {window_error(labels, fractions[..., 0], inside, (8, 8, 8)):10.4f} "
            f"{window_error(labels, fractions[..., 0], inside, (1, 8, 8)):10.4f} "
            f"{(labels == 1)[inside == 1].mean() - fractions[..., 0][inside == 1].mean():+9.5f} "
            f"{np.prod(shape) / seconds / 1e6:9.2f} {seconds:8.3f} {cpu:8.3f} {1e9 * cpu / np.prod(shape):10.1f}  "
            f"{load_average()}"
        )
    if not np.array_equal(*diffused):
        raise SystemExit("the error-diffusion schedules gave different labels")
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    if args.device == "cpu":
        budget = diffusion_budget(fractions, inside, args.slab, args.repeat)
        print(f"error-diffusion budget, thread ns/voxel (best of {args.repeat}, {load_average()}): "
              + "  ".join(f"{stage} {ns:.1f}" for stage, ns in budget.items()))


if __name__ == "__main__":
    main()
