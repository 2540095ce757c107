"""The fused inkjet kernel: design evaluation, colour lookup, material allocation and fidelity sums in one
pass over a slab, rendered around the design's lowered program.

One thread owns one ``tile x tile`` column patch of one layer (CUDA), or on the CPU a strip ``tile`` voxels
wide across the whole layer (``strips``: the memoised chain below then runs once per grid column, not once
per patch column): it evaluates the design at each voxel centre, turns the requested fractions (or RGBA
through the colour table) into one label, and accumulates each patch's fidelity sums (inside count,
realised counts, requested sums) in one fixed order (columns, then rows; a strip takes a patch's sums up
again where its previous column left them), so the sums are identical on every device and no atomics race.
Labels: 0 outside, ``m + 1`` material m, 255 where the body requires fractions that are undefined (the
compiler reports those with the node and point).

Loop-invariant code motion: the design's statements are hoisted to the cheapest loop level they allow (once
per thread when they read only numbers and the layer, once per column when they read the column's x, else
per voxel), with the voxel centre split into its components. Then the longest chain of voxel statements fed
by one scalar (a translation chain: Shore hardness -> fractions) is memoised: it runs again only when its
input differs from the previous voxel's (down a column of an x gradient it runs once). Every value keeps its
float32 operations, so the labels do not change. Loops are clipped to the grid, so hoisted statements never
see a voxel outside it.

Methods: 0 stochastic (``voxel_uniform`` of seed and global voxel), 1 blue noise (the cached tile), 2
fractions only (error diffusion runs after, on ``fractions_out``).
"""

from __future__ import annotations

import re
from dataclasses import replace

from wfab.compilers.inkjet import color
from wfab.compilers.shared.voxel_run import UNDEFINED_LABEL
from wfab.kernels.allocate import blue_noise, hashing
from wfab.kernels.codegen import Program
from wfab.kernels.render import VOXEL_CENTRE, TargetKernel, render_target_kernel

STOCHASTIC, BLUE_NOISE, FRACTIONS_ONLY = 0, 1, 2

SIGNATURE = """origin: wp.vec3, spacing: wp.vec3, z0: int, ny: int, nx: int, tile: int,
    params: wp.array(dtype=wp.float32), method: int, seed: wp.uint32,
    thresholds: wp.array3d(dtype=wp.float32), tile_offset: wp.vec3i, color_table: wp.array4d(dtype=wp.float32),
    labels: wp.array3d(dtype=wp.uint8), fractions_out: wp.array4d(dtype=wp.float32),
    rgba_out: wp.array4d(dtype=wp.float32), store_fractions: int, store_rgba: int,
    inside_count: wp.array3d(dtype=wp.int64),
    realised: wp.array4d(dtype=wp.int64), wanted: wp.array4d(dtype=wp.float64){extra}"""

LOOP_HEAD = """k, ty, tx = wp.tid()
count_inside = int(0)
{accumulators}
pz = <pz>
{per_thread}
for i in range(tx * tile, wp.min(tx * tile + tile, nx)):
    px = <px>
{per_column}
    for j in range(ty * tile, wp.min(ty * tile + tile, ny)):
        py = <py>
        p = wp.vec3(px, py, pz)"""
STRIP_HEAD = """k, tx = wp.tid()
pz = <pz>
{per_thread}
for i in range(tx * tile, wp.min(tx * tile + tile, nx)):
    px = <px>
{per_column}
    for ty in range((ny + tile - 1) / tile):
        count_inside = int(0)
{accumulators}
        if i > tx * tile:
{reload}
        for j in range(ty * tile, wp.min(ty * tile + tile, ny)):
            py = <py>
            p = wp.vec3(px, py, pz)"""
IMPORTS = (hashing, blue_noise, color)  # the @wp.funcs the epilogue calls

ALLOCATE = """\
if sdf <= 0.0 and not ok:
    labels[k, j, i] = wp.uint8({undefined})
elif sdf <= 0.0:
    count_inside += 1
{accumulate}
    if store_fractions == 1:
{store}
    if method == {fractions_only}:
        labels[k, j, i] = wp.uint8(1)
    else:
        u = float(0.0)
        if method == {stochastic}:
            u = voxel_uniform(seed, i, j, k + z0)
        else:
            u = tile_threshold(thresholds, i, j, k + z0, tile_offset)
{pick}
        labels[k, j, i] = wp.uint8(pick + 1)
{realise}
else:
    labels[k, j, i] = wp.uint8(0)
"""


def centre_components(centre: str = VOXEL_CENTRE) -> list[str]:
    """The three scalar expressions of the shared voxel-centre ``wp.vec3(x, y, z)`` expression."""
    inner = " ".join(centre.split())[len("wp.vec3("):-1]
    parts, depth, start = [], 0, 0
    for index, char in enumerate(inner):
        depth += {"(": 1, ")": -1}.get(char, 0)
        if char == "," and depth == 0:
            parts.append(inner[start:index].strip())
            start = index + 1
    return [*parts, inner[start:].strip()]


