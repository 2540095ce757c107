#!/usr/bin/env bash
# Issue 13's GPU benchmarks on the CUDA device; runs from any folder (bench/gpu_session.sh calls it from /tmp
# after staging Warp, with about 200 s to spare). Prints the card, then per job: samples/s, wall and CPU
# seconds, bytes written, peak RSS, load average and the per-stage table (bench/budget.py).
# Usage: bash bench/gpu_suite.sh [quick|full] [OUT_DIR]
#   quick (default, ~2-3 min): SDF-only 512³, error diffusion's CUDA wavefront (graph replay) alone, the bar
#          through the single-process pipeline, a quarter of the feet-scale job.
#   full:  also the CPU==CUDA tests, 1024³, the whole feet-scale job (writes about 17 GB), PNG deflate scaling.
set -u
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
mode="${1:-quick}"
out="${2:-/tmp/wfab-gpu-suite}"
mkdir -p "$out"
export WARP_CACHE_PATH="${WARP_CACHE_PATH:-$out/warp-cache}" WFAB_CACHE_DIR="${WFAB_CACHE_DIR:-$out/wfab-cache}"
status=0
step() {
    echo
    echo "== ${*#python3 }"
    "$@" || { echo "!! failed: $*"; status=1; }
}
bench() { step python3 "$repo/bench/$1" "${@:2}"; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader || true
echo "host: $(nproc) cores, $(uptime)"
if [ "$mode" = full ]; then
    step python3 -m pytest -q -p no:cacheprovider -m gpu "$repo/tests/gpu" \
        "$repo/tests/compilers/test_inkjet_fidelity.py" "$repo/tests/compilers/test_inkjet_color.py"
fi
# SDF-only dense grid: smooth box ∪ sphere rotated
bench bench_sdf_grid.py --device cuda --n 512 --repeat 3
# error diffusion alone: the lag-2 wavefront, one CUDA graph per slab replayed per layer (64 J750 bar layers)
bench bench_allocate.py --device cuda --shape 64 355 2363 --slab 16
# the calibration bar (Shore A 65 -> 85 in the kernel, 3.11e8 voxels): the single-process pipeline (staged
# page-locked scanlines, deflate threads) and the default one (resumable z-range records)
bench bench_inkjet.py --device cuda --dither stochastic --direct --repeat 2 --out "$out/bar-direct"
bench bench_inkjet.py --device cuda --dither stochastic --out "$out/bar"
# a quarter of the feet-scale job: 159 x 131 x 42.25 mm ellipsoid cap, Shore gradient, J750 grid (9.1e9 voxels)
bench bench_inkjet.py --device cuda --dither stochastic --size 159,131,42.25 --shape ellipsoid --direct \
    --out "$out/feet-quarter"
if [ "$mode" = full ]; then
    bench bench_sdf_grid.py --device cuda --n 1024 --repeat 2
    bench bench_inkjet.py --device cuda --dither error-diffusion --direct --out "$out/bar-ed"
    bench bench_inkjet.py --device cuda --dither stochastic --size 159,131,169 --shape ellipsoid --direct \
        --out "$out/feet"
    bench bench_png_encode.py --slices 32 --workers 1 4 16
fi
exit $status
