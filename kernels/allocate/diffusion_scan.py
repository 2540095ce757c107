"""The CPU schedule of 3-D error diffusion: one thread labels a whole slab, layer after layer, in scan order.

It does the integer operations of the CUDA wavefront (:mod:`error_diffusion`) in another order, so the labels
are the same (integer sums do not depend on order), arranged for one core:

- The push-down is fused into the scan: while row r of a layer is labelled, row r + 1 of the layer below
  splits its downward error (plus stencil, so row r then has all of it). Its share for row r goes straight
  into the voxel being labelled, its share for row r + 2 is the first write there (a store, so no pass
  clears anything) and its shares along row r + 1 join the in-layer shares bound there.
- The error in flight lives in a ring of four rows of ``incoming`` (row y in ``y & 3``) that stays in cache,
  and registers hold each share until its target's last source has given (the voxel ahead's, and target
  x - step of row r + 1 after voxel x), so a voxel costs one add per target row, not one per target.
- Interior sources use the constant Q16 reciprocals of the full stencils (4096 in the layer, 8192 down),
  others the general exact splits of :mod:`diffusion_rules`.
- Error sent down from a voxel with no inside target in the layer above (under a top surface) goes to its
  row's carry as it is sent (the scan reads the next layer's mask where it is in the slab; a slab's first
  layer looks back first), so its source pushes nothing. A layer with carries moves them along its rows
  first and spreads each row's just before the row is labelled (:mod:`diffusion_carries`).
- Material loops are unrolled for the slab's material count (one kernel per count); the contiguous flat arrays
  are read and written without Warp's index wrapping; the voxel hash's first words (seed, x, y) come from a
  table; the realised label counts per ``window x window`` column tile (the fidelity report's tile sums)
  add up in registers.

Axes: ``fractions[z, y, x, m]``; rows of a layer run along x.
"""

import functools

import warp as wp

from wfab.kernels.allocate.diffusion_carries import (
    carries_pending,
    carries_pending_from,
    carry_uncovered,
    move_carries,
    spread_row_carry,
    uncovered,
)
from wfab.kernels.allocate.diffusion_rules import (
    DOWN_UNIT,
    ONE,
    RAMP_LAYERS,
    RESIDUAL_LIMIT,
    decision_jitter,
    down_share,
    down_share_to,
    in_layer_shares,
    q16_share,
    scan_flip,
)
from wfab.kernels.allocate.hashing import HASH_GOLDEN, mix32

RING_ROWS_MASK = 3
"""``incoming`` keeps row y of a layer in its row ``y & 3``: rows r, r + 1 and r + 2 are alive while row r is
labelled."""

CHECK_STAGE, PUSH_STAGE, SCAN_STAGE = 1, 2, 4
"""Stages of a layer: the row carries (found for a slab's first layer, moved and spread where there are
any; the scan finds those of the next layers), the push-down fused into the scan, the scan (subsets only to
profile them: ``bench/bench_allocate.py``)."""
ALL_STAGES = CHECK_STAGE | PUSH_STAGE | SCAN_STAGE

@wp.kernel(enable_backward=False)
def column_hash(seed: wp.uint32, table: wp.array2d(dtype=wp.uint32)):
    """The voxel hash chained over (seed, x, y): ``voxel_hash(seed, x, y, z) == mix32(table[y, x] + z + G)``."""
    y, x = wp.tid()
    h = mix32(seed + HASH_GOLDEN)
    h = mix32(h + wp.uint32(x) + HASH_GOLDEN)
    table[y, x] = mix32(h + wp.uint32(y) + HASH_GOLDEN)


# Element access of the contiguous flat arrays of the scan without Warp's negative-index wrap and stride
# multiply (the scan's indices are in range by construction): one move each instead of about ten, which is
# most of a voxel's instructions on the CPU.
@wp.func_native("return array.data[index];")
def byte_at(array: wp.array(dtype=wp.uint8), index: int) -> wp.uint8: ...


@wp.func_native("array.data[index] = value;")
def set_byte(array: wp.array(dtype=wp.uint8), index: int, value: wp.uint8): ...


@wp.func_native("return array.data[index];")
def word_at(array: wp.array(dtype=wp.uint32), index: int) -> wp.uint32: ...


