"""Benchmark: the paper's insole (examples/13_insole.py, 290 x 105 x 31 mm) to foaming-TPU G-code.

Prints wall time, per-stage times (layer grids, contours and infill, ordering, sampling, process, writing),
layer-grid samples/s, G-code lines/s, peak RSS and the process report summary. A first small compile loads
the kernels outside the timing. Usage:
python bench/bench_mex.py [--device cpu|cuda] [--pitch-fraction 1.0] [--printer generic_marlin]
"""

from __future__ import annotations

import argparse
import json
import resource
import runpy
import tempfile
import time
from pathlib import Path

import wfab as wf

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", default=None)
    parser.add_argument("--pitch-fraction", type=float, default=1.0)
    parser.add_argument("--printer", default="generic_marlin")
    args = parser.parse_args()
    design = runpy.run_path(str(ROOT / "examples" / "13_insole.py"))["design"]
    with tempfile.TemporaryDirectory() as folder:
        warm = wf.box((20, 10, 1)).with_attribute("shore_hardness", 70.0)
        wf.compile(warm, "mex", Path(folder) / "warm.gcode", workflow="foaming-tpu", device=args.device)
        out = Path(folder) / "insole.gcode"
        start = time.perf_counter()
        manifest = wf.compile(design, "mex", out, workflow="foaming-tpu", device=args.device,
                              pitch_fraction=args.pitch_fraction, printer=args.printer)
        wall = time.perf_counter() - start
        lines = sum(1 for _ in out.open())
        size = out.stat().st_size
    report = manifest.data["report"]
    grid_samples = _grid_samples(manifest)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"insole -> G-code: wall {wall:.2f} s (planning and writing {report['wall_seconds']:.2f} s), "
          f"peak RSS {peak:.0f} MiB, device {args.device or 'auto'}")
    print(f"layers {report['layers']}, layer-grid samples {grid_samples:.3e} "
          f"({grid_samples / max(report['stage_seconds']['layer grids'], 1e-9) / 1e6:.1f} M samples/s incl. "
          f"in-plane distance), G-code {lines} lines / {size / 1e6:.1f} MB ({lines / wall:.0f} lines/s)")
    print("stage seconds:", json.dumps(report["stage_seconds"]))
    print(manifest.data["summary"])


def _grid_samples(manifest) -> float:
    grid = manifest.data["layer_grid"]
    return float(grid["shape_xy"][0] * grid["shape_xy"][1] * grid["layers"])


if __name__ == "__main__":
    main()
