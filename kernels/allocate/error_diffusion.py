"""3D vector error diffusion (structured dithering after Brunton et al. 2015).

Per voxel, the material maximising (requested fraction + accumulated error) is chosen among the
materials requested there; the one-hot choice is subtracted and the residual error vector is
diffused to unprocessed neighbours: Floyd–Steinberg weights (7, 3, 5, 1)/16 in the layer and a
plus-shaped stencil (centre 4, sides 1) into the next layer, 2/3 and 1/3 of the error respectively.

Exactness and parallelism:
- Fractions and errors are Q16 fixed-point int32, so results are byte-identical on CPU and CUDA.
- The schedule is a *pull*: each voxel gathers the stored residuals of its already processed
  neighbours. Integer sums do not depend on order, so the sequential CPU scan (one launch per slab)
  and the GPU wavefront (voxel (p, r) of a layer at step p + 2r, lag-2 parallel Floyd–Steinberg)
  give the same labels.
- Weights are renormalised to neighbours inside the body, so no error leaks out. A voxel with no
  inside neighbour in its layer sends all its error down; error reaching the top surface is dropped.
- Against worms and layer-to-layer structure, the scan orientation cycles with the global layer
  (x flipped on odd z, y flipped when z & 2) and a small seeded jitter perturbs the decision only.
- The state carried from one layer to the next (residuals and inside mask of the last layer, one
  layer each) is kept between slabs, so labels do not depend on the slab size.

Axes: ``fractions[z, y, x, m]``; rows of a layer run along x.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from wfab.errors import PlanError
from wfab.kernels.allocate.hashing import MAX_MATERIALS, hash_stream, voxel_hash
from wfab.kernels.allocate.slabs import Allocator, Slab

vec8i = wp.types.vector(length=MAX_MATERIALS, dtype=wp.int32)

ONE = 65536
"""Q16 fixed point: a fraction of 1.0 is 65536."""
RESIDUAL_LIMIT = 8 * ONE
"""Residual error components are clamped to +-8 (keeps int32 products below 2^30)."""
W_IN_LAYER = 16
"""Sum of the in-layer weights (7, 3, 5, 1)."""
W_NEXT_LAYER = 8
"""Sum of the next-layer weights (centre 4, four sides 1)."""
W_TOTAL = W_IN_LAYER + W_NEXT_LAYER
RAMP_LAYERS = 16
"""The share sent down grows from 0 (bottom surface) to its full value over this many layers."""
_W_UNIT = W_TOTAL * RAMP_LAYERS

_ONE = wp.constant(ONE)
_LIMIT = wp.constant(RESIDUAL_LIMIT)
_W_IN = wp.constant(W_IN_LAYER)
_W_NEXT = wp.constant(W_NEXT_LAYER)
_W_TOTAL = wp.constant(W_TOTAL)
_RAMP = wp.constant(RAMP_LAYERS)
_UNIT = wp.constant(_W_UNIT)


@wp.func
def scan_flip(i: int, n: int, flip: int) -> int:
    """Maps a scan position to a grid index (and back): reversed when ``flip`` is 1."""
    if flip == 1:
        return n - 1 - i
    return i


@wp.func
def inside_scan(inside: wp.array3d(dtype=wp.uint8), layer: int, p: int, r: int, fx: int, fy: int) -> int:
    """1 when scan position (p, r) of ``inside[layer]`` exists and is inside, else 0."""
    ny = inside.shape[1]
    nx = inside.shape[2]
    if p < 0 or p >= nx or r < 0 or r >= ny:
        return 0
    if inside[layer, scan_flip(r, ny, fy), scan_flip(p, nx, fx)] == wp.uint8(0):
        return 0
    return 1


@wp.func
def inside_grid(inside: wp.array3d(dtype=wp.uint8), layer: int, x: int, y: int) -> int:
    """1 when grid position (x, y) of ``inside[layer]`` exists and is inside, else 0."""
    if x < 0 or x >= inside.shape[2] or y < 0 or y >= inside.shape[1]:
        return 0
    if inside[layer, y, x] == wp.uint8(0):
        return 0
    return 1


@wp.func
def in_layer_norm(inside: wp.array3d(dtype=wp.uint8), layer: int, p: int, r: int, fx: int, fy: int) -> int:
    """Sum of the in-layer weights of source (p, r) over its inside targets."""
    ahead = inside_scan(inside, layer, p + 1, r, fx, fy)
    behind_below = inside_scan(inside, layer, p - 1, r + 1, fx, fy)
    below = inside_scan(inside, layer, p, r + 1, fx, fy)
    ahead_below = inside_scan(inside, layer, p + 1, r + 1, fx, fy)
    return 7 * ahead + 3 * behind_below + 5 * below + ahead_below


@wp.func
def next_layer_norm(inside: wp.array3d(dtype=wp.uint8), layer: int, x: int, y: int) -> int:
    """Sum of the next-layer weights of a source above (x, y) over its inside targets in ``layer``."""
    return (4 * inside_grid(inside, layer, x, y) + inside_grid(inside, layer, x - 1, y)
            + inside_grid(inside, layer, x + 1, y) + inside_grid(inside, layer, x, y - 1)
            + inside_grid(inside, layer, x, y + 1))


@wp.func
def add_share(acc: vec8i, residual: wp.array4d(dtype=wp.int32), buffer: int, y: int, x: int,
              numerator: int, denominator: int) -> vec8i:
    """acc += residual[buffer, y, x] * numerator / denominator (truncating, per material)."""
    for m in range(residual.shape[3]):
        acc[m] = acc[m] + residual[buffer, y, x, m] * numerator / denominator
    return acc


@wp.func
def down_share(depth: int) -> int:
    """Share of a source's error sent to the next layer, in units of 1/_UNIT, by its depth in the body."""
    return _W_NEXT * wp.min(depth - 1, _RAMP)