@wp.func_native("array.data[index] += value;")
def add_count(array: wp.array(dtype=wp.int64), index: int, value: wp.int64): ...


@wp.func(inline=True)
def flag(mask: wp.array(dtype=wp.uint8), index: int) -> int:
    """1 when flat voxel ``index`` of an inside mask is inside."""
    return wp.min(int(byte_at(mask, index)), 1)


@functools.cache
def slab_scan_kernel(materials: int) -> wp.Kernel:
    """The sequential slab kernel for ``materials`` materials (material loops unrolled).

    Its arrays are flat views: ``fractions`` (nz * ny * nx vectors of k), ``inside`` and ``labels`` (nz * ny *
    nx), ``depth`` and ``hashes`` (:func:`column_hash`, ny * nx), ``incoming`` and ``down`` (ny * nx vectors of
    k, and the same memory as scalars), ``realised`` (nz * TY * TX * k).
    """
    k = int(materials)
    qvec = wp.types.vector(length=k, dtype=wp.int32)
    fvec = wp.types.vector(length=k, dtype=wp.float32)

    @wp.func_native("return array.data[index];")
    def fractions_at(array: wp.array(dtype=fvec), index: int) -> fvec: ...

    @wp.func_native("return array.data[index];")
    def vector_at(array: wp.array(dtype=qvec), index: int) -> qvec: ...

    @wp.func_native("array.data[index] = value;")
    def set_vector(array: wp.array(dtype=qvec), index: int, value: qvec): ...

    @wp.func_native("array.data[index] += value;")
    def add_vector(array: wp.array(dtype=qvec), index: int, value: qvec): ...

    @wp.func(module="unique")
    def requested(fractions: fvec) -> qvec:
        """The voxel's Q16 fractions, the largest one adjusted so they sum to exactly ONE (0 if all are 0)."""
        q = qvec()
        total = wp.int32(0)
        largest = wp.int32(0)
        largest_q = wp.int32(-1)
        for m in range(k):
            value = wp.max(int(fractions[m] * 65536.0 + 0.5), 0)
            q[m] = value
            total += value
            if value > largest_q:
                largest = m
                largest_q = value
        if total != 0:
            q[largest] = q[largest] + ONE - total
        return q

    @wp.func(module="unique")
    def shares(amount: qvec, weight_reciprocal: int) -> qvec:
        """:func:`q16_share` of every material."""
        out = qvec()
        for m in range(k):
            out[m] = q16_share(amount[m], weight_reciprocal)
        return out

    @wp.func(module="unique")
    def general_push(amount: qvec, target: int, step: int, fy: int, behind: int, centre: int, ahead: int,
                     toward: int, away: int) -> qvec:
        """Every material's share of a downward ``amount`` for one target of a source with some targets outside;
        targets and flags by scan direction (0 behind, 1 centre, 2 ahead in the row; 3 toward the row being
        labelled, 4 away from it)."""
        west = wp.where(step > 0, behind, ahead)
        east = wp.where(step > 0, ahead, behind)
        south = wp.where(fy == 0, toward, away)
        north = wp.where(fy == 0, away, toward)
        grid_target = wp.int32(0)  # centre 0, west 1, east 2, south 3, north 4
        if target == 0 or target == 2:
            grid_target = wp.where((target == 2) == (step > 0), 2, 1)
        elif target > 2:
            grid_target = wp.where((target == 4) == (fy == 0), 4, 3)
        out = qvec()
        for m in range(k):
            out[m] = down_share_to(amount[m], grid_target, centre, west, east, south, north)
        return out

    @wp.func(module="unique")
    def push_first_row(inside: wp.array(dtype=wp.uint8), incoming: wp.array(dtype=qvec), down: wp.array(dtype=qvec),
                       layer_start: int, nx: int, y: int, y_next: int, fx: int, fy: int):
        """The downward error of scan row 0 (grid row y) of the previous layer, the first write of this layer
        into its rows 0 and 1 of the ring (stores)."""
        step = 1 - 2 * fx
        x = fx * (nx - 1)
        slot = (y & RING_ROWS_MASK) * nx
        slot_next = (y_next & RING_ROWS_MASK) * nx
        behind = wp.int32(0)
        centre = flag(inside, layer_start + y * nx + x)
        waiting_behind = qvec()
        waiting_here = qvec()
        for p in range(nx):
            ahead = wp.int32(0)
            if p + 1 < nx:
                ahead = flag(inside, layer_start + y * nx + x + step)
            away = wp.int32(0)
            if y_next >= 0:
                away = flag(inside, layer_start + y_next * nx + x)
            amount = vector_at(down, y * nx + x)
            push_behind = qvec()
            push_centre = qvec()
            push_ahead = qvec()
            forward = qvec()
            if centre + behind + ahead + away > 0:  # (none inside: the error went to the row carry)
                push_behind = general_push(amount, 0, step, fy, behind, centre, ahead, 0, away)
                push_centre = general_push(amount, 1, step, fy, behind, centre, ahead, 0, away)
                push_ahead = general_push(amount, 2, step, fy, behind, centre, ahead, 0, away)
                forward = general_push(amount, 4, step, fy, behind, centre, ahead, 0, away)
            if y_next >= 0:
                set_vector(incoming, slot_next + x, forward)
            if p > 0:
                set_vector(incoming, slot + x - step, waiting_behind + push_behind)
            waiting_behind = waiting_here + push_centre
            waiting_here = push_ahead
            behind = centre
            centre = ahead
            x += step
        set_vector(incoming, slot + x - step, waiting_behind)

    @wp.func(module="unique")
    def diffuse_row(fractions: wp.array(dtype=fvec), inside: wp.array(dtype=wp.uint8), depth: wp.array(dtype=wp.uint8),
                    incoming: wp.array(dtype=qvec), down: wp.array(dtype=qvec), carry: wp.array2d(dtype=wp.int32),
                    labels: wp.array(dtype=wp.uint8), hashes: wp.array(dtype=wp.uint32),
                    realised: wp.array(dtype=wp.int64), window: int, tile_row: int, layer_start: int,
                    next_start: int, z: int, left: int, nx: int, y: int, y_next: int, y_far: int, fused: int, fy: int,
                    jitter: int):
        """Labels grid row y of the layer in scan order (x reversed on odd z); where ``fused``, the previous
        layer's row ``y_next`` pushes its downward error at the same time (its share for row y straight into
        the scanned voxel, its first write to row ``y_far`` as a store). Shares bound for the voxel ahead and
        for row ``y_next`` wait in registers until final (one add per target), and so do the tile counts.
        A voxel with no inside voxel in its plus stencil in the layer of the mask at ``next_start`` (-1: not in
        this slab) adds what it sends down to the row carry."""
        fx = z & 1
        step = 1 - 2 * fx
        x = fx * (nx - 1)
        row = y * nx
        mask_row = layer_start + row
        mask_next = layer_start + y_next * nx
        mask_far = layer_start + y_far * nx
        slot = (y & RING_ROWS_MASK) * nx
        slot_next = (y_next & RING_ROWS_MASK) * nx
        slot_far = (y_far & RING_ROWS_MASK) * nx
        full_share = down_share(RAMP_LAYERS + 1, left)
        here = flag(inside, mask_row + x)
        behind_below = wp.int32(0)
        below = wp.int32(0)
        if y_next >= 0:
            below = flag(inside, mask_next + x)
        tile_x = x / wp.max(window, 1)
        in_tile = x - tile_x * window
        tile_counts = qvec()
        from_behind = qvec()  # this voxel's share from the voxel behind it
        waiting_behind = qvec()  # row y_next, target x - step: its last source is this voxel
        waiting_here = qvec()  # row y_next, target x
        for p in range(nx):
            ahead = wp.int32(0)
            ahead_below = wp.int32(0)
            if p + 1 < nx:
                ahead = flag(inside, mask_row + x + step)
                if y_next >= 0:
                    ahead_below = flag(inside, mask_next + x + step)
            backward = qvec()
            push_behind = qvec()
            push_centre = qvec()
            push_ahead = qvec()
            if fused == 1 and y_next >= 0:
                away = wp.int32(0)
                if y_far >= 0:
                    away = flag(inside, mask_far + x)
                amount = vector_at(down, y_next * nx + x)
                forward = qvec()
                count = here + behind_below + below + ahead_below + away
                if count == 5:
                    middle = shares(amount, 32768)
                    side = shares(amount, 8192)
                    push_behind = side
                    push_centre = middle
                    push_ahead = side
                    backward = side
                    forward = amount - middle - side * 3
                    if fy == 1:
                        backward = forward
                        forward = side
                elif count > 0:  # (none inside: the error went to the row carry when it was sent down)
                    push_behind = general_push(amount, 0, step, fy, behind_below, below, ahead_below, here, away)
                    push_centre = general_push(amount, 1, step, fy, behind_below, below, ahead_below, here, away)
                    push_ahead = general_push(amount, 2, step, fy, behind_below, below, ahead_below, here, away)
                    backward = general_push(amount, 3, step, fy, behind_below, below, ahead_below, here, away)
                    forward = general_push(amount, 4, step, fy, behind_below, below, ahead_below, here, away)
                if y_far >= 0:
                    set_vector(incoming, slot_far + x, forward)
            cell = row + x
            to_ahead = qvec()
            to_behind_below = qvec()
            to_below = qvec()
            to_ahead_below = qvec()
            if here == 0:
                set_vector(down, cell, qvec())
                set_byte(depth, cell, wp.uint8(0))
                set_byte(labels, layer_start + cell, wp.uint8(0))
            else:
                q = requested(fractions_at(fractions, layer_start + cell))
                value = q + vector_at(incoming, slot + x) + from_behind + backward
                depth_here = wp.min(int(byte_at(depth, cell)) + 1, RAMP_LAYERS + 1)
                set_byte(depth, cell, wp.uint8(depth_here))
                bits = wp.uint32(0)
                if jitter != 0:
                    bits = mix32(word_at(hashes, cell) + wp.uint32(z) + HASH_GOLDEN)
                chosen = wp.int32(-1)
                best = wp.int32(0)
                for m in range(k):
                    if q[m] > 0:
                        score = value[m]
                        if jitter != 0:
                            score += decision_jitter(bits, m, jitter)
                        if chosen < 0 or score > best:
                            chosen = m
                            best = score
                spread = ahead + behind_below + below + ahead_below
                share = full_share
                if depth_here <= RAMP_LAYERS:
                    share = down_share(depth_here, left)
                if spread == 0 and left > 0:
                    share = DOWN_UNIT
                sent_down = qvec()
                for m in range(k):
                    error = value[m]
                    if m == chosen:
                        error -= ONE
                    error = wp.clamp(error, -RESIDUAL_LIMIT, RESIDUAL_LIMIT)
                    sent_down[m] = (error * share) >> 8
                    rest = error - sent_down[m]
                    if spread == 4:
                        to_ahead[m] = q16_share(rest, 28672)
                        to_behind_below[m] = q16_share(rest, 12288)
                        to_below[m] = q16_share(rest, 20480)
                        to_ahead_below[m] = rest - to_ahead[m] - to_behind_below[m] - to_below[m]
                    elif spread > 0:
                        split = in_layer_shares(rest, ahead, behind_below, below, ahead_below)
                        to_ahead[m] = split[0]
                        to_behind_below[m] = split[1]
                        to_below[m] = split[2]
                        to_ahead_below[m] = split[3]
                    elif left == 0:
                        carry[y, m] += rest
                set_vector(down, cell, sent_down)
                set_byte(labels, layer_start + cell, wp.uint8(chosen + 1))
                if chosen >= 0:
                    tile_counts[chosen] = tile_counts[chosen] + 1
                if next_start >= 0:  # no inside target above: the error sent down goes to the row carry
                    if byte_at(inside, next_start + cell) == wp.uint8(0):
                        if uncovered(inside, next_start, nx, carry.shape[0], x, y) == 1:
                            for m in range(k):
                                carry[y, m] += sent_down[m]
            if y_next >= 0:
                if p > 0:
                    add_vector(incoming, slot_next + x - step, waiting_behind + push_behind + to_behind_below)
                waiting_behind = waiting_here + push_centre + to_below
                waiting_here = push_ahead + to_ahead_below
            from_behind = to_ahead
            behind_below = below
            below = ahead_below
            here = ahead
            x += step
            in_tile += step
            if in_tile == window or in_tile < 0 or p + 1 == nx:
                if window > 0:
                    for m in range(k):
                        add_count(realised, (tile_row + tile_x) * k + m, wp.int64(tile_counts[m]))
                tile_counts = qvec()
                if in_tile == window:
                    in_tile = 0
                    tile_x += 1
                elif in_tile < 0:
                    in_tile = window - 1
                    tile_x -= 1
        if y_next >= 0:
            add_vector(incoming, slot_next + x - step, waiting_behind)

    @wp.kernel(enable_backward=False, module="unique")
    def diffuse_slab(fractions: wp.array(dtype=fvec), inside: wp.array(dtype=wp.uint8),
                     depth: wp.array(dtype=wp.uint8), incoming: wp.array(dtype=qvec), down: wp.array(dtype=qvec),
                     incoming_scalar: wp.array(dtype=wp.int32), down_scalar: wp.array(dtype=wp.int32),
                     carry: wp.array2d(dtype=wp.int32), counts: wp.array(dtype=wp.int32),
                     labels: wp.array(dtype=wp.uint8), hashes: wp.array(dtype=wp.uint32),
                     realised: wp.array(dtype=wp.int64), window: int, nx: int, z0: int, grid_layers: int,
                     jitter: int, stages: int, layer_begin: int, layer_end: int, row_begin: int, row_end: int,
                     carries: int):
        """Scan rows ``[row_begin, row_end)`` of slab layers ``[layer_begin, layer_end)`` (slab starting at global
        layer z0), on one thread: the whole slab is (0, layers, 0, ny); a band of one layer continues where the
        band before it stopped. ``carries`` 0: the caller knows no row carry is pending at the layer's start (the
        layer may then run while the one below is still being scanned). ``stages``: ALL_STAGES, or a subset for
        profiling, which leaves meaningless labels."""
        ny = carry.shape[0]
        tiles_y = (ny + window - 1) / wp.max(window, 1)
        tiles_x = (nx + window - 1) / wp.max(window, 1)
        layers = inside.shape[0] / (ny * nx)
        for lz in range(layer_begin, layer_end):
            z = z0 + lz
            fy = (z >> 1) & 1
            layer_start = lz * ny * nx
            next_start = wp.int32(-1)  # the scan sends the carries of the next layer where it is in the slab
            if lz + 1 < layers:
                next_start = layer_start + ny * nx
            spread = wp.int32(0)
            if stages & CHECK_STAGE != 0 and carries == 1:
                if row_begin > 0:  # a later band: the rows still to scan hold their carries of the layer's start
                    spread = carries_pending_from(carry, row_begin, fy)
                else:
                    if lz == 0:
                        carry_uncovered(inside, depth, down_scalar, carry, layer_start, ny, nx)
                    spread = carries_pending(carry)
                    if spread == 1:
                        move_carries(inside, counts, carry, layer_start, nx)
            if stages & PUSH_STAGE != 0 and row_begin == 0:
                push_first_row(inside, incoming, down, layer_start, nx, scan_flip(0, ny, fy),
                               wp.where(ny > 1, scan_flip(1, ny, fy), -1), z & 1, fy)
            if stages & SCAN_STAGE != 0:
                for r in range(row_begin, row_end):
                    y = scan_flip(r, ny, fy)
                    if spread == 1:
                        spread_row_carry(inside, counts, carry, incoming_scalar, layer_start, nx, y,
                                         (y & RING_ROWS_MASK) * nx)
                    y_next = wp.where(r + 1 < ny, scan_flip(r + 1, ny, fy), -1)
                    y_far = wp.where(r + 2 < ny, scan_flip(r + 2, ny, fy), -1)
                    diffuse_row(fractions, inside, depth, incoming, down, carry, labels, hashes, realised, window,
                                (lz * tiles_y + y / wp.max(window, 1)) * tiles_x, layer_start, next_start,
                                z, grid_layers - 1 - z, nx, y, y_next, y_far, (stages & PUSH_STAGE) / PUSH_STAGE, fy,
                                jitter)

    return diffuse_slab
