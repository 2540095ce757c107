"""3D vector error diffusion (structured dithering after Brunton et al. 2015).

Per voxel, the material maximising (requested fraction + accumulated error) is chosen among the
materials requested there; the one-hot choice is subtracted and the residual error vector is
diffused to unprocessed neighbours: Floyd–Steinberg weights (7, 3, 5, 1)/16 in the layer and a
plus-shaped stencil (centre 4, sides 1) into the next layer, 2/3 and 1/3 of the error respectively.
The share sent down ramps from 0 to its full value over the body's first 16 layers and back to 0 over
the grid's last 16, so the error in flight is realised gradually at the top instead of in one layer.

Conservation: every share is split exactly (the last inside target gets the remainder), so no error
leaves the body. Weights are renormalised to the targets inside the body; a voxel with no inside target
in its layer sends all its error down (in the grid's top layer: to its row's carry). Error sent down from
a voxel with no inside target above it (a top surface inside the grid) goes into its row's carry, which
the next layer splits exactly over that row's inside voxels (carries of empty rows move to the next
non-empty row). Only the carry left after the grid's last layer is dropped.

Exactness and parallelism:
- Fractions and errors are Q16 fixed-point int32 with integer shares (multiply by a Q16 reciprocal of
  the weight sum, shift; remainder to the last target), so results are byte-identical on CPU and CUDA.
- Per layer: the previous layer's downward error is pushed into this layer (it needs only this layer's
  inside mask, so nothing looks ahead and labels do not depend on slab sizes), the carries are placed, then
  the in-layer scan pushes error forward. Integer sums do not depend on order, so the two schedules give
  the same labels: on CUDA a parallel push-down pass, a row pass for the carries and a wavefront (voxel
  (p, r) of a layer at step p + 2 r, lag-2 parallel Floyd–Steinberg) with integer atomics, one layer's
  launches replayed as a graph; on the CPU the push-down fused into a scan in row order
  (:mod:`diffusion_scan`), on one thread per slab or with each pair of layers of the same row order on two
  threads, the second a band of rows behind the first (:mod:`diffusion_pipeline`). The integer rules all use
  are in :mod:`diffusion_rules`.
- Against worms and layer-to-layer structure, the scan orientation cycles with the global layer
  (x flipped on odd z, y flipped when z & 2) and a small seeded jitter perturbs the decision only.
- The state carried from one layer to the next (downward error, depth in the body, row carries) is kept
  between slabs.

Axes: ``fractions[z, y, x, m]``; rows of a layer run along x.
"""

from __future__ import annotations

import os

import numpy as np
import warp as wp

from wfab.errors import PlanError
from wfab.kernels.allocate.diffusion_carries import pass_on_empty_row_carries
from wfab.kernels.allocate.diffusion_pipeline import MAX_USEFUL_THREADS, LayerPipeline
from wfab.kernels.allocate.diffusion_rules import (
    DOWN_UNIT,
    ONE,
    RAMP_LAYERS,
    RESIDUAL_LIMIT,
    decision_jitter,
    down_share,
    floor_div,
    quantise_adjustment,
    requested_q16,
    scan_flip,
)
from wfab.kernels.allocate.diffusion_scan import ALL_STAGES, column_hash, slab_scan_kernel
from wfab.kernels.allocate.hashing import voxel_hash
from wfab.kernels.allocate.slabs import Allocator, Slab


@wp.func(inline=True)
def inside_grid(inside: wp.array3d(dtype=wp.uint8), layer: int, x: int, y: int) -> int:
    """1 when grid position (x, y) of ``inside[layer]`` exists and is inside, else 0."""
    if x < 0 or x >= inside.shape[2] or y < 0 or y >= inside.shape[1]:
        return 0
    if inside[layer, y, x] == wp.uint8(0):
        return 0
    return 1


