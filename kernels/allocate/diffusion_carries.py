"""Row carries of the CPU error-diffusion scan (:mod:`diffusion_scan`): error sent down from a voxel with no
inside target in the layer above (a top surface inside the grid).

Such a voxel's downward error goes to its row's carry; before the next layer is labelled, carries of empty
rows move on to the next non-empty row (after the last one: back to it; in an empty layer they all wait in
row 0) and each row's carry is split exactly over its inside voxels, as the CUDA schedule of
:mod:`error_diffusion` does. The scan of a layer adds the carries of its own voxels as it goes (it reads the
next layer's mask where that is in the slab); the first layer of a slab looks at the previous layer's
voxels (depth > 0) first. Rare work, so plain Warp indexing.

Arrays are flat: masks (nz * ny * nx) from ``layer_start``, ``incoming`` (ny * nx * k) from a ring row's slot,
``down`` (ny * nx * k).
"""

import warp as wp

from wfab.kernels.allocate.diffusion_rules import floor_div
from wfab.kernels.allocate.hashing import MAX_MATERIALS

vec8i = wp.types.vector(length=MAX_MATERIALS, dtype=wp.int32)


@wp.func
def uncovered(inside: wp.array(dtype=wp.uint8), layer_start: int, nx: int, ny: int, x: int, y: int) -> int:
    """1 when no voxel of the plus stencil around (x, y) is inside the layer whose mask starts at
    ``layer_start``."""
    row = layer_start + y * nx
    if inside[row + x] != wp.uint8(0):
        return 0
    if x > 0 and inside[row + x - 1] != wp.uint8(0):
        return 0
    if x + 1 < nx and inside[row + x + 1] != wp.uint8(0):
        return 0
    if y > 0 and inside[row - nx + x] != wp.uint8(0):
        return 0
    if y + 1 < ny and inside[row + nx + x] != wp.uint8(0):
        return 0
    return 1


@wp.func
def carry_uncovered(inside: wp.array(dtype=wp.uint8), depth: wp.array(dtype=wp.uint8),
                    down: wp.array(dtype=wp.int32), carry: wp.array2d(dtype=wp.int32), layer_start: int, ny: int,
                    nx: int):
    """Adds the downward error of every voxel of the previous layer (depth > 0) with no inside voxel in its
    plus stencil in the layer at ``layer_start`` to its row's carry (a slab's first layer)."""
    k = carry.shape[1]
    for y in range(ny):
        for x in range(nx):
            if depth[y * nx + x] != wp.uint8(0) and inside[layer_start + y * nx + x] == wp.uint8(0):
                if uncovered(inside, layer_start, nx, ny, x, y) == 1:
                    for m in range(k):
                        carry[y, m] += down[(y * nx + x) * k + m]


@wp.func
def carries_pending(carry: wp.array2d(dtype=wp.int32)) -> int:
    """1 when some row carry is not zero."""
    for y in range(carry.shape[0]):
        for m in range(carry.shape[1]):
            if carry[y, m] != 0:
                return 1
    return 0


@wp.func
def carries_pending_from(carry: wp.array2d(dtype=wp.int32), first_row: int, fy: int) -> int:
    """1 when some row carry of scan rows ``[first_row, ny)`` is not zero (rows in scan order: y reversed
    when ``fy`` is 1); the rows before it are not read (the layer above may be writing them)."""
    ny = carry.shape[0]
    for r in range(first_row, ny):
        y = r
        if fy == 1:
            y = ny - 1 - r
        for m in range(carry.shape[1]):
            if carry[y, m] != 0:
                return 1
    return 0


@wp.func
def pass_on_empty_row_carries(counts: wp.array(dtype=wp.int32), carry: wp.array2d(dtype=wp.int32)):
    """Carries of empty rows (``counts[y] == 0``) move on to the next non-empty row (after the last one: back
    to it); in an empty layer they all wait in row 0."""
    k = carry.shape[1]
    pending = vec8i()
    last = wp.int32(-1)
    for y in range(carry.shape[0]):
        for m in range(k):
            pending[m] = pending[m] + carry[y, m]
            carry[y, m] = 0
        if counts[y] > 0:
            for m in range(k):
                carry[y, m] = pending[m]
                pending[m] = 0
            last = y
    if last < 0:
        last = 0
    for m in range(k):
        carry[last, m] = carry[last, m] + pending[m]


@wp.func
def move_carries(inside: wp.array(dtype=wp.uint8), counts: wp.array(dtype=wp.int32),
                 carry: wp.array2d(dtype=wp.int32), layer_start: int, nx: int):
    """Counts the inside voxels of each row of the layer at ``layer_start`` and moves the carries of empty
    rows on to the next non-empty row (after the last one: back to it; in an empty layer: to row 0)."""
    ny = carry.shape[0]
    for y in range(ny):
        n = wp.int32(0)
        for x in range(nx):
            n += wp.min(int(inside[layer_start + y * nx + x]), 1)
        counts[y] = n
    pass_on_empty_row_carries(counts, carry)


@wp.func
def spread_row_carry(inside: wp.array(dtype=wp.uint8), counts: wp.array(dtype=wp.int32),
                     carry: wp.array2d(dtype=wp.int32), incoming: wp.array(dtype=wp.int32), layer_start: int,
                     nx: int, y: int, slot: int):
    """Splits row y's carry exactly over the row's inside voxels (the n-th gets its rank's share) into its
    ``incoming`` row at ``slot``; an empty row keeps it."""
    k = carry.shape[1]
    n = wp.int64(counts[y])
    moving = wp.int32(0)
    for m in range(k):
        moving = moving | carry[y, m]
    if n == wp.int64(0) or moving == 0:
        return
    rank = wp.int64(0)
    for x in range(nx):
        if inside[layer_start + y * nx + x] != wp.uint8(0):
            for m in range(k):
                total = wp.int64(carry[y, m])
                share = floor_div(total * (rank + wp.int64(1)), n) - floor_div(total * rank, n)
                incoming[(slot + x) * k + m] += int(share)
            rank += wp.int64(1)
    for m in range(k):
        carry[y, m] = 0
