"""Benchmark: the 100 x 30 x 10 mm bar with a two-material gradient, J750 grid, end to end to PNG.

``--intent shore`` is the calibration bar (Shore A 65 -> 85 translated in the kernel to J750 fractions);
``--intent fractions`` authors an Agilus30 -> Vero gradient directly. Per dither it prints the job's budget:
wall and process CPU seconds, samples/s, bytes written, peak RSS and the load average before and after,
then the stages (``*_thread_s`` summed over threads, ``*_s`` wall) and the fidelity per material.
``--cli`` runs each job as ``wfab compile`` in a fresh process (start-up and kernel load included);
``--direct`` runs the inkjet compiler's single-process pipeline without the resumable z-range records.
``--cli --baseline /tmp/base-site`` alternates each job between that installed wfab (``PYTHONPATH``, run from
a folder outside the checkout) and this checkout, prints per job the child's wall, CPU seconds, thread
nanoseconds per voxel (kernel, allocation, encode from the manifest) and peak RSS, then the new/old ratios
of the medians with the load average, and checks that both wrote the same slice bytes.
Usage: python bench/bench_inkjet.py [--dither stochastic,blue-noise,error-diffusion] [--device cpu|cuda]
       [--size 100,30,10] [--shape box|ellipsoid] [--intent shore|fractions] [--cli [--baseline SITE]]
       [--repeat N]
The thin-slab fidelity case: --size 100,30,1 --dither error-diffusion.
The paper's largest job: --size 159,131,169 --shape ellipsoid --device cuda (3.6e10 voxels).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import statistics
import sys
from pathlib import Path

from budget import Run, folder_bytes, load_average, stage_table
from compare import measure, variants

import wfab as wf

DESIGN_FILE = """import wfab as wf
size = {size!r}
body = wf.box(size) if {shape!r} == "box" else wf.ellipsoid(tuple(v / 2 for v in size))
design = body.with_attribute("shore_hardness", wf.linear(65.0, 85.0, (-0.38 * size[0], 0, 0), (0.38 * size[0], 0, 0)))
"""


def shore_body(size, shape: str = "box"):
    """The calibration bar's intent: Shore A 65 -> 85 along x (lowered by the resolver to J750 fractions)."""
    x, y, z = size
    body = wf.box((x, y, z)) if shape == "box" else wf.ellipsoid((x / 2, y / 2, z / 2))
    return body.with_attribute("shore_hardness", wf.linear(65.0, 85.0, (-0.38 * x, 0, 0), (0.38 * x, 0, 0)))


def gradient_body(size, shape: str = "box"):
    """A box (the bar) or an ellipsoid filling ``size`` mm, Agilus30 → Vero along x."""
    x, y, z = size
    soft, rigid = wf.fractions(agilus30=1.0, vero=0.0), wf.fractions(agilus30=0.65, vero=0.35)
    body = wf.box((x, y, z)) if shape == "box" else wf.ellipsoid((x / 2, y / 2, z / 2))
    return body.with_attribute("volume_fractions", wf.linear(soft, rigid, (-0.38 * x, 0, 0), (0.38 * x, 0, 0)))


def compile_in_process(args, design, dither: str, out: Path) -> dict:
    options = {"dither": dither, "device": args.device, "fidelity": not args.no_fidelity, "gcvf": False}
    if not args.direct:
        return wf.compile(design, "inkjet", out, force=True, **options).to_dict()
    from wfab.compilers.base import get_compiler
    from wfab.compilers.staging import check_output_target, replacing_allowed

    compiler = get_compiler("inkjet")
    opts = compiler.make_options(**options)
    out = check_output_target(out, True)
    plan = compiler.plan(compiler.resolve(design, opts, None), opts, out=out)
    with replacing_allowed(out):
        return compiler.run(plan, out).to_dict()


def compile_with_cli(args, dither: str, out: Path, site: str | None = None) -> tuple[dict, dict]:
    """``wfab compile`` of the Shore bar's design file in a fresh process (the wfab installed at ``site`` when
    given, else this checkout); returns its manifest and the child's wall, CPU seconds and peak RSS."""
    design_file = Path(args.out).resolve() / "bench_design.py"
    out = out.resolve()
    design_file.write_text(DESIGN_FILE.format(size=tuple(float(v) for v in args.size.split(",")), shape=args.shape))
    command = [sys.executable, "-m", "wfab", "compile", str(design_file), "--target", "inkjet", "-o", str(out),
               "--force", "--quiet", "--set", f"dither={dither}", "--set", f"device={args.device}",
               "--set", "gcvf=false", "--set", f"fidelity={str(not args.no_fidelity).lower()}"]
    run = measure(variants(site)[0], command[1:], timeout=1800)
    budget = {"wall": run["wall_s"], "cpu": run["cpu_s"], "rss_mib": run["peak_mib"]}
    return json.loads((out / "manifest.json").read_text()), budget


def slice_digest(out: Path) -> str:
    """SHA-256 over the slice PNGs' names and bytes, in name order."""
    digest = hashlib.sha256()
    for path in sorted(out.glob("*.png")):
        digest.update(path.name.encode() + path.read_bytes())
    return digest.hexdigest()