@wp.func(inline=True)
def inside_scan(inside: wp.array3d(dtype=wp.uint8), layer: int, p: int, r: int, fx: int, fy: int) -> int:
    """1 when scan position (p, r) of ``inside[layer]`` exists and is inside, else 0."""
    if p < 0 or p >= inside.shape[2] or r < 0 or r >= inside.shape[1]:
        return 0
    return inside_grid(inside, layer, scan_flip(p, inside.shape[2], fx), scan_flip(r, inside.shape[1], fy))


@wp.func(inline=True)
def give(incoming: wp.array3d(dtype=wp.int32), y: int, x: int, m: int, amount: int, sent: int, weight: int,
         reciprocal: int, last: int) -> int:
    """Adds ``amount * weight / norm`` (``reciprocal`` = ONE / norm) of material m to target (x, y), or what
    is left of ``amount`` when ``last`` is 1; returns the running total sent."""
    share = amount - sent
    if last == 0:
        share = int((wp.int64(amount) * wp.int64(weight * reciprocal)) >> wp.int64(16))
    wp.atomic_add(incoming, y, x, m, share)
    return sent + share


@wp.func(inline=True)
def push_in_layer(incoming: wp.array3d(dtype=wp.int32), nx: int, ny: int, p: int, r: int, fx: int, fy: int,
                  m: int, amount: int, ahead: int, behind_below: int, below: int, ahead_below: int):
    """Splits material m's ``amount`` exactly over the inside Floyd–Steinberg targets of scan position (p, r)
    (flags of the targets ahead, behind below, below and ahead below; at least one is 1)."""
    reciprocal = ONE / (7 * ahead + 3 * behind_below + 5 * below + ahead_below)
    left = ahead + behind_below + below + ahead_below
    sent = wp.int32(0)
    if ahead == 1:
        left -= 1
        sent = give(incoming, scan_flip(r, ny, fy), scan_flip(p + 1, nx, fx), m, amount, sent, 7, reciprocal,
                    int(left == 0))
    if behind_below == 1:
        left -= 1
        sent = give(incoming, scan_flip(r + 1, ny, fy), scan_flip(p - 1, nx, fx), m, amount, sent, 3, reciprocal,
                    int(left == 0))
    if below == 1:
        left -= 1
        sent = give(incoming, scan_flip(r + 1, ny, fy), scan_flip(p, nx, fx), m, amount, sent, 5, reciprocal,
                    int(left == 0))
    if ahead_below == 1:
        sent = give(incoming, scan_flip(r + 1, ny, fy), scan_flip(p + 1, nx, fx), m, amount, sent, 1, reciprocal,
                    1)


@wp.func(inline=True)
def choose_material(fractions: wp.array4d(dtype=wp.float32), incoming: wp.array3d(dtype=wp.int32), lz: int,
                    y: int, x: int, adjustment: wp.vec2i, bits: wp.uint32, jitter: int) -> int:
    """The requested material with the largest jittered value (request + incoming error), -1 if none is."""
    best = wp.int32(-1)
    best_score = wp.int32(0)
    for m in range(fractions.shape[3]):
        requested = requested_q16(fractions, lz, y, x, m, adjustment)
        if requested > 0:
            score = requested + incoming[y, x, m] + decision_jitter(bits, m, jitter)
            if best < 0 or score > best_score:
                best = m
                best_score = score
    return best


