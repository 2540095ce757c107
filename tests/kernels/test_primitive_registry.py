"""A primitive is one registration: a toy primitive added here works in sample, grid, bounds, reference and
compile, and a registration missing a part fails at once."""

import numpy as np
import pytest

import wfab as wf
from wfab.analysis.reference import evaluate as evaluate_reference
from wfab.design.geometry import root_node
from wfab.design.primitives import UNBOUNDED, Primitive, primitive, primitives
from wfab.errors import DesignError

# The toy: a regular octahedron of "radius" r (distance bound, exact on the faces' normals), one registration.
octahedron = wf.register_primitive(Primitive(
    "toy_octahedron", ("radius",),
    "(wp.abs({p}[0]) + wp.abs({p}[1]) + wp.abs({p}[2]) - {0}) * 0.57735027",
    lambda p, r: (np.abs(p).sum(axis=1) - r) * 0.57735027,
    lambda r: ((-r, -r, -r), (r, r, r))))


def test_toy_primitive_samples_like_its_reference(rng):
    part = octahedron(3.0).translate((1.0, -2.0, 0.5)).with_attribute("shore_hardness", 40.0 + 2.0 * wf.X)
    points = rng.uniform(-6, 6, size=(4000, 3))
    kernel = wf.sample(part, points, ["shore_hardness"], device="cpu")
    sdf, values, defined = evaluate_reference(part, points, ["shore_hardness"])
    np.testing.assert_allclose(kernel.sdf, sdf, atol=1e-5)
    np.testing.assert_array_equal(kernel.defined["shore_hardness"], defined["shore_hardness"])
    inside = defined["shore_hardness"]
    np.testing.assert_allclose(kernel.values["shore_hardness"][inside], values["shore_hardness"][inside], atol=1e-4)


def test_toy_primitive_has_bounds_and_fills_its_grid():
    part = octahedron(2.0)
    lo, hi = part.bounds()
    np.testing.assert_allclose(lo, -2.0) and np.testing.assert_allclose(hi, 2.0)
    grid = wf.Grid.covering(part, 0.25)
    assert grid.shape == (16, 16, 16)
    slabs = list(wf.sample_grid(part, grid, device="cpu", slab_layers=5))
    sdf = np.concatenate([s.sdf for s in slabs])
    x, y, z = np.meshgrid(grid.centres(0), grid.centres(1), grid.centres(2), indexing="ij")
    expected = (np.abs(x) + np.abs(y) + np.abs(z) - 2.0) * 0.57735027
    np.testing.assert_allclose(sdf, expected.transpose(2, 1, 0), atol=1e-5)
    assert (sdf <= 0).sum() > 0


def test_toy_primitive_compiles_and_round_trips(tmp_path):
    part = octahedron(2.0).with_attribute("volume_fractions", wf.fractions(vero=1.0))
    manifest = wf.compile(part, "inkjet", tmp_path / "out", coarse=True, device="cpu", gcvf=False)
    assert manifest.data["voxels"]["inside"] > 0
    from wfab.design_files import from_json, to_json

    assert from_json(to_json(part)).key == part.key


def test_a_registration_missing_a_part_fails():
    with pytest.raises(DesignError, match="bounds"):
        wf.register_primitive(Primitive("toy_nobounds", ("r",), "wp.length({p}) - {0}",
                                        lambda p, r: np.linalg.norm(p, axis=1) - r, None))
    with pytest.raises(DesignError, match="reference"):
        wf.register_primitive(Primitive("toy_noref", ("r",), "wp.length({p}) - {0}", None, UNBOUNDED))
    with pytest.raises(DesignError, match="registered already"):
        wf.register_primitive(Primitive("sphere", ("r",), "wp.length({p}) - {0}",
                                        lambda p, r: p[:, 0], UNBOUNDED))
    with pytest.raises(DesignError, match="parameter"):
        octahedron(1.0, 2.0)


def test_every_builtin_primitive_is_registered_with_all_parts():
    for op in ("sphere", "box", "rounded_box", "cylinder", "cone", "capsule", "torus", "ellipsoid", "plane",
               "gyroid", "schwarz_p", "diamond"):
        shape = primitive(op)
        assert "{p}" in shape.warp and callable(shape.reference)
        assert callable(shape.bounds) or shape.bounds == UNBOUNDED
    assert set(primitives()) >= {"sphere", "toy_octahedron"}
    assert root_node(wf.plane()).op == "plane" and wf.plane().bounds() is None
