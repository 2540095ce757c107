"""The CPU grid kernels of a design: one thread per voxel over flat arrays (``sample_voxels``) where Warp's
CPU compiler can vectorise it, else one thread per row of voxels (``sample_rows``). CUDA keeps
``sample_grid`` (:mod:`wfab.kernels.render`).

``sample_voxels`` is a 1-D launch whose arrays are all 1-D: Warp then compiles a variant with unit strides
and its task loop inlined, which LLVM vectorises across neighbouring voxels (several voxels per
instruction; about half the CPU time of the row kernel for a smooth box and sphere). The statements are
the design's, in the same order, on the same voxel centres, and vector square roots, divisions, minima
and fused multiply-adds round exactly as the scalar ones do, so the values are the same bytes. A design
with inputs of more dimensions (sampled volumes, tables, a mesh's per-slab arrays) misses that variant,
and the row kernel is faster for it (one thread per voxel without it costs more than a row loop).

In the row kernel, statements that do not change along a row (parameter loads, anything of ``k`` and
``j`` only) run once before the loop: the same operations on the same values, so the same results; Warp's
CPU compiler cannot move the parameter loads itself, as they might alias the stores.
"""

from __future__ import annotations

import dataclasses
import re

from .codegen import Program
from .render import GRID_SIGNATURE, TargetKernel, module_header, render_target_kernel, store_lines

ROW_SIGNATURE = GRID_SIGNATURE.replace("defined_out: wp.array4d(dtype=wp.uint8)",
                                       "defined_out: wp.array4d(dtype=wp.uint8), nx: int")
ROW_HEAD = "k, j = wp.tid()\n{invariant}for i in range(nx):\n    p = {{centre}}"
VOXEL_SIGNATURE = """origin: wp.vec3, spacing: wp.vec3, z0: int, params: wp.array(dtype=wp.float32),
    sdf_out: wp.array(dtype=wp.float32), values_out: wp.array(dtype=wp.float32),
    defined_out: wp.array(dtype=wp.uint8), nx: int, ny: int{extra}"""
# flat index -> (i, j, k) of the slab, then the one voxel-centre expression of every grid kernel
VOXEL_HEAD = "tid = wp.tid()\nrow = tid // nx\ni = tid - row * nx\nk = row // ny\nj = row - k * ny\np = {centre}"
VOXEL_LIMIT = 2**31 - 1  # voxels of one launch: Warp's 32-bit thread index (and its unit-stride variant)
MULTI_DIMENSIONAL = re.compile(r"\barray[2-4]d\b|\bndim\s*=")
ASSIGNMENT = re.compile(r"([A-Za-z_]\w*) = (.+)")
NAME = re.compile(r"[A-Za-z_]\w*")
ROW_VARYING = frozenset({"p", "i"})  # what changes along a row (k and j are the thread's own)


def _strip_header(program: Program, source: str) -> str:
    header = module_header(program)
    if not source.startswith(header):
        raise AssertionError("render_target_kernel no longer starts with module_header")
    return source[len(header):]


def split_row_invariant(lines: list[str], varying: frozenset[str] = ROW_VARYING) -> tuple[list[str], list[str]]:
    """The statements that are the same for every voxel of a row (none reads ``p``, ``i`` or a statement
    that does) and the others, each in program order; all statements stay in the loop if any is not a plain
    ``name = expression``."""
    matches = [ASSIGNMENT.fullmatch(line) for line in lines]
    if not all(matches):
        return [], list(lines)
    varying, invariant, per_voxel = set(varying), [], []
    for line, match in zip(lines, matches, strict=True):
        if varying.intersection(NAME.findall(match.group(2))):
            varying.add(match.group(1))
            per_voxel.append(line)
        else:
            invariant.append(line)
    return invariant, per_voxel


def render_row_kernel(program: Program) -> str:
    """Source of the ``sample_rows`` kernel (without the module header) for a grid-mode program."""
    invariant, per_voxel = split_row_invariant(program.lines)
    escaped = "".join(f"{line}\n" for line in invariant).replace("{", "{{").replace("}", "}}")
    head = ROW_HEAD.format(invariant=escaped)
    program = dataclasses.replace(program, lines=per_voxel)
    target = TargetKernel("sample_rows", ROW_SIGNATURE, head, tuple(store_lines(program, "k, j, i")), depth=4)
    return _strip_header(program, render_target_kernel(program, target))


def voxel_kernel_fits(program: Program) -> bool:
    """Whether the design's inputs let ``sample_voxels`` take Warp's vectorised variant (all 1-D)."""
    return not any(MULTI_DIMENSIONAL.search(type_) for _, type_ in [*program.extra_args, *program.slab_args])


def flat_store_lines(program: Program) -> list[str]:
    """Stores of sdf, values and defined flags of voxel ``tid`` into flat arrays (row-major, as the 4-D)."""
    width, count = max(sum(r.width for r in program.requests), 1), max(len(program.requests), 1)
    lines, column = [f"sdf_out[tid] = {program.sdf}"], 0
    for slot, request in enumerate(program.requests):
        value = program.outputs[request.key]
        for comp in value.comps:
            lines.append(f"values_out[tid * {width} + {column}] = {comp}")
            column += 1
        lines.append(f"defined_out[tid * {count} + {slot}] = wp.uint8(flag({value.defined}))")
    return lines


def render_voxel_kernel(program: Program) -> str:
    """Source of the ``sample_voxels`` kernel (without the module header) for a grid-mode program."""
    target = TargetKernel("sample_voxels", VOXEL_SIGNATURE, VOXEL_HEAD, tuple(flat_store_lines(program)))
    return _strip_header(program, render_target_kernel(program, target))
