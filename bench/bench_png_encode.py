"""Benchmark RGBA slice PNG encoding: each compressor, Pillow as a baseline, and worker scaling.

Content: a J750-size slice (2364 x 354 px) and a 3759 x 1547 slice, two materials mixed by a smooth
random gradient (material 2's share grows along x, wobbling along y) with an empty band on the
left, like a stochastic Vero/Agilus30 export. Prints Mpx/s, MB/s of raw RGBA, bytes per slice,
wall time and peak RSS.

    python bench/bench_png_encode.py [--slices 16] [--workers 1 2 4]
"""

from __future__ import annotations

import argparse
import io
import os
import resource
import tempfile
import time

import numpy as np
from PIL import Image

from wfab.compilers.shared.png_stack import (
    SliceStackWriter,
    available_compressors,
    encode_slice,
    filtered_rows,
    palette_lut,
)

PALETTE = np.array([[255, 255, 255, 255], [240, 240, 240, 255], [255, 140, 0, 255]], dtype=np.uint8)
SIZES = {"J750 2364x354": (354, 2364), "3759x1547": (1547, 3759)}


def gradient_labels(height: int, width: int, seed: int = 0) -> np.ndarray:
    """Two materials whose mix varies smoothly, 20 % of the width empty."""
    rng = np.random.default_rng(seed)
    iy, ix = np.mgrid[0:height, 0:width]
    share = np.clip(ix / width + 0.2 * np.sin(iy / 60.0), 0.0, 1.0)
    labels = 1 + (rng.random((height, width)) < share).astype(np.uint8)
    labels[:, : width // 5] = 0
    return labels


def best_time(function, repeats: int) -> tuple[float, object]:
    """Fastest of ``repeats`` calls (seconds) and the last result."""
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def report(label: str, seconds: float, pixels: int, size: int | None) -> None:
    """Print one line: throughput in Mpx/s and raw-RGBA MB/s, ms per slice, compressed size."""
    extra = f"  {size / 1e6:6.2f} MB/slice" if size is not None else ""
    print(f"  {label:<28} {pixels / seconds / 1e6:8.1f} Mpx/s {4 * pixels / seconds / 1e6:8.1f} MB/s"
          f"  {seconds * 1e3:7.1f} ms{extra}")


def single_thread(labels: np.ndarray, repeats: int) -> None:
    lut, pixels = palette_lut(PALETTE), labels.size
    seconds, _ = best_time(lambda: filtered_rows(labels, lut), repeats)
    report("row prep (LUT+flip+Sub)", seconds, pixels, None)
    for compressor in available_compressors().values():
        seconds, data = best_time(lambda c=compressor: encode_slice(labels, lut, c), repeats)
        report(f"{compressor.name} level {compressor.level}", seconds, pixels, len(data))
    rgba = PALETTE[labels[::-1]]
    seconds, data = best_time(lambda: _pillow_png(rgba), repeats)
    report("Pillow RGBA level 1", seconds, pixels, len(data))


def _pillow_png(rgba: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(rgba, "RGBA").save(buffer, format="PNG", compress_level=1)
    return buffer.getvalue()


def stack_scaling(labels: np.ndarray, slices: int, worker_counts: list[int]) -> None:
    slab = np.broadcast_to(labels, (slices, *labels.shape))
    for compressor in available_compressors():
        for workers in worker_counts:
            with tempfile.TemporaryDirectory() as folder:
                start = time.perf_counter()
                with SliceStackWriter(folder, "slice_", PALETTE, workers=workers, min_slices=1,
                                      compressor=compressor) as writer:
                    writer.write_slab(slab)
                seconds = time.perf_counter() - start
            report(f"stack {compressor} x{workers} threads", seconds / slices, labels.size, None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slices", type=int, default=16, help="slices per stack run")
    parser.add_argument("--workers", type=int, nargs="+", default=sorted({1, 2, os.cpu_count() or 1}))
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    start = time.perf_counter()
    print(f"cores: {os.cpu_count()}; compressors: {', '.join(available_compressors())}")
    for name, (height, width) in SIZES.items():
        labels = gradient_labels(height, width)
        print(f"{name} ({labels.size / 1e6:.2f} Mpx), one thread:")
        single_thread(labels, args.repeats)
        print(f"{name}, stack of {args.slices} (per slice, writing files):")
        stack_scaling(labels, args.slices, args.workers)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"wall {time.perf_counter() - start:.1f} s, peak RSS {peak_mb:.0f} MB")


if __name__ == "__main__":
    main()