def thread_ns_per_voxel(manifest: dict) -> dict[str, float]:
    """The manifest's kernel, allocation and encode thread seconds, in nanoseconds per grid voxel."""
    voxels, timings = manifest["voxels"]["grid"], manifest["timings"]
    stages = {"kernel": "kernel_thread_s", "allocate": "allocate_thread_s", "encode": "encode_thread_s"}
    return {name: 1e9 * timings.get(key, 0.0) / voxels for name, key in stages.items()}


def compare_with_baseline(args) -> None:
    """Alternates baseline and checkout per job; prints each run and the medians' ratios."""
    small = argparse.Namespace(**{**vars(args), "size": "4,3,1"})
    for dither in args.dither.split(","):  # untimed: both versions' kernels compiled and cached
        for name, site in (("old", args.baseline), ("new", None)):
            compile_with_cli(small, dither, Path(args.out) / f"warm-{name}", site)
    for dither in args.dither.split(","):
        runs: dict[str, list[dict]] = {"old": [], "new": []}
        digests = set()
        for _ in range(args.repeat):
            for name, site in (("old", args.baseline), ("new", None)):
                out = Path(args.out) / f"{dither}-{name}"
                load = load_average()
                manifest, budget = compile_with_cli(args, dither, out, site)
                ns = thread_ns_per_voxel(manifest)
                runs[name].append({**budget, **ns})
                digests.add(slice_digest(out))
                print(f"{dither:16s} {name}  wall {budget['wall']:6.2f} s  cpu {budget['cpu']:6.2f} s  "
                      f"thread ns/voxel " + " ".join(f"{k} {v:5.1f}" for k, v in ns.items())
                      + f"  peak RSS {budget['rss_mib']:.0f} MiB  {load} -> {load_average()}", flush=True)
                if not args.keep:
                    shutil.rmtree(out, ignore_errors=True)
        ratios = {key: statistics.median(r[key] for r in runs["new"]) / max(statistics.median(r[key] for r in
                  runs["old"]), 1e-9) for key in runs["new"][0]}
        print(f"{dither:16s} new/old medians: " + "  ".join(f"{k} {v:.3f}" for k, v in ratios.items())
              + f"  slices {'identical' if len(digests) == 1 else 'DIFFER'}  ({load_average()})", flush=True)


def report(dither: str, args, manifest: dict, run: Run, out: Path) -> None:
    voxels = manifest["voxels"]["grid"]
    mode = "cli" if args.cli else "direct" if args.direct else "in-process"
    print(f"{dither:16s} {args.intent:9s} {mode:10s} device {args.device}  {voxels:.3e} voxels  "
          + run.summary(voxels, folder_bytes(out)))
    print("   stages:", stage_table(manifest["timings"]))
    for name, entry in (manifest["fidelity"] or {}).get("materials", {}).items():
        print(f"   {name}: requested {entry['requested_fraction']:.5f} realised {entry['realised_fraction']:.5f}"
              f" MAE3D {entry['window_mae_3d']:.4f} MAE2D {entry['window_mae_2d']:.4f}"
              f" worst layer dev {entry['worst_layer_deviation']:+.4f}")


def parse() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--dither", default="stochastic,blue-noise,error-diffusion")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--size", default="100,30,10")
    parser.add_argument("--out", default="/tmp/wfab-bench")
    parser.add_argument("--no-fidelity", action="store_true")
    parser.add_argument("--shape", default="box", choices=["box", "ellipsoid"])
    parser.add_argument("--keep", action="store_true", help="keep the output folders")
    parser.add_argument("--intent", default="shore", choices=["fractions", "shore"],
                        help="Shore hardness translated in the kernel (the calibration bar), or fractions authored")
    parser.add_argument("--cli", action="store_true", help="run `wfab compile` in a fresh process per job")
    parser.add_argument("--baseline", help="with --cli: a site folder of the landed wfab to alternate with")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--direct", action="store_true",
                        help="run the inkjet compiler's single-process pipeline (no resumable z-range records)")
    return parser.parse_args()


def main() -> None:
    args = parse()
    if args.cli and args.intent != "shore":
        raise SystemExit("--cli benchmarks the Shore bar's design file only (--intent shore)")
    if args.baseline and not args.cli:
        raise SystemExit("--baseline runs the CLI (add --cli)")
    make = gradient_body if args.intent == "fractions" else shore_body
    design = make(tuple(float(v) for v in args.size.split(",")), args.shape)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    wf.compile(design, "inkjet", Path(args.out) / "warm", coarse=True, device=args.device, gcvf=False,
               force=True)  # compiles the kernels (cached on disk for --cli too)
    if args.baseline:
        return compare_with_baseline(args)
    for dither in args.dither.split(",") * args.repeat:
        out = Path(args.out) / dither
        with Run() as run:
            manifest = compile_with_cli(args, dither, out)[0] if args.cli else compile_in_process(args, design,
                                                                                                   dither, out)
        report(dither, args, manifest, run, out)
        if not args.keep:
            shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
