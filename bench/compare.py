"""Old against new in one run: the bench scripts' ``--base SITE`` runs each measurement alternately in a child
process of the landed code (``PYTHONPATH=SITE``, started outside the checkout so it is not picked up) and of
this checkout, and prints the ratio of their medians beside the load average.

A child prints one JSON object as its last line of output; :func:`measure` adds the child's wall time, CPU
seconds (its own and its children's) and peak RSS as the parent saw them.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Variant:
    """Code to run: ``name`` (``base`` or ``new``), the environment additions and the working folder."""

    name: str
    env: dict
    cwd: str


def variants(base_site: str | None) -> list[Variant]:
    """``base`` (when a site folder is given) and ``new`` (this checkout), in the order they alternate."""
    new = Variant("new", {"PYTHONPATH": str(CHECKOUT / "bench")}, str(CHECKOUT))
    if not base_site:
        return [new]
    base = Variant("base", {"PYTHONPATH": f"{base_site}{os.pathsep}{CHECKOUT / 'bench'}"}, tempfile.gettempdir())
    return [base, new]


def fresh_caches(root: str | Path) -> dict:
    """Empty Warp kernel and wfab caches under ``root`` (a first run: nothing compiled yet)."""
    root = Path(tempfile.mkdtemp(prefix="cold-", dir=root))
    return {"WARP_CACHE_PATH": str(root / "warp"), "WFAB_CACHE_DIR": str(root / "wfab")}


def _children() -> tuple[float, float]:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def measure(variant: Variant, argv: list[str], env: dict | None = None, timeout: float = 300.0) -> dict:
    """Run ``python3 argv`` as ``variant``; its JSON line plus ``wall_s``, ``cpu_s``, ``peak_mib``, ``load``."""
    environ = {**os.environ, **variant.env, **(env or {})}
    cpu0, _ = _children()
    load = os.getloadavg()[0]
    started = time.perf_counter()
    done = subprocess.run([sys.executable, *argv], cwd=variant.cwd, env=environ, capture_output=True, text=True,
                          timeout=timeout)
    wall = time.perf_counter() - started
    cpu1, peak = _children()
    if done.returncode != 0:
        raise RuntimeError(f"{variant.name}: {' '.join(argv)} failed:\n{done.stderr[-2000:]}")
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    result = json.loads(lines[-1]) if lines else {}
    return {**result, "wall_s": wall, "cpu_s": cpu1 - cpu0, "peak_mib": result.get("peak_mib", peak),
            "load": f"{load:.2f}->{os.getloadavg()[0]:.2f}/{os.cpu_count()}"}


def report(results: dict[str, list[dict]], keys: list[str], higher_is_better: tuple[str, ...] = ()) -> None:
    """Print every measurement, then per key the medians and the ratio new/base (speed-up for times)."""
    for name, runs in results.items():
        for run in runs:
            fields = "  ".join(f"{key} {run[key]:.3f}" for key in keys if key in run)
            print(f"  {name:4s}  {fields}  peak {run['peak_mib']:.0f} MiB  load {run['load']}", flush=True)
    if set(results) != {"base", "new"}:
        return
    for key in keys:
        old = [r[key] for r in results["base"] if key in r]
        new = [r[key] for r in results["new"] if key in r]
        if not old or not new:
            continue
        a, b = statistics.median(old), statistics.median(new)
        better = b / a if key in higher_is_better else a / max(b, 1e-12)
        print(f"  median {key}: base {a:.3f}  new {b:.3f}  -> new is {better:.2f}x "
              f"({'higher' if key in higher_is_better else 'faster'} is better)", flush=True)


def child_result(**fields) -> None:
    """Print a child's result as its JSON line (with its own peak RSS)."""
    fields.setdefault("peak_mib", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    print(json.dumps(fields), flush=True)
