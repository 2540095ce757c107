"""Benchmark: foaming-TPU extrusion of the calibration bar (examples/12) and the insole (examples/13).

For each job: compile wall time, per-stage times, peak RSS, G-code size; then the G-code is replayed with a
first-order nozzle 1.5x slower than the profile's (tests/compilers/gcode_replay.py, written independently of
the writer): share of the body's path within +-2 and +-3 degC of the request, M104 per minute, the highest melt
throughput; and the print-time cost against the same part printed at one hardness (the uniform print, 75 A).
A first small compile loads the kernels outside the timing. Usage:
python bench/bench_mex.py [--device cpu|cuda] [--jobs bar,insole] [--coarse]

``--compare OLD_SITE`` instead times the CLI, ``wfab compile examples/13_insole.py --target mex --workflow
foaming-tpu``, alternating the code installed at OLD_SITE (run with ``PYTHONPATH=OLD_SITE`` from a folder
outside the checkout) and this checkout, ``--rounds`` times each: per run the whole process's wall and CPU
seconds (user + system), its peak RSS, the compile's per-stage times (report.json) and the G-code's SHA-256;
then the ratios old / new of the medians and the load average before and after. The two G-codes must be
byte-identical (the run fails otherwise):
python bench/bench_mex.py --compare /tmp/base-site [--rounds 3] [--example 13_insole.py]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import resource
import runpy
import statistics
import sys
import tempfile
import time
from pathlib import Path

from compare import measure, variants

import wfab as wf

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "compilers"))
from gcode_replay import replay  # noqa: E402

SLOWER = 1.5
JOBS = {"bar": "12_foaming_tpu_bar.py", "insole": "13_insole.py"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", default=None)
    parser.add_argument("--jobs", default="bar,insole")
    parser.add_argument("--coarse", action="store_true")
    parser.add_argument("--compare", metavar="OLD_SITE", help="alternate the code at OLD_SITE and this checkout")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--example", default=JOBS["insole"])
    args = parser.parse_args()
    if args.compare:
        compare(Path(args.compare), args.rounds, args.example, args.device or "cpu")
        return
    thermal = json.loads((ROOT / "compilers" / "mex" / "data" / "generic_marlin.json").read_text())["thermal"]
    with tempfile.TemporaryDirectory() as folder:
        warm = wf.box((20, 10, 1)).with_attribute("shore_hardness", 70.0)
        wf.compile(warm, "mex", Path(folder) / "warm.gcode", workflow="foaming-tpu", device=args.device)
        for name in args.jobs.split(","):
            design = runpy.run_path(str(ROOT / "examples" / JOBS[name]))["design"]
            graded = _run(design, Path(folder) / f"{name}.gcode", args, thermal)
            uniform = _run(design.with_attribute("shore_hardness", 75.0), Path(folder) / f"{name}-uniform.gcode",
                           args, thermal)
            _print(name, graded, uniform)
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB, "
          f"load {os.getloadavg()[0]:.1f}, device {args.device or 'auto'}")


def _run(design, out: Path, args, thermal) -> dict:
    start = time.perf_counter()
    cpu = time.process_time()
    manifest = wf.compile(design, "mex", out, workflow="foaming-tpu", device=args.device, coarse=args.coarse)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    played = replay(out, SLOWER * thermal["tau_heat_s"], SLOWER * thermal["tau_cool_s"])
    resolved = wf.resolve(design, {"temperature", "flow_rate"}, "foaming-tpu")
    points = played.mid - manifest.data["offset_mm"]
    points[:, 2] -= 0.1
    requested = wf.sample(resolved, points, ["temperature"]).values["temperature"]
    error = abs(played.nozzle - requested)
    total = played.length.sum()
    timed = played.length >= 0.05
    return {"wall": wall, "cpu": cpu, "report": manifest.data["report"], "bytes": out.stat().st_size,
            "within2": played.length[error <= 2].sum() / total, "within3": played.length[error <= 3].sum() / total,
            "m104_min": played.m104 / (played.print_seconds / 60), "seconds": played.print_seconds,
            "melt": float((played.e[timed] * math.pi * 1.75 ** 2 / 4 / played.seconds[timed]).max()),
            "retractions": played.retractions}


def _print(name: str, graded: dict, uniform: dict) -> None:
    r = graded["report"]
    print(f"{name}: compile {graded['wall']:.2f} s wall ({graded['cpu']:.2f} CPU-s), {r['layers']} layers, "
          f"G-code {graded['bytes'] / 1e6:.1f} MB; stages {json.dumps(r['stage_seconds'])}")
    print(f"  replayed (nozzle {SLOWER}x slower): {100 * graded['within2']:.1f} % of the body's path within +-2 degC, "
          f"{100 * graded['within3']:.1f} % within +-3 degC; {graded['m104_min']:.1f} M104/min; melt max "
          f"{graded['melt']:.2f} mm3/s; {graded['retractions']} retractions")
    print(f"  print time {graded['seconds'] / 60:.1f} min vs uniform {uniform['seconds'] / 60:.1f} min "
          f"({graded['seconds'] / uniform['seconds']:.3f}x); uniform compile {uniform['wall']:.2f} s wall")


def compare(old_site: Path, rounds: int, example: str, device: str) -> None:
    """Old and new CLI compiles of ``example``, alternating, in fresh processes (see the module docstring)."""
    load_before = os.getloadavg()
    runs = {"old": [], "new": []}
    with tempfile.TemporaryDirectory() as folder:
        for name in ("old", "new"):  # warm: kernels compiled and cached before anything is timed
            _cli(name, old_site, ROOT / "examples" / "01_sphere.py", Path(folder) / f"warm-{name}", device)
        for i in range(rounds):
            for name in (("old", "new") if i % 2 == 0 else ("new", "old")):
                run = _cli(name, old_site, ROOT / "examples" / example, Path(folder) / f"{name}-{i}", device)
                runs[name].append(run)
                print(f"{name} round {i}: {run['wall']:.2f} s wall, {run['cpu']:.2f} CPU-s, peak RSS "
                      f"{run['rss_mib']:.0f} MiB, load {run['load']}; stages {json.dumps(run['stages'])}",
                      flush=True)
    hashes = {r["sha256"] for r in runs["old"] + runs["new"]}
    med = {name: {k: statistics.median(r[k] for r in rs) for k in ("wall", "cpu", "rss_mib")}
           for name, rs in runs.items()}
    stages = {name: {k: statistics.median(r["stages"][k] for r in rs) for k in rs[0]["stages"]}
              for name, rs in runs.items()}
    print(f"{example} to G-code, medians of {rounds} (old = {old_site}, new = {ROOT}):")
    for key, unit in (("wall", "s wall"), ("cpu", "CPU-s"), ("rss_mib", "MiB peak RSS")):
        print(f"  {key}: old {med['old'][key]:.2f}, new {med['new'][key]:.2f} {unit}; old/new "
              f"{med['old'][key] / max(med['new'][key], 1e-9):.2f}x")
    print("  stages (s), old -> new: " + ", ".join(f"{k} {stages['old'][k]:.2f} -> {stages['new'][k]:.2f}"
                                                for k in stages["old"]))
    print(f"  G-code identical: {len(hashes) == 1} ({sorted(hashes)[0][:16]}); load average before "
          f"{load_before[0]:.1f} / {load_before[1]:.1f}, after {os.getloadavg()[0]:.1f} / {os.getloadavg()[1]:.1f}")
    if len(hashes) != 1:
        raise SystemExit("the old and new G-code differ")


def _cli(name: str, old_site: Path, design: Path, out: Path, device: str) -> dict:
    """One ``wfab compile`` in a fresh process: the old code from ``old_site``, else this checkout."""
    command = ["-m", "wfab", "compile", str(design), "--target", "mex", "--workflow", "foaming-tpu", "-o", str(out),
               "--device", device, "--quiet"]
    try:
        run = measure(variants(str(old_site) if name == "old" else None)[0], command, timeout=1800)
    except RuntimeError as error:
        raise SystemExit(f"{name}: wfab compile failed: {str(error)[-400:]}") from error
    report = json.loads((out / "report.json").read_text())
    return {"wall": run["wall_s"], "cpu": run["cpu_s"], "rss_mib": run["peak_mib"], "load": run["load"],
            "stages": report.get("stage_seconds", {}),
            "sha256": hashlib.sha256((out / "print.gcode").read_bytes()).hexdigest()}


if __name__ == "__main__":
    main()
