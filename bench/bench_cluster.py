"""Benchmark: one inkjet compile on 1..N local Dask workers against the single-process compile, and a model of
a tray-size job on a cluster from the per-stage rates measured here.

The job is the Shore A 65 -> 85 bar (translated to J750 fractions in the kernel) at the J750 grid. Each
cluster run is checked byte for byte against the single-process output (every slice hashed). Local workers
share this machine's cores, so on a 2-core box the scaling is flat or worse (the processes compete for the
same two cores); the figure that transfers to a cluster is the per-stage cost per voxel.

Model (``--tray``, default the J850 tray 490 x 390 x 200 mm at 600 x 300 dpi x 0.014 mm): core seconds per
voxel of the kernel (sample + allocate + fidelity), deflate and write, measured single-process (process CPU
seconds split by the stages' thread seconds: thread seconds alone swell when other work shares the cores),
give the core-seconds of the tray and so the CPU nodes of ``--node-cores`` cores needed for ``--minutes``,
assuming the z-ranges spread evenly; a row for nodes like this machine at its measured end-to-end rate;
and ``--node-rate`` adds a row for nodes of an end-to-end rate measured elsewhere (one GPU host, say).
Output size and write bandwidth per node follow from the bytes per pixel written here (the tray is assumed
to compress like this part). Error diffusion runs its z-ranges as a chain, so it does not scale with nodes.
Usage: python bench/bench_cluster.py [--size 60,30,4] [--workers 1,2,3] [--dither stochastic] [--device cpu]
       [--node-cores 64] [--node-rate VOXELS_PER_S] [--minutes 10]
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import shutil
import time
from pathlib import Path

from bench_inkjet import shore_body
from budget import Run, folder_bytes, stage_table

import wfab as wf

J850_HQ = (25.4 / 600, 25.4 / 300, 0.014)
KERNEL_STAGES = ("kernel_thread_s", "allocate_s", "fidelity_s")


def slice_hashes(out: Path) -> list[str]:
    return [hashlib.sha256(path.read_bytes()).hexdigest() for path in sorted(out.glob("slice_*.png"))]


def compile_once(design, out: Path, args, client=None) -> tuple[dict, Run]:
    with Run() as run:
        manifest = wf.compile(design, "inkjet", out, dither=args.dither, device=args.device, gcvf=False,
                              force=True, client=client).to_dict()
    return manifest, run


def scaling(design, args, single: Path, voxels: int, single_wall: float) -> None:
    """Compile on 1..N local workers; wall, speed-up and byte identity against the single-process run."""
    from distributed import Client

    from wfab.compilers.cluster import local_cluster

    expected = slice_hashes(single)
    for count in (int(v) for v in args.workers.split(",")):
        started = time.perf_counter()
        cluster = local_cluster(count)
        with Client(cluster) as client:
            client.wait_for_workers(count)
            up = time.perf_counter() - started
            wf.compile(design, "inkjet", Path(args.out) / "warm-cluster", coarse=True, device=args.device,
                       gcvf=False, force=True, client=client)  # every worker loads the kernel
            out = Path(args.out) / f"cluster-{count}"
            manifest, run = compile_once(design, out, args, client)
        cluster.close()
        same = "identical" if slice_hashes(out) == expected else "DIFFERENT"
        print(f"{count} worker(s): start {up:5.1f} s  {run.summary(voxels, folder_bytes(out))}  "
              f"speed-up {single_wall / run.wall:4.2f}x  tasks {manifest['timings']['cluster_tasks']}  slices {same}")
        shutil.rmtree(out, ignore_errors=True)


def rates(manifest: dict, written: int, cpu_seconds: float) -> dict[str, float]:
    """Core-seconds per voxel of each stage and bytes per pixel, from a single-process run: its process CPU
    seconds split in the stages' shares of thread seconds (thread seconds alone swell when other work shares
    the cores; CPU seconds do not)."""
    timings, voxels = manifest["timings"], manifest["voxels"]["grid"]
    threads = {"kernel": sum(timings.get(name, 0.0) for name in KERNEL_STAGES),
               "deflate": timings["encode_thread_s"], "write": timings["write_thread_s"]}
    allocate_share = timings.get("allocate_s", 0.0) / max(threads["kernel"], 1e-12)
    total = max(sum(threads.values()), 1e-12)
    per_voxel = {stage: cpu_seconds * share / total / voxels for stage, share in threads.items()}
    return {**per_voxel, "allocate": per_voxel["kernel"] * allocate_share, "bytes_per_pixel": written / voxels}


def tray_voxels(tray: tuple[float, float, float], pitch=J850_HQ) -> tuple[int, int, int]:
    return tuple(math.ceil(size / step - 1e-9) for size, step in zip(tray, pitch, strict=True))


def model(per_voxel: dict[str, float], args, device: str, wall_rate: float) -> None:
    """Nodes, bandwidth and output of the tray job from the measured per-voxel costs."""
    nx, ny, nz = tray_voxels(tuple(float(v) for v in args.tray.split(",")))
    voxels, seconds = nx * ny * nz, args.minutes * 60
    output = voxels * per_voxel["bytes_per_pixel"]
    encode_core_s = voxels * (per_voxel["deflate"] + per_voxel["write"])
    print(f"\ntray model: {nx} x {ny} x {nz} = {voxels:.3e} voxels, {nz} slices of {nx} x {ny} px, "
          f"target {args.minutes:g} min; measured on {device}: kernel {per_voxel['kernel'] * 1e9:.2f} ns, "
          f"deflate {per_voxel['deflate'] * 1e9:.2f} ns, write {per_voxel['write'] * 1e9:.2f} ns per voxel "
          f"(core seconds), {per_voxel['bytes_per_pixel']:.3f} bytes per pixel")
    print(f"{'node':34s} {'nodes':>6s} {'per node out':>13s} {'write MB/s/node':>16s} {'total out':>10s}")
    cores = args.node_cores
    _row(f"CPU, {cores} cores (rates here)", math.ceil((voxels * per_voxel["kernel"] + encode_core_s) /
                                                       (cores * seconds)), output, seconds)
    here = f"this machine ({os.cpu_count()} cores, wall)"
    _row(here, math.ceil(voxels / (wall_rate * seconds)), output, seconds)
    node_rate = args.node_rate
    if node_rate:
        _row(f"node at {node_rate:.2e} voxels/s", math.ceil(voxels / (node_rate * seconds)), output, seconds)
    print(f"(+ {output / 1e9:.0f} GB more with the .gcvf archive, written by the client alone: "
          f"{output / seconds / 1e6:.0f} MB/s from one machine)")
    if per_voxel["allocate"]:
        print(f"error diffusion runs its z-ranges in a chain, so its allocation ({per_voxel['allocate'] * 1e9:.1f} ns "
              f"per voxel here) is serial whatever the nodes: {voxels * per_voxel['allocate'] / 3600:.0f} h for "
              f"the tray on one such core; the rows above hold for stochastic and blue noise")


def _row(name: str, nodes: int, output: float, seconds: float) -> None:
    print(f"{name:34s} {nodes:6d} {output / nodes / 1e9:10.1f} GB {output / nodes / seconds / 1e6:16.0f} "
          f"{output / 1e9:7.0f} GB")


def parse() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--size", default="60,30,4", help="bar size, mm")
    parser.add_argument("--workers", default="1,2,3", help="local worker counts to run")
    parser.add_argument("--dither", default="stochastic")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", default="/tmp/wfab-bench-cluster")
    parser.add_argument("--tray", default="490,390,200", help="tray job size, mm")
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--node-cores", type=int, default=64)
    parser.add_argument("--node-rate", type=float, default=0.0,
                        help="end-to-end voxels/s of one node measured elsewhere (e.g. one GPU host)")
    return parser.parse_args()


def main() -> None:
    args = parse()
    design = shore_body(tuple(float(v) for v in args.size.split(",")))
    Path(args.out).mkdir(parents=True, exist_ok=True)
    wf.compile(design, "inkjet", Path(args.out) / "warm", coarse=True, device=args.device, gcvf=False, force=True)
    single = Path(args.out) / "single"
    manifest, run = compile_once(design, single, args)
    voxels, written = manifest["voxels"]["grid"], folder_bytes(single)
    print(f"{args.dither} {args.size} mm on {args.device} ({os.cpu_count()} cores), {voxels:.3e} voxels")
    print(f"single process: {run.summary(voxels, written)}")
    print("   stages:", stage_table(manifest["timings"]))
    if args.workers:
        scaling(design, args, single, voxels, run.wall)
    model(rates(manifest, written, run.cpu), args, args.device, voxels / run.wall)
    shutil.rmtree(args.out, ignore_errors=True)


if __name__ == "__main__":
    main()
