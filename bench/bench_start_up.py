"""Benchmark: start-up, ``import wfab`` and ``wfab --help``, each in a fresh process.

With ``--baseline SITE`` (a folder holding an installed wfab, e.g. ``pip install --no-deps --target SITE
<checkout>``) each job alternates that code and this checkout, so both see the same load; prints every run
(wall, CPU seconds, peak RSS, load average) and the ratio of the medians.
Usage: python bench/bench_start_up.py [--baseline /tmp/base-site] [--repeat 7]
"""

from __future__ import annotations

import argparse
import sys

from budget import load_average
from compare import measure, report, variants

JOBS = {"import wfab": ["-c", "import wfab"], "wfab --help": ["-m", "wfab", "--help"],
        "wfab compile --help": ["-m", "wfab", "compile", "--help"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", help="folder of an installed baseline wfab (PYTHONPATH for it)")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    print(f"python {sys.version.split()[0]}, {load_average()}")
    for job, argv in JOBS.items():
        print(job, flush=True)
        for variant in variants(args.baseline):
            measure(variant, argv)  # warm the file cache and byte-code
        results: dict[str, list[dict]] = {}
        for _ in range(args.repeat):
            for variant in variants(args.baseline):  # alternating: both see the same load
                results.setdefault(variant.name, []).append(measure(variant, argv))
        report(results, ["wall_s", "cpu_s"])


if __name__ == "__main__":
    main()