@wp.func(inline=True)
def push_down_voxel(inside: wp.array3d(dtype=wp.uint8), layer: wp.array(dtype=wp.int32),
                    down: wp.array3d(dtype=wp.int32), incoming: wp.array3d(dtype=wp.int32),
                    carry: wp.array2d(dtype=wp.int32), depth: wp.array2d(dtype=wp.uint8), y: int, x: int):
    """The previous layer's voxel (x, y) splits its downward error over its inside targets in the slab layer
    ``layer[0]`` (centre 4, sides 1; none inside: the row carry); also updates the depth of (x, y) to it."""
    lz = layer[0]
    k = down.shape[2]
    centre = inside_grid(inside, lz, x, y)
    depth[y, x] = wp.uint8(centre * wp.min(int(depth[y, x]) + 1, RAMP_LAYERS + 1))
    west = inside_grid(inside, lz, x - 1, y)
    east = inside_grid(inside, lz, x + 1, y)
    south = inside_grid(inside, lz, x, y - 1)
    north = inside_grid(inside, lz, x, y + 1)
    count = centre + west + east + south + north
    reciprocal = ONE / wp.max(4 * centre + west + east + south + north, 1)
    for m in range(k):
        amount = down[y, x, m]
        if amount != 0 and count == 0:
            wp.atomic_add(carry, y, m, amount)
        elif amount != 0:
            left = count
            sent = wp.int32(0)
            if centre == 1:
                left -= 1
                sent = give(incoming, y, x, m, amount, sent, 4, reciprocal, int(left == 0))
            if west == 1:
                left -= 1
                sent = give(incoming, y, x - 1, m, amount, sent, 1, reciprocal, int(left == 0))
            if east == 1:
                left -= 1
                sent = give(incoming, y, x + 1, m, amount, sent, 1, reciprocal, int(left == 0))
            if south == 1:
                left -= 1
                sent = give(incoming, y - 1, x, m, amount, sent, 1, reciprocal, int(left == 0))
            if north == 1:
                sent = give(incoming, y + 1, x, m, amount, sent, 1, reciprocal, 1)


@wp.kernel(enable_backward=False)
def push_down(inside: wp.array3d(dtype=wp.uint8), layer: wp.array(dtype=wp.int32), down: wp.array3d(dtype=wp.int32),
              incoming: wp.array3d(dtype=wp.int32), carry: wp.array2d(dtype=wp.int32),
              depth: wp.array2d(dtype=wp.uint8)):
    """:func:`push_down_voxel` with one thread per voxel (CUDA)."""
    y, x = wp.tid()
    push_down_voxel(inside, layer, down, incoming, carry, depth, y, x)


@wp.kernel(enable_backward=False)
def count_inside_rows(inside: wp.array3d(dtype=wp.uint8), layer: wp.array(dtype=wp.int32),
                      counts: wp.array(dtype=wp.int32)):
    """Inside voxels of each row of slab layer ``layer[0]``."""
    y = wp.tid()
    lz = layer[0]
    n = wp.int32(0)
    for x in range(inside.shape[2]):
        if inside[lz, y, x] != wp.uint8(0):
            n += 1
    counts[y] = n


@wp.kernel(enable_backward=False)
def move_carries(counts: wp.array(dtype=wp.int32), carry: wp.array2d(dtype=wp.int32)):
    """Carries of empty rows move on to the next non-empty row (after the last one: back to it); in an
    empty layer they all wait in row 0."""
    pass_on_empty_row_carries(counts, carry)


@wp.kernel(enable_backward=False)
def spread_carries(inside: wp.array3d(dtype=wp.uint8), layer: wp.array(dtype=wp.int32),
                   counts: wp.array(dtype=wp.int32), carry: wp.array2d(dtype=wp.int32),
                   incoming: wp.array3d(dtype=wp.int32)):
    """Splits row y's carry exactly over the row's inside voxels (the n-th gets its rank's share)."""
    y = wp.tid()
    lz = layer[0]
    n = wp.int64(counts[y])
    moving = wp.int32(0)
    for m in range(carry.shape[1]):
        moving = moving | carry[y, m]
    if n == wp.int64(0) or moving == 0:
        return
    rank = wp.int64(0)
    for x in range(inside.shape[2]):
        if inside[lz, y, x] != wp.uint8(0):
            for m in range(carry.shape[1]):
                total = wp.int64(carry[y, m])
                share = floor_div(total * (rank + wp.int64(1)), n) - floor_div(total * rank, n)
                incoming[y, x, m] = incoming[y, x, m] + int(share)
            rank += wp.int64(1)
    for m in range(carry.shape[1]):
        carry[y, m] = 0


