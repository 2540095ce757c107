"""Throughput of in-kernel translation: the calibration bar sampled for volume fractions on the J750 grid,
with the fractions authored directly vs derived from Shore hardness by the j750_shore model.

Usage: python bench/bench_translation.py [--layers N] [--device cpu|cuda:0] [--repeat R]
Prints M samples/s, wall time and peak RSS for both designs (the first pass, which compiles, is not timed).
"""

from __future__ import annotations

import argparse
import resource
import time

import wfab as wf
from wfab.kernels.grid import Grid
from wfab.translation.calibration.shore_j750 import j750_shore_to_fractions
from wfab.translation.resolver import resolve

VOXEL = (25.4 / 600, 25.4 / 300, 0.027)
SHORE = wf.linear(65, 85, (-38, 0, 0), (38, 0, 0))


def designs() -> dict[str, wf.Shape]:
    """The bar with fractions authored (the fit written as a field) and the bar through translation."""
    bar = wf.box((100, 30, 10))
    t = (wf.clamp(SHORE, 40.8, 91.0) - 40.8) / 50.2
    coefficients = (0.32475523376581805, -1.8204601795590427, 8.1784959960151813, -12.817591131290254,
                    7.2256659180021314)
    bridge = coefficients[-1]
    for c in reversed(coefficients[:-1]):
        bridge = bridge * t + c
    agilus = wf.clamp(1.0 - 0.35 * t + t * (1.0 - t) * bridge, 0.65, 1.0)
    authored = bar.with_attribute("volume_fractions", wf.fractions(agilus30=agilus, vero=1.0 - agilus))
    translated = resolve(bar.with_attribute("shore_hardness", SHORE), {"volume_fractions"}, "j750")
    return {"authored fractions": authored, "shore -> j750_shore": translated}


def run(design, grid: Grid, device: str) -> float:
    started = time.perf_counter()
    for _ in wf.sample_grid(design, grid, ["volume_fractions"], device=device):
        pass
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--layers", type=int, default=8, help="layers of the 370-layer grid to sample")
    parser.add_argument("--device", default=None)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    full = Grid.covering(designs()["authored fractions"], VOXEL)
    grid = Grid(full.origin, full.voxel, (full.shape[0], full.shape[1], min(args.layers, full.shape[2])))
    print(f"grid {grid.shape} of full {full.shape} ({grid.count / 1e6:.1f} M samples per pass)")
    _, vero, _ = j750_shore_to_fractions([65.0, 85.0])
    print(f"check: Vero at 65/85 A = {vero[0]:.4f}/{vero[1]:.4f}")
    for label, design in designs().items():
        run(design, Grid(grid.origin, grid.voxel, (grid.shape[0], grid.shape[1], 1)), args.device)  # compile
        best = min(run(design, grid, args.device) for _ in range(args.repeat))
        print(f"{label:22s} {grid.count / best / 1e6:8.1f} M samples/s  wall {best:.3f} s")
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
