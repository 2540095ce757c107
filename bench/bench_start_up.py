"""Benchmark: start-up, ``import wfab`` and ``wfab --help``, each in a fresh process.

Alternates the code under test with a baseline install (``--baseline SITE``: a folder holding an installed
wfab, e.g. ``pip install --no-deps --target SITE <checkout>``), so both see the same load; prints the median,
the best and the CPU seconds of each, the load average, and the ratio. Run from outside the checkout.
Usage: python bench/bench_start_up.py [--baseline /tmp/base-site] [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

from budget import load_average

JOBS = {"import wfab": ["-c", "import wfab"], "wfab --help": ["-m", "wfab", "--help"],
        "wfab compile --help": ["-m", "wfab", "compile", "--help"]}


def timed(args: list[str], pythonpath: str | None) -> tuple[float, float]:
    """(wall s, CPU s) of ``python args`` in a fresh process."""
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    before = os.times()
    started = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, check=True, stdout=subprocess.DEVNULL, cwd="/")
    wall = time.perf_counter() - started
    after = os.times()
    return wall, (after.children_user - before.children_user) + (after.children_system - before.children_system)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", help="folder of an installed baseline wfab (PYTHONPATH for it)")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    versions = {"new": None} if not args.baseline else {"old": args.baseline, "new": None}
    print(f"python {sys.version.split()[0]}, {load_average()}")
    for job, argv in JOBS.items():
        results: dict[str, list[tuple[float, float]]] = {name: [] for name in versions}
        for path in versions.values():
            timed(argv, path)  # warm the file cache and byte-code
        for _ in range(args.repeat):
            for name, path in versions.items():  # alternating: both see the same load
                results[name].append(timed(argv, path))
        line = [f"{job:22s}"]
        for name, runs in results.items():
            walls = [w for w, _ in runs]
            line.append(f"{name}: median {statistics.median(walls):.3f} s, best {min(walls):.3f} s, "
                        f"cpu {statistics.median([c for _, c in runs]):.3f} s")
        if len(results) == 2:
            old, new = (statistics.median([w for w, _ in results[n]]) for n in ("old", "new"))
            line.append(f"ratio old/new {old / new:.1f}x")
        print("  ".join(line) + f"  ({load_average()})")


if __name__ == "__main__":
    main()
