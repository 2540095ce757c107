"""Attribute composition on the Warp CPU device: the paper's two overlapping bars (Fig. 3), parent
override, transforms of attributes and availability (the dog-bone of Fig. 4)."""

import numpy as np
import pytest

import wfab as wf
from wfab.analysis.reference import evaluate

LEFT_ONLY, OVERLAP, RIGHT_ONLY, OUTSIDE = (-15, 0, 0), (0, 0, 0), (15, 0, 0), (0, 20, 0)
POINTS = np.array([LEFT_ONLY, OVERLAP, RIGHT_ONLY, OUTSIDE], float)


def bars(attribute, left_value, right_value, **union_kwargs):
    left = wf.box((30, 10, 10)).translate((-7.5, 0, 0)).with_attribute(attribute, left_value)
    right = wf.box((30, 10, 10)).translate((7.5, 0, 0)).with_attribute(attribute, right_value)
    return wf.union(left, right, **union_kwargs)


def at(design, attribute):
    result = wf.sample(design, POINTS, [attribute], device="cpu")
    _, ref_values, ref_defined = evaluate(design, POINTS, [attribute])
    np.testing.assert_array_equal(result.defined[attribute], ref_defined[attribute])
    np.testing.assert_allclose(result.values[attribute][ref_defined[attribute]],
                               ref_values[attribute][ref_defined[attribute]], atol=1e-5)
    assert list(result.defined[attribute]) == [True, True, True, False]
    return result.values[attribute]


@pytest.mark.parametrize(("resolver", "expected"), [
    (None, 60.0), ("priority", 60.0), ("min", 60.0), ("max", 80.0), ("mean", 70.0), ("sum", 140.0)])
def test_scalar_resolvers(resolver, expected):
    kwargs = {"resolvers": {"shore_hardness": resolver}} if resolver else {}
    values = at(bars("shore_hardness", 60.0, 80.0, **kwargs), "shore_hardness")
    assert values[0] == pytest.approx(60.0) and values[2] == pytest.approx(80.0)
    assert values[1] == pytest.approx(expected)


def test_custom_resolver_is_compiled_into_the_kernel():
    design = bars("shore_hardness", 60.0, 80.0, resolvers={"shore_hardness": lambda a, b: wf.sqrt(a * b)})
    assert at(design, "shore_hardness")[1] == pytest.approx(np.sqrt(60 * 80), rel=1e-6)


@pytest.mark.parametrize(("resolver", "expected"), [
    ("priority", (1, 0, 0, 1)), ("max", (1, 0, 1, 1)), ("mean", (0.5, 0, 0.5, 1)), ("sum", (1, 0, 1, 2)),
    (lambda a, b: a * 0.25 + b * 0.75, (0.25, 0, 0.75, 1))])
def test_rgba_resolvers(resolver, expected):
    design = bars("color_rgba", wf.vec4(1, 0, 0, 1), wf.vec4(0, 0, 1, 1), resolvers={"color_rgba": resolver})
    np.testing.assert_allclose(at(design, "color_rgba")[1], expected, atol=1e-6)


@pytest.mark.parametrize(("resolver", "expected"), [
    ("priority", (0.0, 1.0)), ("max", (0.4 / 1.4, 1.0 / 1.4)), ("mean", (0.2, 0.8)), ("sum", (0.2, 0.8)),
    (lambda a, b: wf.max(a, b) * wf.max(a, b), (0.16 / 1.16, 1.0 / 1.16))])