_NAME = re.compile(r"[A-Za-z_]\w*")
_POINT_COMPONENT = re.compile(r"\bp\[([012])\]")
LEVEL_SEEDS = {"py": 2, "p": 2, "j": 2, "px": 1, "i": 1}
"""Loop level of the names the head defines: 0 once per thread, 1 per column, 2 per voxel."""


def hoist(lines: list[str]) -> tuple[list[str], list[str], list[str]]:
    """The program's ``name = expr`` statements split by the loop level they depend on (thread, column, voxel).

    ``p[0..2]`` become the centre's components ``px, py, pz``; a statement takes the deepest level of the
    names it reads (unknown names, such as ``params`` and library functions, are level 0)."""
    levels, split = dict(LEVEL_SEEDS), ([], [], [])
    for line in lines:
        line = _POINT_COMPONENT.sub(lambda match: "p" + "xyz"[int(match.group(1))], line)
        name, expression = line.split(" = ", 1)
        level = max((levels.get(ref, 0) for ref in _NAME.findall(expression)), default=0)
        levels[name.strip()] = level
        split[level].append(line)
    return split


def _chain_from(root: str, parsed: list[tuple[str, set[str]]], start: int, varying: set[str]) -> list[int]:
    """Indices of the statements after ``start`` whose varying inputs are ``root`` and earlier such ones."""
    members, chain = {root}, []
    for index in range(start + 1, len(parsed)):
        name, refs = parsed[index]
        if refs & varying and refs & varying <= members:
            members.add(name)
            chain.append(index)
    return chain


def memoise_chain(lines: list[str], keep: set[str], outer: set[str], shortest: int = 6) -> tuple[list[str], list[str]]:
    """Per-thread set-up lines and the voxel lines with the longest one-scalar chain memoised.

    The chain is recomputed only when its input differs from the last one it ran for (zero always
    recomputes, as -0.0 == 0.0); the set-up evaluates it once at 0.0 so every memo has its type.
    ``keep`` are names read after the voxel lines (the design's outputs), ``outer`` the names set per column
    (a chain reads none of them, so the set-up can run it once per thread)."""
    parsed = [(line.split(" = ", 1)[0], set(_NAME.findall(line.split(" = ", 1)[1]))) for line in lines]
    varying = {name for name, _ in parsed} | set(LEVEL_SEEDS) | outer
    best, root_at = [], -1
    for index, (name, _) in enumerate(parsed):
        if not _scalar_root(name, lines[index]):
            continue
        chain = _chain_from(name, parsed, index, varying)
        if len(chain) > len(best):
            best, root_at = chain, index
    if len(best) < shortest:
        return [], lines
    root, members = parsed[root_at][0], set(best)
    later = set().union(*(refs for index, (_, refs) in enumerate(parsed) if index not in members)) | keep
    outputs = [parsed[index][0] for index in best if parsed[index][0] in later]
    body = [lines[index] for index in best]
    setup = ["memo_in = float(0.0)", *(_renamed(line, root, "memo_in") for line in body)]
    setup += [f"memo_{name} = {_renamed(name, root, 'memo_in')}" for name in outputs]
    memo = [f"if {root} != memo_in or {root} == 0.0:", *("    " + line for line in body), f"    memo_in = {root}"]
    memo += [f"    memo_{name} = {name}" for name in outputs] + [f"{name} = memo_{name}" for name in outputs]
    after = [line for index, line in enumerate(lines) if index > root_at and index not in members]
    return setup, lines[:root_at + 1] + memo + after


def _scalar_root(name: str, line: str) -> bool:
    """Whether a statement surely yields a float (value ``v``/distance ``d`` names, no vector built)."""
    return name[0] in "vd" and "wp.vec" not in line and "wp.mat" not in line and "wp.quat" not in line


def _renamed(text: str, old: str, new: str) -> str:
    return re.sub(rf"\b{re.escape(old)}\b", new, text)


def program_outputs(program: Program, key: str) -> set[str]:
    """Names the epilogue reads: the design's sdf and the requested value's components and flag."""
    value = program.outputs[key]
    return set(_NAME.findall(" ".join([program.sdf, value.defined, *value.comps])))


def _pick_lines(n: int) -> list[str]:
    """Unrolled twin of ``pick_cumulative``: the first present material whose running sum exceeds
    ``u * total``, else the last present one (same float32 operation order, so identical labels)."""
    total = " + ".join(["0.0"] + [f"f{m}" for m in range(n)])
    lines = [f"total = {total}", "level = u * total", "pick = int(-1)", "done = False", "running = float(0.0)"]
    for m in range(n):
        lines += [f"running = running + f{m}", f"if f{m} > 0.0 and not done:", f"    pick = {m}",
                  "    if level < running:", "        done = True"]
    return lines