@wp.func
def pull_in_layer(acc: vec8i, inside: wp.array3d(dtype=wp.uint8), lz: int, depth: wp.array3d(dtype=wp.uint8),
                  residual: wp.array4d(dtype=wp.int32), buffer: int, p: int, r: int, weight: int,
                  fx: int, fy: int) -> vec8i:
    """Adds the share that in-layer source (p, r), if processed and inside, sends with ``weight``."""
    if inside_scan(inside, lz, p, r, fx, fy) == 0:
        return acc
    norm = in_layer_norm(inside, lz, p, r, fx, fy)
    y = scan_flip(r, inside.shape[1], fy)
    x = scan_flip(p, inside.shape[2], fx)
    share = _UNIT - down_share(int(depth[buffer, y, x]))
    return add_share(acc, residual, buffer, y, x, weight * share, norm * _UNIT)


@wp.func
def pull_from_below(acc: vec8i, inside: wp.array3d(dtype=wp.uint8), lz: int,
                    depth: wp.array3d(dtype=wp.uint8), residual: wp.array4d(dtype=wp.int32),
                    buffer: int, z_prev: int, x: int, y: int, weight: int) -> vec8i:
    """Adds the share that previous-layer voxel (x, y), if inside, sends up with ``weight``."""
    if inside_grid(depth, buffer, x, y) == 0:
        return acc
    fx = z_prev & 1
    fy = (z_prev >> 1) & 1
    p = scan_flip(x, inside.shape[2], fx)
    r = scan_flip(y, inside.shape[1], fy)
    share = down_share(int(depth[buffer, y, x]))
    if in_layer_norm(depth, buffer, p, r, fx, fy) == 0:
        share = _UNIT
    norm = next_layer_norm(inside, lz, x, y)
    return add_share(acc, residual, buffer, y, x, weight * share, norm * _UNIT)


@wp.func
def quantise_fractions(fractions: wp.array4d(dtype=wp.float32), lz: int, y: int, x: int) -> vec8i:
    """Fractions in Q16, adjusted on the largest component so they sum to exactly ONE."""
    q = vec8i()
    total = wp.int32(0)
    largest = wp.int32(0)
    for m in range(fractions.shape[3]):
        q[m] = wp.max(int(fractions[lz, y, x, m] * 65536.0 + 0.5), 0)
        total = total + q[m]
        if q[m] > q[largest]:
            largest = m
    if total > 0:
        q[largest] = q[largest] + _ONE - total
    return q


@wp.func
def decision_jitter(bits: wp.uint32, m: int, amplitude: int) -> int:
    """A seeded offset in [-amplitude, amplitude] (Q16) for material m's decision value."""
    word = hash_stream(bits, m)
    return (int(word >> wp.uint32(17)) - 16384) * amplitude / 16384


