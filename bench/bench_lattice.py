"""Lattice sampling rate against a plain TPMS: voxels per second through ``wf.sample_grid`` on one device.

    python bench/bench_lattice.py [--device cpu] [--size 40] [--voxel 0.25]

Rows (a cube of ``--size`` mm, 8 mm cells, walls 0.8 mm): ``plain gyroid`` (the built-in constant primitive
``wf.gyroid`` & box), ``gyroid_sheet`` (the lattice family's constant primitive: Lipschitz and second-order
distance bounds), ``lattice uniform`` (``wf.lattice`` with a thickness field of D and a 1.2 mm skin),
``lattice graded`` (the same with a cell size field of x: the smooth cell map, 3 Gauss nodes per axis),
``octet uniform`` (struts). Each row is timed after a warm-up (kernel compile), load average printed.
"""

from __future__ import annotations

import argparse
import os
import time

import wfab as wf
from wfab.design.geometry import Shape
from wfab.design.primitives import primitive_node


def designs(size: float) -> dict:
    body = wf.box(size)
    wall = 0.8 + 0.4 * wf.smoothstep(-4.0, 0.0, wf.D)
    return {
        "plain gyroid": body & wf.gyroid(8.0, 0.8),
        "gyroid_sheet": body & Shape(primitive_node("gyroid_sheet", (8.0, 0.8))),
        "lattice uniform": wf.lattice(body, "gyroid", cell=8.0, thickness=wall, skin=1.2),
        "lattice graded": wf.lattice(body, "gyroid", cell=6.0 + 4.0 * wf.smoothstep(-size / 2, size / 2, wf.X),
                                     thickness=wall, skin=1.2),
        "octet uniform": wf.lattice(body, "octet", cell=8.0, thickness=wall, skin=1.2),
    }


def rate(design, voxel: float, device: str) -> tuple[float, int]:
    def run() -> int:
        return sum(slab.sdf.size for slab in wf.sample_grid(design, voxel=voxel, device=device))

    run()
    start = time.perf_counter()
    count = run()
    return count / (time.perf_counter() - start), count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--size", type=float, default=40.0)
    parser.add_argument("--voxel", type=float, default=0.25)
    args = parser.parse_args()
    print(f"load before {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores, device {args.device}")
    baseline = None
    for name, design in designs(args.size).items():
        per_second, count = rate(design, args.voxel, args.device)
        baseline = baseline or per_second
        print(f"{name:16s} {count:>10d} voxels  {per_second / 1e6:7.2f} M/s  {per_second / baseline:5.2f} x plain")
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