def test_fraction_resolvers_renormalise(resolver, expected):
    design = bars("volume_fractions", wf.fractions(vero=1.0), wf.fractions(agilus30=0.4, vero=0.6),
                  resolvers={"volume_fractions": resolver})
    values = at(design, "volume_fractions")  # columns are sorted material names: agilus30, vero
    np.testing.assert_allclose(values[1], expected, atol=1e-6)
    np.testing.assert_allclose(values[:3].sum(axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(values[0], (0, 1), atol=1e-7)


def test_same_name_different_type_do_not_conflict():
    left = wf.box(10).with_attribute("stiffness", 5.0, type="scalar")
    right = wf.box(10).with_attribute("stiffness", wf.vec3(1, 2, 3), type="vec3")
    result = wf.sample(left | right, [(0, 0, 0)], ["stiffness:scalar", "stiffness:vec3"], device="cpu")
    assert result.values["stiffness"].shape == (1, 3)  # the later request of the same name wins the name slot
    scalar = wf.sample(left | right, [(0, 0, 0)], ["stiffness:scalar"], device="cpu")
    assert scalar.values["stiffness"][0] == pytest.approx(5.0)


def test_parent_override_wins_over_children():
    design = bars("shore_hardness", 60.0, 80.0, resolvers={"shore_hardness": "max"})
    design = design.with_attribute("shore_hardness", 50.0 + wf.X)
    values = wf.sample(design, POINTS, ["shore_hardness"], device="cpu").values["shore_hardness"]
    np.testing.assert_allclose(values[:3], [35.0, 50.0, 65.0], atol=1e-5)


def test_attributes_follow_the_inverse_transform():
    part = wf.box((20, 4, 4)).with_attribute("shore_hardness", wf.linear(60, 80, (-10, 0, 0), (10, 0, 0)))
    turned = part.rotate(90, (0, 0, 1)).translate((0, 0, 5)).scale(2.0)
    # local x = +10 (value 80) sits at world (0, 20, 10) after rotate, translate and scale
    values = wf.sample(turned, [(0, 19.9, 10), (0, -19.9, 10)], ["shore_hardness"], device="cpu")
    np.testing.assert_allclose(values.values["shore_hardness"], [79.95, 60.05], atol=1e-3)


def test_distance_field_uses_the_carrying_node():
    shell_graded = wf.sphere(10).with_attribute("shore_hardness", wf.boundary(90.0, 40.0, depth=5.0))
    values = wf.sample(shell_graded, [(9.9, 0, 0), (7.5, 0, 0), (0, 0, 0)], ["shore_hardness"], device="cpu")
    np.testing.assert_allclose(values.values["shore_hardness"], [89.0, 65.0, 40.0], atol=1e-3)


def test_smooth_union_blend_region_keeps_attributes():
    a = wf.sphere(2.0).with_attribute("shore_hardness", 60.0)
    b = wf.sphere(2.0).translate((4.2, 0, 0)).with_attribute("shore_hardness", 80.0)
    gap = (2.1, 0, 0)  # outside both spheres, inside the smooth blend
    sharp = wf.sample(a | b, [gap], ["shore_hardness"], device="cpu")
    smooth = wf.sample(wf.union(a, b, k=2.0, resolvers={"shore_hardness": "mean"}), [gap], ["shore_hardness"],
                       device="cpu")
    assert sharp.sdf[0] > 0 and smooth.sdf[0] < 0
    assert smooth.defined["shore_hardness"][0] and smooth.values["shore_hardness"][0] == pytest.approx(70.0)


def test_intersection_and_difference_gate_by_the_result_domain():
    a = wf.box(10).with_attribute("shore_hardness", 60.0)
    hole = wf.sphere(3.0).with_attribute("shore_hardness", 99.0)
    cut = wf.sample(a - hole, [(0, 0, 0), (4, 4, 4)], ["shore_hardness"], device="cpu")
    assert list(cut.defined["shore_hardness"]) == [False, True]
    assert cut.values["shore_hardness"][1] == pytest.approx(60.0)
    both = wf.sample(a & hole, [(0, 0, 0), (4, 4, 4)], ["shore_hardness"], device="cpu")
    assert list(both.defined["shore_hardness"]) == [True, False]
    assert both.values["shore_hardness"][0] == pytest.approx(60.0)  # priority: first child


def dog_bone():
    tabs = wf.union(wf.box((25, 20, 4)).translate((-37.5, 0, 0)), wf.box((25, 20, 4)).translate((37.5, 0, 0)))
    tabs = tabs.with_attribute("volume_fractions", wf.fractions(vero=1.0)).named("tabs")
    gauge = wf.box((50, 10, 4)).with_attribute("modulus", 50.0).with_attribute("toughness", 2.0).named("gauge")
    return tabs | gauge


def test_dog_bone_availability():
    design = dog_bone()
    pts = [(-40, 0, 0), (0, 0, 0), (40, 0, 0)]
    result = wf.sample(design, pts, ["volume_fractions", "modulus", "toughness"], device="cpu")
    assert list(result.defined["volume_fractions"]) == [True, False, True]
    assert list(result.defined["modulus"]) == [False, True, False]
    assert result.values["modulus"][1] == pytest.approx(50.0)


def test_value_edits_do_not_recompile():
    from wfab.kernels.launch import compiled
    from wfab.kernels.sampling import attribute_requests

    a = wf.sphere(3.0).with_attribute("shore_hardness", 60.0 + wf.X)
    b = wf.sphere(4.5).with_attribute("shore_hardness", 70.0 + wf.X)
    ka = compiled(a.node, attribute_requests(a, ["shore_hardness"]))
    kb = compiled(b.node, attribute_requests(b, ["shore_hardness"]))
    assert a.key != b.key and a.node.structure_key == b.node.structure_key
    assert ka.module is kb.module
    assert wf.sample(b, [(4, 0, 0)], ["shore_hardness"], device="cpu").values["shore_hardness"][0] == 74.0