@wp.kernel(enable_backward=False)
def advance_layer(layer: wp.array(dtype=wp.int32)):
    """Moves the layer record (slab layer, global layer, grid layers left above) one layer up."""
    layer[0] = layer[0] + 1
    layer[1] = layer[1] + 1
    layer[2] = layer[2] - 1


@wp.func(inline=True)
def diffuse_voxel(fractions: wp.array4d(dtype=wp.float32), inside: wp.array3d(dtype=wp.uint8),
                  depth: wp.array2d(dtype=wp.uint8), incoming: wp.array3d(dtype=wp.int32),
                  down: wp.array3d(dtype=wp.int32), carry: wp.array2d(dtype=wp.int32),
                  labels: wp.array3d(dtype=wp.uint8), lz: int, z: int, left: int, p: int, r: int,
                  seed: wp.uint32, jitter: int):
    """Processes scan position (p, r) of slab layer lz (global layer z): label, downward error, in-layer push."""
    fx = z & 1
    fy = (z >> 1) & 1
    y = scan_flip(r, inside.shape[1], fy)
    x = scan_flip(p, inside.shape[2], fx)
    k = fractions.shape[3]
    if inside[lz, y, x] == wp.uint8(0):
        for m in range(k):
            down[y, x, m] = 0
        labels[lz, y, x] = wp.uint8(0)
        return
    adjustment = quantise_adjustment(fractions, lz, y, x)
    chosen = choose_material(fractions, incoming, lz, y, x, adjustment, voxel_hash(seed, x, y, z), jitter)
    share = down_share(int(depth[y, x]), left)
    ahead = inside_scan(inside, lz, p + 1, r, fx, fy)
    behind_below = inside_scan(inside, lz, p - 1, r + 1, fx, fy)
    below = inside_scan(inside, lz, p, r + 1, fx, fy)
    ahead_below = inside_scan(inside, lz, p + 1, r + 1, fx, fy)
    spread = ahead + behind_below + below + ahead_below
    if spread == 0 and left > 0:
        share = DOWN_UNIT
    for m in range(k):
        error = requested_q16(fractions, lz, y, x, m, adjustment) + incoming[y, x, m]
        if m == chosen:
            error = error - ONE
        error = wp.clamp(error, -RESIDUAL_LIMIT, RESIDUAL_LIMIT)
        sent_down = (error * share) >> 8
        down[y, x, m] = sent_down
        if spread > 0:
            push_in_layer(incoming, inside.shape[2], inside.shape[1], p, r, fx, fy, m, error - sent_down, ahead,
                          behind_below, below, ahead_below)
        elif left == 0:
            wp.atomic_add(carry, y, m, error - sent_down)
    labels[lz, y, x] = wp.uint8(chosen + 1)


@wp.kernel(enable_backward=False)
def count_tile_labels(labels: wp.array3d(dtype=wp.uint8), window: int, counts: wp.array4d(dtype=wp.int64)):
    """Labels of each material in one ``window x window`` column tile of one layer (one thread per tile)."""
    z, tile_y, tile_x = wp.tid()
    for y in range(tile_y * window, wp.min(tile_y * window + window, labels.shape[1])):
        for x in range(tile_x * window, wp.min(tile_x * window + window, labels.shape[2])):
            label = int(labels[z, y, x])
            if label > 0:
                counts[z, tile_y, tile_x, label - 1] += wp.int64(1)


@wp.kernel(enable_backward=False)
def diffuse_wavefront_step(fractions: wp.array4d(dtype=wp.float32), inside: wp.array3d(dtype=wp.uint8),
                           depth: wp.array2d(dtype=wp.uint8), incoming: wp.array3d(dtype=wp.int32),
                           down: wp.array3d(dtype=wp.int32), carry: wp.array2d(dtype=wp.int32),
                           labels: wp.array3d(dtype=wp.uint8), layer: wp.array(dtype=wp.int32), step: int,
                           seed: wp.uint32, jitter: int):
    """One wavefront of a layer: row r processes scan position step - 2 r (the GPU schedule)."""
    r = wp.tid()
    lz = layer[0]
    z = layer[1]
    left = layer[2]
    p = step - 2 * r
    if p >= 0 and p < inside.shape[2]:
        diffuse_voxel(fractions, inside, depth, incoming, down, carry, labels, lz, z, left, p, r, seed, jitter)


