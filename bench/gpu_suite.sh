#!/usr/bin/env bash
# Every GPU benchmark of issue 13 in one go, on the CUDA device, with the CPU==CUDA checks first.
# Run from the repository root on the GPU machine:  bash bench/gpu_suite.sh [OUT_DIR]
# Prints the card, then per job: samples/s, wall and CPU seconds, bytes written, peak RSS, load average and
# the per-stage table (bench/budget.py). The feet-scale job writes about 17 GB under OUT_DIR.
set -u
out="${1:-/tmp/wfab-gpu-suite}"
mkdir -p "$out"
export WARP_CACHE_PATH="${WARP_CACHE_PATH:-$out/warp-cache}" WFAB_CACHE_DIR="${WFAB_CACHE_DIR:-$out/wfab-cache}"
status=0
step() {
    echo
    echo "== $*"
    "$@" || { echo "!! failed: $*"; status=1; }
}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader || true
echo "host: $(nproc) cores, $(uptime)"

# correctness on the card: CPU == CUDA (error diffusion labels, fidelity, pipeline), gpu-marked tests
step python -m pytest -q -m gpu tests/gpu tests/compilers/test_inkjet_fidelity.py tests/compilers/test_inkjet_color.py

# the calibration bar (Shore A 65 -> 85 translated in the kernel, J750 grid, 3.11e8 voxels), every dither
step python bench/bench_inkjet.py --device cuda --dither stochastic,blue-noise,error-diffusion --repeat 2 \
    --out "$out/bar"
step python bench/bench_inkjet.py --device cuda --dither stochastic --cli --out "$out/bar-cli"
# the CPU figures of the same bar on this host's cores, for comparison
step python bench/bench_inkjet.py --device cpu --dither stochastic --out "$out/bar-cpu"

# SDF-only dense grid: smooth box ∪ sphere rotated, 512³ and 1024³
step python bench/bench_sdf_grid.py --device cuda --n 512 --repeat 3
step python bench/bench_sdf_grid.py --device cuda --n 1024 --repeat 2

# allocation kernels alone (error diffusion's CUDA wavefront vs stochastic and blue noise)
step python bench/bench_allocate.py --device cuda --shape 64 355 2363 --slab 16

# PNG deflate on this host's cores (the floor of a large export)
step python bench/bench_png_encode.py --slices 32 --workers 1 4 16

# the feet-scale job: 159 x 131 x 169 mm ellipsoid, Shore gradient, J750 grid: a quarter (9.05e9 voxels), then whole
step python bench/bench_inkjet.py --device cuda --dither stochastic --size 159,131,42.25 --shape ellipsoid \
    --out "$out/feet-quarter"
step python bench/bench_inkjet.py --device cuda --dither stochastic --size 159,131,169 --shape ellipsoid \
    --out "$out/feet"
exit $status
