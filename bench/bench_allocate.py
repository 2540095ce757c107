"""Allocation quality and speed: stochastic vs error diffusion vs blue noise on a gradient bar.

Prints, per method, the overall realised minus requested fraction, the mean absolute error of realised vs
requested rigid fraction in 8x8x8 and 8x8x1 windows, throughput (voxels/s, compile and tile generation
excluded), wall and process CPU seconds (with the load average) and peak RSS.
Usage: ``python bench/bench_allocate.py [--device cpu|cuda:0] [--shape NZ NY NX] [--slab 16]``
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
import warp as wp
from budget import cpu_seconds, load_average

from wfab.kernels.allocate import make_allocator

METHODS = ("stochastic", "error-diffusion", "blue-noise")


def gradient_bar(shape: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Rigid fraction rising linearly along x from 0 to 1; two materials; all inside."""
    rigid = np.broadcast_to(np.linspace(0, 1, shape[2], dtype=np.float32), shape)
    return np.stack([rigid, 1 - rigid], -1).astype(np.float32), np.ones(shape, np.uint8)


def window_error(labels: np.ndarray, requested: np.ndarray, window: tuple[int, int, int]) -> float:
    """Mean |realised - requested| rigid fraction over disjoint windows (wz, wy, wx)."""
    cut = tuple(n // w * w for n, w in zip(labels.shape, window, strict=True))
    shape = [v for n, w in zip(cut, window, strict=True) for v in (n // w, w)]

    def blocks(a: np.ndarray) -> np.ndarray:
        return a[: cut[0], : cut[1], : cut[2]].reshape(shape).mean((1, 3, 5))

    return float(
        np.abs(blocks((labels == 1).astype(np.float64)) - blocks(requested.astype(np.float64))).mean()
    )


def run(
    method: str, fractions_d: list, inside_d: list, shape, slab: int, device: str
) -> tuple[np.ndarray, float]:
    """Labels the bar slab by slab on the device; returns labels and seconds of allocation."""
    alloc = make_allocator(method, shape, 2, seed=1, device=device)
    warm = make_allocator(method, (2, 8, 8), 2, seed=1, device=device)
    warm.allocate(np.full((2, 8, 8, 2), 0.5, np.float32), np.ones((2, 8, 8), np.uint8), 0)
    outs = [wp.empty(f.shape[:3], dtype=wp.uint8, device=device) for f in fractions_d]
    wp.synchronize_device(device)
    start, cpu = time.perf_counter(), cpu_seconds()
    for i, (f, m, out) in enumerate(zip(fractions_d, inside_d, outs, strict=True)):
        alloc.allocate(f, m, i * slab, out=out)
    wp.synchronize_device(device)
    seconds = time.perf_counter() - start
    return np.concatenate([o.numpy() for o in outs]), seconds, cpu_seconds() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--shape", type=int, nargs=3, default=(32, 128, 256))
    parser.add_argument("--slab", type=int, default=16)
    args = parser.parse_args()
    wp.config.quiet = True
    shape = tuple(args.shape)
    fractions, inside = gradient_bar(shape)
    fractions_d = [
        wp.array(fractions[z : z + args.slab], device=args.device) for z in range(0, shape[0], args.slab)
    ]
    inside_d = [
        wp.array(inside[z : z + args.slab], device=args.device) for z in range(0, shape[0], args.slab)
    ]
    print(f"gradient bar {shape} (z, y, x), {np.prod(shape) / 1e6:.2f} Mvoxels, device {args.device}")
    print(f"{'method':16s} {'MAE 8x8x8':>10s} {'MAE 8x8x1':>10s} {'fraction':>9s} {'Mvox/s':>9s} {'wall s':>8s} "
          f"{'cpu s':>8s} {'ns/vox cpu':>10s}  load")
    for method in METHODS:
        labels, seconds, cpu = run(method, fractions_d, inside_d, shape, args.slab, args.device)
        print(
            f"{method:16s} {window_error(labels, fractions[..., 0], (8, 8, 8)):10.4f} "
            f"{window_error(labels, fractions[..., 0], (1, 8, 8)):10.4f} "
            f"{(labels == 1).mean() - fractions[..., 0].mean():+9.5f} "
            f"{np.prod(shape) / seconds / 1e6:9.2f} {seconds:8.3f} {cpu:8.3f} {1e9 * cpu / np.prod(shape):10.1f}  "
            f"{load_average()}"
        )
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
