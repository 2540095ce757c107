"""Old against new in one run: the bench scripts' ``--base SITE`` runs each measurement alternately in a child
process of the landed code (``PYTHONPATH=SITE``, started outside the checkout so it is not picked up) and of
this checkout, and prints the ratio of their medians beside the load average.

A child may print one JSON object as its last line of output; :func:`measure` adds the child's wall time, CPU
seconds (its own and its children's) and peak RSS, from ``wait4``.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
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


def measure(variant: Variant, argv: list[str], env: dict | None = None, timeout: float = 300.0) -> dict:
    """Run ``python3 argv`` as ``variant``; its JSON line plus ``wall_s``, ``cpu_s``, ``peak_mib`` (that child's
    own, from ``wait4``) and ``load``."""
    environ = {**os.environ, **variant.env, **(env or {})}
    load = os.getloadavg()[0]
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        started = time.perf_counter()
        child = subprocess.Popen([sys.executable, *argv], cwd=variant.cwd, env=environ, stdout=out, stderr=err)
        status, usage = _wait(child, timeout)
        wall = time.perf_counter() - started
        out.seek(0), err.seek(0)
        stdout, stderr = out.read(), err.read()
    if status != 0:
        raise RuntimeError(f"{variant.name}: {' '.join(argv)} failed:\n{stderr[-2000:]}")
    result = _last_json(stdout)
    return {**result, "wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime,
            "peak_mib": result.get("peak_mib", usage.ru_maxrss / 1024),
            "load": f"{load:.2f}->{os.getloadavg()[0]:.2f}/{os.cpu_count()}"}


def _wait(child: subprocess.Popen, timeout: float):
    """(exit status, resource usage) of ``child`` alone; killed after ``timeout`` seconds."""
    timer = threading.Timer(timeout, child.kill)
    timer.start()
    try:
        _, status, usage = os.wait4(child.pid, 0)
    finally:
        timer.cancel()
    child.returncode = os.waitstatus_to_exitcode(status)
    return child.returncode, usage


def _last_json(stdout: str) -> dict:
    for line in reversed(stdout.splitlines()):
        if line.startswith("{") and line.rstrip().endswith("}"):
            try:
                return json.loads(line)
            except json.JSONDecodeError:
                continue
    return {}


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
