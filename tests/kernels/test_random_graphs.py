"""Differential testing: random design graphs evaluate the same in generated Warp kernels (CPU) and in the
numpy reference (:mod:`wfab.analysis.reference`).

A kernel compile costs seconds, and numbers are kernel inputs, so the graphs come from a few random
*structures* (ops, resolvers, attribute kinds, translation models, sampled fields) each instantiated with many
random *parameter sets* (sizes, offsets, angles, blend radii, field constants, sampled data): every instance is
a different design (content key) sharing its structure's generated kernel (source hash), which is checked too.

``WFAB_RANDOM_GRAPHS`` sets how many graphs (default 1000, fixed seed ``WFAB_RANDOM_SEED``, default 2026).

Where the two disagree on definedness, or on a value by more than the tolerance, the point is excused only
if the reference itself changes there within 1e-4 mm (a boundary the float32 kernel may see on the other side).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pytest

import wfab as wf
from wfab.analysis.reference import evaluate
from wfab.translation import resolver

GRAPHS = int(os.environ.get("WFAB_RANDOM_GRAPHS", "1000"))
SEED = int(os.environ.get("WFAB_RANDOM_SEED", "2026"))
STRUCTURES = 12
POINTS = 64
RESOLVERS = ("priority", "min", "max", "mean", "sum")
EPS = 1e-4
NEIGHBOURS = np.vstack([np.eye(3), -np.eye(3)]) * EPS


@dataclass(frozen=True)
class Recipe:
    """A node of a structure: ``kind`` and structural choices; numbers are drawn at instantiation."""

    kind: str
    children: tuple = ()
    choice: str = ""


LEAVES = ("sphere", "box", "cylinder", "torus", "capsule", "ellipsoid", "volume")
UNARY = ("translate", "rotate", "scale", "offset", "shore", "fractions")
BINARY = ("union", "intersection", "difference", "smooth_union", "smooth_intersection")
FIELDS = ("constant", "linear", "wave", "where")


def random_recipe(rng: np.random.Generator, depth: int) -> Recipe:
    if depth == 0 or rng.random() < 0.25:
        return Recipe(str(rng.choice(LEAVES)))
    if rng.random() < 0.45:
        kind = str(rng.choice(UNARY))
        choice = str(rng.choice(FIELDS)) if kind in ("shore", "fractions") else ""
        return Recipe(kind, (random_recipe(rng, depth - 1),), choice)
    kind = str(rng.choice(BINARY))
    return Recipe(kind, (random_recipe(rng, depth - 1), random_recipe(rng, depth - 1)), str(rng.choice(RESOLVERS)))


def random_structure(rng: np.random.Generator) -> tuple[Recipe, bool]:
    """A recipe and whether its shore hardness is translated to fractions by the J750 model."""
    recipe = random_recipe(rng, int(rng.integers(2, 5)))
    if rng.random() < 0.3:
        return Recipe("shore", (recipe,), str(rng.choice(FIELDS))), True
    return recipe, False


def shore_field(choice: str, rng: np.random.Generator):
    a, b = rng.uniform(62, 88, 2)
    if choice == "constant":
        return float(a)
    if choice == "linear":
        return wf.linear(float(a), float(b), tuple(rng.uniform(-3, 0, 3)), tuple(rng.uniform(0.5, 3, 3)))
    if choice == "wave":
        return float(a) + float(rng.uniform(0.5, 3)) * wf.sin(wf.Y * float(rng.uniform(0.5, 2))) * wf.D
    return wf.where(wf.X > float(rng.uniform(-1, 1)), float(a), float(b))


def fractions_field(choice: str, rng: np.random.Generator):
    share = rng.uniform(0.05, 0.95)
    if choice in ("constant", "where"):
        return wf.fractions(vero=float(share), agilus30=float(1 - share))
    ramp = wf.clamp(float(share) + float(rng.uniform(0.05, 0.2)) * wf.X, 0.0, 1.0)
    return wf.fractions(vero=ramp, agilus30=1.0 - ramp)


def leaf(kind: str, rng: np.random.Generator):
    size = rng.uniform(0.6, 3.0, 3)
    if kind == "sphere":
        return wf.sphere(float(size[0]))
    if kind == "box":
        return wf.box(tuple(size * 1.5))
    if kind == "cylinder":
        return wf.cylinder(float(size[0]), float(size[1] * 2))
    if kind == "torus":
        return wf.torus(float(size[0] + 1.0), float(size[1] * 0.3))
    if kind == "capsule":
        return wf.capsule(float(size[0] * 0.6), length=float(size[1] * 2))
    if kind == "ellipsoid":
        return wf.ellipsoid(tuple(size))
    data = rng.uniform(62, 88, (3, 4, 5)).astype(np.float32)
    return wf.volume(data, attribute="shore_hardness", spacing=tuple(size * 0.6), origin=tuple(-size))


def instantiate(recipe: Recipe, rng: np.random.Generator):
    if recipe.kind in LEAVES:
        return leaf(recipe.kind, rng)
    parts = [instantiate(child, rng) for child in recipe.children]
    if recipe.kind in BINARY:
        return _binary(recipe, parts, rng)
    (part,) = parts
    if recipe.kind == "translate":
        return part.translate(tuple(rng.uniform(-2, 2, 3)))
    if recipe.kind == "rotate":
        return part.rotate(float(rng.uniform(-180, 180)), (1.0, 0.5, 0.25))
    if recipe.kind == "scale":
        return part.scale(float(rng.uniform(0.5, 1.8)))
    if recipe.kind == "offset":
        return part.offset(float(rng.uniform(0.05, 0.5)))
    if recipe.kind == "shore":
        return part.with_attribute("shore_hardness", shore_field(recipe.choice, rng))
    return part.with_attribute("volume_fractions", fractions_field(recipe.choice, rng))


def _binary(recipe: Recipe, parts: list, rng: np.random.Generator):
    resolvers = {"shore_hardness": recipe.choice, "volume_fractions": recipe.choice}
    k = float(rng.uniform(0.1, 1.0))
    if recipe.kind == "union":
        return wf.union(*parts, resolvers=resolvers)
    if recipe.kind == "intersection":
        return wf.intersection(*parts, resolvers=resolvers)
    if recipe.kind == "difference":
        return parts[0] - parts[1]
    if recipe.kind == "smooth_union":
        return wf.union(*parts, k=k, resolvers=resolvers)
    return wf.intersection(*parts, k=k, resolvers=resolvers)


def attribute_names(design) -> list[str]:
    from wfab.analysis.catalog import attribute_catalog

    present = attribute_catalog(design.node)
    return [name for name in ("shore_hardness", "volume_fractions") if any(k.startswith(name + ":") for k in present)]


def query_points(design, rng: np.random.Generator) -> np.ndarray:
    lo, hi = (np.asarray(v, float) for v in design.bounds())
    lo, hi = np.maximum(lo, -12.0) - 0.5, np.minimum(hi, 12.0) + 0.5
    return rng.uniform(lo, hi, (POINTS, 3))


def excused(design, names, points: np.ndarray, bad: np.ndarray, name: str, tolerance) -> np.ndarray:
    """Bad points where the reference itself changes (definedness or value) within EPS mm."""
    if not bad.any():
        return bad
    centre_sdf, centre_values, centre_defined = evaluate(design, points[bad], names)
    changes = np.zeros(int(bad.sum()), bool)
    for step in NEIGHBOURS:
        _, values, defined = evaluate(design, points[bad] + step, names)
        jump = np.abs(np.atleast_2d((values[name] - centre_values[name]).T).T).reshape(len(changes), -1).max(1)
        changes |= (defined[name] != centre_defined[name]) | (jump > tolerance(centre_values[name]))
    result = np.zeros_like(bad)
    result[np.flatnonzero(bad)[changes]] = True
    return result


def kernel_source_key(design, names: list[str]) -> str:
    """The generated module's source hash for this design (its Warp kernel's identity)."""
    from wfab.kernels.launch import compiled
    from wfab.kernels.module_cache import source_key
    from wfab.kernels.sampling import attribute_requests

    return source_key(compiled(design.node, attribute_requests(design, names)).source)


def compare(design, points: np.ndarray) -> str:
    """Check kernel against reference at ``points``; returns the kernel's source key."""
    names = attribute_names(design)
    got = wf.sample(design, points, names, device="cpu")
    sdf, values, defined = evaluate(design, points, names)
    scale = np.maximum(1.0, np.abs(sdf))
    assert np.all(np.abs(got.sdf - sdf) <= 3e-4 * scale), float(np.abs(got.sdf - sdf).max())
    for name in names:
        mismatch = got.defined[name] != defined[name]
        assert not (mismatch & ~excused(design, names, points, mismatch, name, lambda v: 1e9)).any(), name
        both = got.defined[name] & defined[name]
        want = np.atleast_2d(values[name].T).T.reshape(len(points), -1)
        have = np.atleast_2d(got.values[name].T).T.reshape(len(points), -1)

        def tolerance(v):
            return 2e-3 * np.maximum(1.0, np.abs(np.atleast_2d(v.T).T.reshape(len(v), -1)).max(1))

        off = both & (np.abs(have - want).max(1) > tolerance(values[name]))
        assert not (off & ~excused(design, names, points, off, name, tolerance)).any(), \
            f"{name}: max error {np.abs(have - want)[off].max()}"
    return kernel_source_key(design, names)


def realised(recipe: Recipe, translated: bool, rng: np.random.Generator):
    design = instantiate(recipe, rng)
    return resolver.resolve(design, {"volume_fractions"}, "j750") if translated else design


def structures(rng: np.random.Generator) -> list[tuple[Recipe, bool]]:
    """Random structures that build and resolve (a structure that cannot is drawn again)."""
    found = []
    while len(found) < STRUCTURES:
        recipe, translated = random_structure(rng)
        try:
            realised(recipe, translated, np.random.default_rng(0))
        except wf.WfabError:
            continue
        found.append((recipe, translated))
    return found


@pytest.mark.parametrize("index", range(STRUCTURES))
def test_random_graphs_match_reference(index):
    rng = np.random.default_rng(SEED)
    recipe, translated = structures(rng)[index]
    per_structure = -(-GRAPHS // STRUCTURES)
    instances = np.random.default_rng([SEED, index])
    keys, kernels = set(), set()
    for _ in range(per_structure):
        design = realised(recipe, translated, instances)
        keys.add(design.key)
        kernels.add(compare(design, query_points(design, instances)))
    assert len(keys) == per_structure  # every instance is a different design ...
    assert len(kernels) == 1  # ... sharing one generated kernel: numbers and sampled data never recompile