SCAN_RANGE_PARAM = 18
"""Index of the CPU kernel's first range parameter (layer_begin, layer_end, row_begin, row_end, carries)."""


class ErrorDiffusionAllocator(Allocator):
    """Structured dithering; slabs must arrive in order z0 = 0, nz0, nz0 + nz1, ... (any sizes).

    Args:
        jitter: Amplitude of the seeded decision jitter, as a fraction of one voxel (0 disables).
        schedule: "sequential" (one thread a slab), "pipelined" (CPU: pairs of layers on two threads, the
            second a band of rows behind), "wavefront" (parallel rows) or "auto" (CPU pipelined where more
            than one thread is allowed, else sequential; CUDA wavefront). All schedules give identical labels.
        threads: CPU threads of the pipelined schedule (None: the cores, at most 2, the most that helps).
        band_rows: Rows per band of the pipelined schedule (None: about a 16th of a layer, at least 8).
    """

    method = "error-diffusion"
    SCHEDULES = ("auto", "sequential", "pipelined", "wavefront")

    def __init__(self, grid_shape, n_materials, seed=0, device=None, validate=True, jitter: float = 0.05,
                 schedule: str = "auto", threads: int | None = None, band_rows: int | None = None):
        super().__init__(grid_shape, n_materials, seed, device, validate)
        if not 0.0 <= jitter <= 0.5 or schedule not in self.SCHEDULES:
            raise PlanError(f"bad error-diffusion options jitter={jitter!r}, schedule={schedule!r}",
                            self.where, f"jitter lies in [0, 0.5]; schedule is one of {', '.join(self.SCHEDULES)}")
        if (threads is not None and int(threads) < 1) or (band_rows is not None and int(band_rows) < 1):
            raise PlanError(f"bad error-diffusion options threads={threads!r}, band_rows={band_rows!r}", self.where,
                            "threads and band_rows are at least 1 (or None for the defaults)")
        self.jitter_q16 = int(round(jitter * ONE))
        self.threads = int(threads) if threads is not None else min(os.cpu_count() or 1, MAX_USEFUL_THREADS)
        if schedule == "auto":
            schedule = "wavefront" if self.device.is_cuda else "pipelined" if self.threads > 1 else "sequential"
        if schedule == "pipelined" and self.device.is_cuda:
            raise PlanError("the pipelined error-diffusion schedule runs on the CPU", self.where,
                            "use schedule='wavefront' (or 'auto') on CUDA")
        self.schedule = schedule
        self.band_rows = int(band_rows) if band_rows is not None else max(8, -(-self.grid_shape[1] // 16))
        self.helper_seconds = 0.0  # CPU seconds of the pipelined schedule's threads besides the caller's
        _, ny, nx = self.grid_shape
        k, device = self.n_materials, self.device
        self._down = wp.zeros((ny, nx, k), dtype=wp.int32, device=device)
        self._incoming = wp.zeros((ny, nx, k), dtype=wp.int32, device=device)
        self._depth = wp.zeros((ny, nx), dtype=wp.uint8, device=device)
        self._carry = wp.zeros((ny, k), dtype=wp.int32, device=device)
        self._rows = wp.zeros(ny, dtype=wp.int32, device=device)
        self._layer_record = wp.zeros(3, dtype=wp.int32, device=device)  # slab layer, global layer, layers left
        self.next_z0 = 0
        self._window = 0
        self._tile_counts = None
        self._hashes = None
        self.stages = ALL_STAGES  # the CPU kernel's stages (a subset only to profile them)
        self._rings = None
        self.pipeline = LayerPipeline  # runs the pipelined schedule's bands (another order only to test it)

    def reset(self) -> None:
        """Forgets the carried error, so the next slab must start at z0 = 0 again."""
        for state in (self._down, self._depth, self._carry):
            state.zero_()
        self.next_z0 = 0

    def allocate_counting(self, fractions, inside, z0: int, window: int) -> tuple[np.ndarray, np.ndarray]:
        """Labels one slab (as :meth:`allocate`, numpy out) and counts each material's labels in the slab's
        ``window x window`` column tiles of every layer (tiles from the grid origin, the last ones partial).

        Returns:
            (labels (nz, ny, nx) uint8, counts (nz, ceil(ny / window), ceil(nx / window), k) int64).
        """
        if window < 1:
            raise PlanError(f"the tile window must be at least 1 voxel, got {window!r}", self.where,
                            "pass the fidelity window edge, e.g. 8")
        self._window = int(window)
        try:
            labels = self.allocate(fractions, inside, z0)
        finally:
            self._window = 0
        return labels, self._tile_counts

    def _label(self, slab: Slab, labels: wp.array) -> None:
        if slab.z0 == 0:
            self.reset()
        if slab.z0 != self.next_z0:
            raise PlanError(f"error diffusion expected the slab at z0={self.next_z0}, got z0={slab.z0}",
                            self.where, "feed slabs in increasing z without gaps, or restart at z0=0")
        nz, ny, nx = slab.shape
        window = self._window
        tiles = (nz, -(-ny // window), -(-nx // window), self.n_materials) if window else (1, 1, 1, 1)
        realised = wp.zeros(tiles, dtype=wp.int64, device=self.device)
        if self.schedule in ("sequential", "pipelined"):
            self._scan(slab, labels, realised, window)
        else:
            self._wavefront(slab, labels)
            if window:
                wp.launch(count_tile_labels, dim=tiles[:3], device=self.device, inputs=[labels, window, realised])
        self._tile_counts = realised.numpy() if window else None  # host copy: exported state holds wp.arrays only
        self.next_z0 = slab.z0 + nz

    def _scan(self, slab: Slab, labels: wp.array, realised: wp.array, window: int) -> None:
        """The slab by the CPU kernel (flat views of every array): in one launch (sequential), or in bands of
        rows on the pipeline's threads."""
        out = labels if labels.is_contiguous else wp.empty(labels.shape, dtype=wp.uint8, device=self.device)
        nz = slab.shape[0]
        if self.schedule == "sequential" or self.threads == 1 or nz == 1:
            self._scan_launch(slab, out, realised, window, self._incoming).launch()
        else:
            launches = [self._scan_launch(slab, out, realised, window, ring) for ring in self._ring_buffers()]

            def scan(layer: int, r0: int, r1: int, carries: int, thread: int) -> None:
                launch = launches[thread]
                for index, value in enumerate((layer, layer + 1, r0, r1, carries)):
                    launch.set_param_at_index(SCAN_RANGE_PARAM + index, value)
                launch.launch()

            pipeline = self.pipeline(scan, self.threads, self.band_rows)
            self.helper_seconds += pipeline.run(slab.inside.numpy(), slab.z0)
        if out is not labels:
            wp.copy(labels, out)

    def _scan_launch(self, slab: Slab, out: wp.array, realised: wp.array, window: int, ring: wp.array) -> wp.Launch:
        """The CPU kernel's launch over the whole slab, recorded (its layer and row range can be changed)."""
        k = self.n_materials
        ints, floats = wp.types.vector(length=k, dtype=wp.int32), wp.types.vector(length=k, dtype=wp.float32)
        state = [ring.view(ints).flatten(), self._down.view(ints).flatten(), ring.flatten(), self._down.flatten(),
                 self._carry, self._rows]
        nz, ny, nx = slab.shape
        return wp.launch(slab_scan_kernel(k), dim=1, device=self.device, record_cmd=True, inputs=[
            slab.fractions.contiguous().view(floats).flatten(), slab.inside.contiguous().flatten(),
            self._depth.flatten(), *state, out.flatten(), self._column_hashes(), realised.flatten(), window,
            nx, slab.z0, self.grid_shape[0], self.jitter_q16, self.stages, 0, nz, 0, ny, 1])

    def _ring_buffers(self) -> tuple[wp.array, ...]:
        """Each pipeline thread's ring of four rows of error in flight (thread 0 uses ``_incoming``)."""
        if self._rings is None or len(self._rings) != self.threads:
            _, _, nx = self.grid_shape
            extra = tuple(wp.zeros((4, nx, self.n_materials), dtype=wp.int32, device=self.device)
                          for _ in range(self.threads - 1))
            self._rings = (self._incoming, *extra)  # a tuple: the carried state is the allocator's wp.arrays only
        return self._rings

    def _column_hashes(self) -> wp.array:
        """The voxel hash over (seed, x, y) of every column (flat), made once per allocator."""
        if self._hashes is None:
            _, ny, nx = self.grid_shape
            table = wp.empty((ny, nx), dtype=wp.uint32, device=self.device)
            wp.launch(column_hash, dim=(ny, nx), device=self.device, inputs=[wp.uint32(self.seed), table])
            self._hashes = (table.flatten(),)  # in a tuple: the carried state is the allocator's wp.arrays only
        return self._hashes[0]

    def _wavefront(self, slab: Slab, labels: wp.array) -> None:
        """The layers of a slab as wavefronts (on CUDA, each layer's launches replayed as a graph)."""
        self._layer_record.assign(np.array([0, slab.z0, self.grid_shape[0] - 1 - slab.z0], np.int32))
        graph = self._capture(slab, labels) if self.device.is_cuda else None
        for _ in range(slab.shape[0]):
            if graph is not None:
                wp.capture_launch(graph)
            else:
                self._layer(slab, labels)

    def _capture(self, slab: Slab, labels: wp.array):
        """One layer's launches as a CUDA graph (replayed per layer: the layer record advances on the
        device), or None where graphs cannot be captured (the launches then go one by one)."""
        try:
            with wp.ScopedCapture(device=self.device) as capture:
                self._layer(slab, labels)
        except Exception:  # noqa: BLE001 (no graph support here: plain launches give the same labels)
            return None
        return capture.graph

    def _layer(self, slab: Slab, labels: wp.array) -> None:
        """Brings the previous layer's error into the recorded layer, scans it as wavefronts and advances the
        record."""
        _, ny, nx = slab.shape
        device, record = self.device, self._layer_record
        self._incoming.zero_()
        wp.launch(push_down, dim=(ny, nx), device=device,
                  inputs=[slab.inside, record, self._down, self._incoming, self._carry, self._depth])
        wp.launch(count_inside_rows, dim=ny, device=device, inputs=[slab.inside, record, self._rows])
        wp.launch(move_carries, dim=1, device=device, inputs=[self._rows, self._carry])
        wp.launch(spread_carries, dim=ny, device=device,
                  inputs=[slab.inside, record, self._rows, self._carry, self._incoming])
        arrays = [slab.fractions, slab.inside, self._depth, self._incoming, self._down, self._carry, labels, record]
        for step in range(nx + 2 * (ny - 1)):
            wp.launch(diffuse_wavefront_step, dim=ny, device=device,
                      inputs=[*arrays, step, wp.uint32(self.seed), self.jitter_q16])
        wp.launch(advance_layer, dim=1, device=device, inputs=[record])


def carried_state_bytes(grid_shape: tuple[int, int, int], n_materials: int) -> int:
    """Device memory of the state besides the slab (downward and incoming error, depth, row carries)."""
    _, ny, nx = grid_shape
    return int(np.int64(ny) * nx * (8 * n_materials + 1) + ny * (4 * n_materials + 4))