@wp.func
def choose_material(value: vec8i, requested: vec8i, k: int, bits: wp.uint32, jitter: int) -> int:
    """Index of the requested material with the largest jittered value, -1 if none is requested."""
    best = wp.int32(-1)
    best_score = wp.int32(0)
    for m in range(k):
        if requested[m] > 0:
            score = value[m] + decision_jitter(bits, m, jitter)
            if best < 0 or score > best_score:
                best = m
                best_score = score
    return best


@wp.func
def diffuse_voxel(fractions: wp.array4d(dtype=wp.float32), inside: wp.array3d(dtype=wp.uint8),
                  depth: wp.array3d(dtype=wp.uint8), residual: wp.array4d(dtype=wp.int32),
                  labels: wp.array3d(dtype=wp.uint8), lz: int, z: int, p: int, r: int,
                  seed: wp.uint32, jitter: int):
    """Processes scan position (p, r) of slab layer lz (global layer z): label and residual."""
    fx = z & 1
    fy = (z >> 1) & 1
    y = scan_flip(r, inside.shape[1], fy)
    x = scan_flip(p, inside.shape[2], fx)
    k = fractions.shape[3]
    cur = z & 1
    below = 1 - cur
    if inside[lz, y, x] == wp.uint8(0):
        depth[cur, y, x] = wp.uint8(0)
        for m in range(k):
            residual[cur, y, x, m] = 0
        labels[lz, y, x] = wp.uint8(0)
        return
    depth[cur, y, x] = wp.uint8(wp.min(int(depth[below, y, x]) + 1, _RAMP + 1))
    acc = vec8i()
    acc = pull_in_layer(acc, inside, lz, depth, residual, cur, p - 1, r, 7, fx, fy)
    acc = pull_in_layer(acc, inside, lz, depth, residual, cur, p + 1, r - 1, 3, fx, fy)
    acc = pull_in_layer(acc, inside, lz, depth, residual, cur, p, r - 1, 5, fx, fy)
    acc = pull_in_layer(acc, inside, lz, depth, residual, cur, p - 1, r - 1, 1, fx, fy)
    if z > 0:
        acc = pull_from_below(acc, inside, lz, depth, residual, below, z - 1, x, y, 4)
        acc = pull_from_below(acc, inside, lz, depth, residual, below, z - 1, x - 1, y, 1)
        acc = pull_from_below(acc, inside, lz, depth, residual, below, z - 1, x + 1, y, 1)
        acc = pull_from_below(acc, inside, lz, depth, residual, below, z - 1, x, y - 1, 1)
        acc = pull_from_below(acc, inside, lz, depth, residual, below, z - 1, x, y + 1, 1)
    requested = quantise_fractions(fractions, lz, y, x)
    value = requested + acc
    chosen = choose_material(value, requested, k, voxel_hash(seed, x, y, z), jitter)
    for m in range(k):
        error = value[m]
        if m == chosen:
            error = error - _ONE
        residual[cur, y, x, m] = wp.clamp(error, -_LIMIT, _LIMIT)
    labels[lz, y, x] = wp.uint8(chosen + 1)


@wp.kernel(enable_backward=False)
def diffuse_slab_sequential(fractions: wp.array4d(dtype=wp.float32), inside: wp.array3d(dtype=wp.uint8),
                            depth: wp.array3d(dtype=wp.uint8), residual: wp.array4d(dtype=wp.int32),
                            labels: wp.array3d(dtype=wp.uint8), z0: int, seed: wp.uint32, jitter: int):
    """Whole slab in scan order on one thread (the CPU schedule)."""
    for lz in range(inside.shape[0]):
        for r in range(inside.shape[1]):
            for p in range(inside.shape[2]):
                diffuse_voxel(fractions, inside, depth, residual, labels, lz, z0 + lz, p, r, seed, jitter)


@wp.kernel(enable_backward=False)
def diffuse_wavefront_step(fractions: wp.array4d(dtype=wp.float32), inside: wp.array3d(dtype=wp.uint8),
                           depth: wp.array3d(dtype=wp.uint8), residual: wp.array4d(dtype=wp.int32),
                           labels: wp.array3d(dtype=wp.uint8), lz: int, z: int, step: int,
                           seed: wp.uint32, jitter: int):
    """One wavefront of a layer: row r processes scan position step - 2 r (the GPU schedule)."""
    r = wp.tid()
    p = step - 2 * r
    if p >= 0 and p < inside.shape[2]:
        diffuse_voxel(fractions, inside, depth, residual, labels, lz, z, p, r, seed, jitter)


