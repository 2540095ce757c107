"""N-input lookup tables: multilinear interpolation in the kernel, the validity mask and a translation
model through a 3-D table, against the numpy reference and exact values."""

import numpy as np
import pytest

import wfab as wf
from wfab.analysis.reference import evaluate
from wfab.translation.calibration.tables import AxisSpec
from wfab.translation.table_nd import LookupNDModel, TableND, lookupnd

AXES = (AxisSpec("a", "", 0.0, 10.0, 6), AxisSpec("b", "", 1.0, 100.0, 5, "log10"), AxisSpec("c", "", -1.0, 1.0, 3))


def trilinear_table(valid=None):
    a, b, c = np.meshgrid(np.linspace(0, 10, 6), np.linspace(0, 2, 5), np.linspace(-1, 1, 3), indexing="ij")
    values = np.stack([1 + 2 * a - 3 * b + 0.5 * c, a * 0 + 7.0], axis=-1)  # linear in (a, log10 b, c)
    mask = np.ones(a.shape, bool) if valid is None else valid
    return TableND("test3d", AXES, values, mask, ("first", "second"))


def expected(a, b, c):
    return 1 + 2 * a - 3 * np.log10(b) + 0.5 * c


def test_kernel_matches_exact_values_and_reference(rng):
    table = trilinear_table()
    field = lookupnd(table, wf.X / 2 + 5, wf.exp((wf.Y / 10 + 1) * np.log(10)), wf.Z / 10)
    design = wf.box(19.9).with_attribute("probe", wf.vec3(field[0], field[1], 0.0), type="vec3")
    points = rng.uniform(-9.9, 9.9, (4000, 3))
    got = wf.sample(design, points, ["probe"], device="cpu")
    _, ref_values, ref_defined = evaluate(design, points, ["probe"])
    a, b, c = points[:, 0] / 2 + 5, 10 ** (points[:, 1] / 10 + 1), points[:, 2] / 10
    assert got.defined["probe"].all() and ref_defined["probe"].all()
    np.testing.assert_allclose(got.values["probe"][:, 0], expected(a, b, c), atol=2e-4)
    np.testing.assert_allclose(got.values["probe"][:, 1], 7.0, atol=1e-5)
    np.testing.assert_allclose(got.values["probe"], ref_values["probe"], atol=2e-4)
    np.testing.assert_allclose(table.evaluate(a, b, c)[0][:, 0], expected(a, b, c), atol=1e-9)


def test_invalid_nodes_and_off_table_are_undefined():
    mask = np.ones((6, 5, 3), bool)
    mask[5, 4, 2] = False  # the far corner node
    table = trilinear_table(mask)
    field = lookupnd(table, wf.X, wf.Y, wf.Z)
    design = wf.box(1000).with_attribute("probe", wf.vec3(field[0], field[1], 0.0), type="vec3")
    points = np.array([[9.5, 90.0, 0.9], [1.0, 2.0, 0.0], [11.0, 2.0, 0.0], [1.0, 0.5, 0.0]])
    got = wf.sample(design, points, ["probe"], device="cpu")
    assert list(got.defined["probe"]) == [False, True, False, False]
    assert list(evaluate(design, points, ["probe"])[2]["probe"]) == [False, True, False, False]


def test_model_through_the_resolver():
    materials = ("soft", "rigid")
    grid = np.meshgrid(*[np.linspace(0, 1, 3)] * 3, indexing="ij")
    rigid = np.clip((grid[0] + grid[1] + grid[2]) / 3, 0, 1)
    values = np.stack([1 - rigid, rigid], axis=-1)
    axes = tuple(AxisSpec(n, "", 0.0, 1.0, 3) for n in ("p", "q", "r"))
    table = TableND("mix3", axes, values, np.ones((3, 3, 3), bool), materials)
    for name in ("p", "q", "r"):
        wf.declare_attribute(name, "scalar")
    model = LookupNDModel("mix3_test", table, ("p:scalar", "q:scalar", "r:scalar"), "volume_fractions:fractions",
                          materials={"volume_fractions:fractions": materials}, tags=("test3d",))
    design = wf.box(2).with_attribute("p", 0.3).with_attribute("q", 0.6).with_attribute("r", 0.9)
    translated = wf.translate(design, model)
    result = wf.sample(translated, [(0, 0, 0)], ["volume_fractions"], device="cpu")
    order = result.materials["volume_fractions"]
    assert result.values["volume_fractions"][0, order.index("rigid")] == pytest.approx(0.6, abs=1e-5)