def _allocate_lines(n: int) -> list[str]:
    def block(lines: list[str], depth: int) -> str:
        return "\n".join(" " * depth + line for line in lines)

    accumulate = [f"acc_w{m} = acc_w{m} + wp.float64(f{m})" for m in range(n)]
    store = [f"fractions_out[k, j, i, {m}] = f{m}" for m in range(n)]
    realise = [f"if pick == {m}:\n{' ' * 12}acc_r{m} = acc_r{m} + 1" for m in range(n)]
    return ALLOCATE.format(undefined=UNDEFINED_LABEL, fractions_only=FRACTIONS_ONLY, stochastic=STOCHASTIC,
                           accumulate=block(accumulate, 4), store=block(store, 8), pick=block(_pick_lines(n), 8),
                           realise=block(realise, 8)).splitlines()


def _store_sums(n: int) -> str:
    lines = ["inside_count[k, ty, tx] = wp.int64(count_inside)"]
    lines += [f"wanted[k, ty, tx, {m}] = acc_w{m}" for m in range(n)]
    lines += [f"realised[k, ty, tx, {m}] = wp.int64(acc_r{m})" for m in range(n)]
    return "\n".join(lines) + "\n"


def _fractions_lines(program: Program, key: str, color: bool) -> tuple[list[str], int]:
    value = program.outputs[key]
    lines = [f"sdf = {program.sdf}", f"ok = {value.defined}"]
    if color:
        comps = value.comps
        lines.append(f"rgba = wp.vec4({comps[0]}, {comps[1]}, {comps[2]}, {comps[3]})")
        lines += [f"f{m} = lut_fraction(color_table, rgba, {m})" for m in range(6)]
        lines.append("if store_rgba == 1:")
        lines += [f"    rgba_out[k, j, i, {c}] = rgba[{c}]" for c in range(4)]
        return lines, 6
    lines += [f"f{m} = {comp}" for m, comp in enumerate(value.comps)]
    return lines, len(value.comps)


def _reload_sums(n: int) -> list[str]:
    """A strip's patch sums taken up where its previous column left them."""
    lines = ["count_inside = int(inside_count[k, ty, tx])"]
    lines += [f"acc_w{m} = wanted[k, ty, tx, {m}]" for m in range(n)]
    return lines + [f"acc_r{m} = int(realised[k, ty, tx, {m}])" for m in range(n)]


def _head(per_thread: list[str], per_column: list[str], strips: bool = False, n: int = 0) -> str:
    """The loop head with the hoisted statements in place (braces escaped for the later format)."""
    def block(lines: list[str], depth: int) -> str:
        return "\n".join(" " * depth + line.replace("{", "{{").replace("}", "}}") for line in lines)

    head = STRIP_HEAD.replace("{reload}", block(_reload_sums(n), 12)) if strips else LOOP_HEAD
    head = head.replace("{per_thread}", block(per_thread, 0)).replace("{per_column}", block(per_column, 4))
    for axis, expression in zip("xyz", centre_components(), strict=True):
        head = head.replace(f"<p{axis}>", expression)
    return head


def render_inkjet_module(program: Program, key: str, color: bool, strips: bool = False) -> str:
    """Module source with the ``inkjet_tiles`` kernel for attribute ``key`` (fractions or RGBA): launched over
    (layers, patch rows, patch columns), or with ``strips`` over (layers, patch columns) (the CPU's)."""
    fraction_lines, n = _fractions_lines(program, key, color)
    per_thread, per_column, per_voxel = hoist(program.lines)
    column_names = {line.split(" = ", 1)[0] for line in per_column}
    memo_init, per_voxel = memoise_chain(per_voxel, program_outputs(program, key), column_names)
    accumulators = [f"acc_w{m} = wp.float64(0.0)\nacc_r{m} = int(0)" for m in range(n)]
    head = _head(per_thread + memo_init, per_column, strips, n)
    if strips:
        indented = "\n".join(" " * 8 + line for text in accumulators for line in text.splitlines())
        target = TargetKernel("inkjet_tiles", SIGNATURE, head, (*fraction_lines, *_allocate_lines(n)),
                              accumulators=indented, depth=12, imports=IMPORTS, after_voxels=_store_sums(n))
    else:
        target = TargetKernel("inkjet_tiles", SIGNATURE, head, (*fraction_lines, *_allocate_lines(n)),
                              tail=_store_sums(n), accumulators="\n".join(accumulators), depth=8, imports=IMPORTS)
    return render_target_kernel(replace(program, lines=per_voxel), target)