class ErrorDiffusionAllocator(Allocator):
    """Structured dithering; slabs must arrive in order z0 = 0, nz0, nz0 + nz1, ... (any sizes).

    Args:
        jitter: Amplitude of the seeded decision jitter, as a fraction of one voxel (0 disables).
        schedule: "sequential" (one thread), "wavefront" (parallel rows) or "auto" (CPU sequential,
            CUDA wavefront). All schedules give identical labels.
    """

    method = "error-diffusion"

    def __init__(self, grid_shape, n_materials, seed=0, device=None, validate=True, jitter: float = 0.05,
                 schedule: str = "auto"):
        super().__init__(grid_shape, n_materials, seed, device, validate)
        if not 0.0 <= jitter <= 0.5 or schedule not in ("auto", "sequential", "wavefront"):
            raise PlanError(f"bad error-diffusion options jitter={jitter!r}, schedule={schedule!r}",
                            self.where, "jitter lies in [0, 0.5]; schedule is auto, sequential or wavefront")
        self.jitter_q16 = int(round(jitter * ONE))
        if schedule == "auto":
            schedule = "wavefront" if self.device.is_cuda else "sequential"
        self.schedule = schedule
        _, ny, nx = self.grid_shape
        self._residual = wp.zeros((2, ny, nx, self.n_materials), dtype=wp.int32, device=self.device)
        self._depth = wp.zeros((2, ny, nx), dtype=wp.uint8, device=self.device)
        self.next_z0 = 0

    def reset(self) -> None:
        """Forgets the carried error, so the next slab must start at z0 = 0 again."""
        self._residual.zero_()
        self._depth.zero_()
        self.next_z0 = 0

    def export_carry(self) -> dict[str, np.ndarray]:
        """The state carried into the next layer (residuals and depths of the last two layers, next z0)."""
        return {"residual": self._residual.numpy(), "depth": self._depth.numpy(), "next_z0": np.int64(self.next_z0)}

    def import_carry(self, carry: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`export_carry` of an allocator that labelled the layers below (another process)."""
        if tuple(carry["residual"].shape) != tuple(self._residual.shape):
            raise PlanError(f"error-diffusion carry {carry['residual'].shape} does not match "
                            f"{tuple(self._residual.shape)}", self.where, "pass the carry of the same grid")
        self._residual.assign(np.ascontiguousarray(carry["residual"], np.int32))
        self._depth.assign(np.ascontiguousarray(carry["depth"], np.uint8))
        self.next_z0 = int(carry["next_z0"])

    def _label(self, slab: Slab, labels: wp.array) -> None:
        if slab.z0 == 0:
            self.reset()
        if slab.z0 != self.next_z0:
            raise PlanError(f"error diffusion expected the slab at z0={self.next_z0}, got z0={slab.z0}",
                            self.where, "feed slabs in increasing z without gaps, or restart at z0=0")
        arrays = [slab.fractions, slab.inside, self._depth, self._residual, labels]
        if self.schedule == "sequential":
            wp.launch(diffuse_slab_sequential, dim=1, device=self.device,
                      inputs=[*arrays, slab.z0, wp.uint32(self.seed), self.jitter_q16])
        else:
            self._launch_wavefronts(slab, arrays)
        self.next_z0 = slab.z0 + slab.shape[0]

    def _launch_wavefronts(self, slab: Slab, arrays: list) -> None:
        """Launches the lag-2 wavefronts of every layer of the slab, layer after layer."""
        nz, ny, nx = slab.shape
        seed = wp.uint32(self.seed)
        for lz in range(nz):
            for step in range(nx + 2 * (ny - 1)):
                wp.launch(diffuse_wavefront_step, dim=ny, device=self.device,
                          inputs=[*arrays, lz, slab.z0 + lz, step, seed, self.jitter_q16])


def carried_state_bytes(grid_shape: tuple[int, int, int], n_materials: int) -> int:
    """Device memory of the carried state besides the slab (two layers of residuals and masks)."""
    _, ny, nx = grid_shape
    return int(np.int64(2) * ny * nx * (4 * n_materials + 1))
