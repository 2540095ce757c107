"""Run the viewer test files in a shuffled order: ``python tests/viewer/run_shuffled.py SEED [SEED ...]``.

The files' order is shuffled, and the tests inside each file too, except in the browser modules whose tests are
one scripted visit of a shared page (they read the tab state the test before left). One line per seed: the
order, the load average before and after, and pytest's summary; the full output goes to
``$TMPDIR/wfab-viewer-shuffled-SEED.log``.
"""

from __future__ import annotations

import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHARED_PAGE = {"test_web_tabs.py", "test_web_design.py", "test_web_outputs.py"}


def shuffled_ids(seed: int) -> tuple[list[str], list[str]]:
    """(files in their shuffled order, test ids in the order to run them)."""
    listing = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "tests/viewer"],
                             capture_output=True, text=True, cwd=ROOT).stdout
    files: dict[str, list[str]] = {}
    for line in listing.splitlines():
        if "::" in line:
            files.setdefault(line.strip().split("::")[0], []).append(line.strip())
    rng = random.Random(seed)
    order = list(files)
    rng.shuffle(order)
    ids = []
    for name in order:
        tests = list(files[name])
        if Path(name).name not in SHARED_PAGE:
            rng.shuffle(tests)
        ids += tests
    return order, ids


def run(seed: int) -> str:
    order, ids = shuffled_ids(seed)
    load, start = os.getloadavg()[0], time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *ids],
                            capture_output=True, text=True, cwd=ROOT)
    log = Path(tempfile.gettempdir()) / f"wfab-viewer-shuffled-{seed}.log"
    log.write_text("order: " + " ".join(order) + "\n" + result.stdout + result.stderr)
    summary = result.stdout.strip().splitlines()[-1] if result.stdout.strip() else "no output"
    return (f"seed {seed}: {' '.join(Path(name).stem for name in order)}; load {load:.1f} -> "
            f"{os.getloadavg()[0]:.1f}; {time.perf_counter() - start:.0f} s: {summary}")


if __name__ == "__main__":
    for argument in sys.argv[1:] or ["0"]:
        print(run(int(argument)), flush=True)
