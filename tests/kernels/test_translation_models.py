"""Every built-in translation model's generated Warp code (CPU) against its independent float64 reference."""

from __future__ import annotations

import numpy as np
import pytest

import wfab as wf
from wfab.analysis.reference import evaluate
from wfab.kernels.launch import compiled
from wfab.kernels.sampling import attribute_requests
from wfab.translation import library as models
from wfab.translation import resolver
from wfab.translation.builtin import j750_shore_model
from wfab.translation.calibration.tables import Table1D
from wfab.translation.kinds import Lookup1DModel
from wfab.translation.model import split_key, translate

RNG = np.random.default_rng(4)
SCALAR_RANGES = {"shore_hardness": (30.0, 100.0), "temperature": (195.0, 245.0), "density": (0.35, 1.2),
                 "radiodensity": (-1300.0, 3200.0), "modulus": (0.05, 3500.0), "toughness": (-0.2, 6.8)}


def _inputs(model, count: int = 400) -> dict[str, np.ndarray]:
    values = {}
    for key in model.inputs:
        name, type_ = split_key(key)
        if name == "modulus":
            values[key] = 10 ** RNG.uniform(-1.2, 3.6, count)
        elif type_ == "scalar":
            low, high = model.ranges.get(key, SCALAR_RANGES[name])
            margin = 0.1 * (high - low)
            values[key] = RNG.uniform(low - margin, high + margin, count)
        elif name == "color_lab":
            values[key] = np.stack([RNG.uniform(0, 100, count), RNG.uniform(-60, 60, count),
                                    RNG.uniform(-60, 60, count)], -1)
        else:
            values[key] = RNG.uniform(0.0, 1.0, (count, 4 if type_ == "rgba" else 3))
    return values


def _design_and_points(model, inputs):
    """A box whose input attributes are the coordinates, and the points carrying ``inputs``."""
    count = len(next(iter(inputs.values())))
    points = np.zeros((count, 3))
    body = wf.box(10000.0)
    axis = 0
    for key in model.inputs:
        name, type_ = split_key(key)
        if type_ == "scalar":
            points[:, axis] = inputs[key]
            body = body.with_attribute(name, [wf.X, wf.Y, wf.Z][axis])
            axis += 1
        else:
            points[:, :3] = inputs[key][:, :3]
            fields = [wf.X, wf.Y, wf.Z] + ([wf.constant(0.0)] if type_ == "rgba" else [])
            body = body.with_attribute(name, wf.vec4(*fields) if type_ == "rgba" else wf.vec3(*fields))
    points = points.astype(np.float32)
    exact = {}
    axis = 0
    for key in model.inputs:
        if split_key(key)[1] == "scalar":
            exact[key] = points[:, axis].astype(np.float64)
            axis += 1
        else:
            exact[key] = np.concatenate([points.astype(np.float64),
                                         np.zeros((count, 1))], -1) if split_key(key)[1] == "rgba" else points
    return body, points, exact


@pytest.mark.parametrize("name", [m.name for m in models.registered()])
def test_builtin_model_kernel_matches_reference(name):
    model = models.get(name)
    inputs = _inputs(model)
    body, points, exact = _design_and_points(model, inputs)
    design = translate(body, model)
    output_names = [split_key(k)[0] for k in model.outputs]
    result = wf.sample(design, points, output_names, device="cpu")
    expected, expected_defined = model.reference(exact)
    for key, out_name in zip(model.outputs, output_names, strict=True):
        got, defined = result.values[out_name], result.defined[out_name]
        agree = defined == expected_defined
        assert agree.mean() > 0.99, f"{name}: defined flags differ at {np.flatnonzero(~agree)[:5]}"
        both = defined & expected_defined
        assert both.sum() > 0.2 * len(points)
        want = np.asarray(expected[key])[both]
        scale = np.maximum(np.abs(want), 1.0)
        assert np.all(np.abs(got[both] - want) <= 2e-3 * scale), f"{name}: max err {np.abs(got[both] - want).max()}"


def _bar():
    shore = wf.linear(65, 85, (-38, 0, 0), (38, 0, 0))
    return wf.box((100, 30, 10)).with_attribute("shore_hardness", shore)


def test_shore_fit_reproduces_calibration_through_kernel():
    design = resolver.resolve(_bar(), {"volume_fractions"}, "j750")
    points = np.array([[-38, 0, 0], [0, 0, 0], [38, 0, 0]], np.float32)
    result = wf.sample(design, points, ["volume_fractions"], device="cpu")
    vero = result.values["volume_fractions"][:, result.materials["volume_fractions"].index("vero")]
    np.testing.assert_allclose(vero, [0.0933, 0.1551, 0.2392], atol=1e-3)
    assert result.defined["volume_fractions"].all()


def test_foaming_tpu_check_values_through_chain():
    design = resolver.resolve(_bar(), {"temperature", "flow_rate"}, "foaming-tpu")
    points = np.array([[-38, 0, 0], [0, 0, 0], [38, 0, 0]], np.float32)
    result = wf.sample(design, points, ["temperature", "flow_rate"], device="cpu")
    np.testing.assert_allclose(result.values["temperature"], [228.5, 218.1, 211.0], atol=0.05)
    np.testing.assert_allclose(result.values["flow_rate"], [0.747, 1.041, 1.351], atol=1.5e-3)


def test_modulus_toughness_check_values_within_table_resolution():
    model = models.get("j750_modulus_toughness")
    body = wf.box(10000.0).with_attribute("modulus", wf.X).with_attribute("toughness", wf.Y)
    result = wf.sample(translate(body, model), np.array([[10, 1, 0], [100, 2, 0]], np.float32),
                       ["volume_fractions"], device="cpu")
    order = [result.materials["volume_fractions"].index(m) for m in ("agilus30", "vero", "liquid")]
    np.testing.assert_allclose(result.values["volume_fractions"][:, order],
                               [[0.516, 0.294, 0.190], [0.273, 0.547, 0.179]], atol=0.01)


def test_dog_bone_composes_authored_tabs_with_translated_gauge():
    gauge = wf.box((60, 10, 4)).with_attribute("modulus", 10.0).with_attribute("toughness", 1.0)
    tabs = [wf.box((25, 20, 4)).translate((dx, 0, 0)).with_attribute("volume_fractions", wf.fractions(vero=1.0))
            for dx in (-40, 40)]
    design = resolver.resolve(wf.union(tabs[0], gauge, tabs[1]), {"volume_fractions"}, "j750")
    points = np.array([[-45, 0, 0], [0, 0, 0], [45, 0, 0], [0, 4, 1]], np.float32)
    result = wf.sample(design, points, ["volume_fractions"], device="cpu")
    assert result.materials["volume_fractions"] == ("agilus30", "liquid", "vero")
    np.testing.assert_allclose(result.values["volume_fractions"][[0, 2]], [[0, 0, 1], [0, 0, 1]], atol=1e-6)
    np.testing.assert_allclose(result.values["volume_fractions"][1], [0.516, 0.190, 0.294], atol=0.01)
    assert result.defined["volume_fractions"].all()
    _, ref_values, ref_defined = evaluate(design, points, ["volume_fractions"])
    np.testing.assert_allclose(result.values["volume_fractions"], ref_values["volume_fractions"], atol=1e-5)
    assert (ref_defined["volume_fractions"] == result.defined["volume_fractions"]).all()


def test_resolved_chain_matches_ir_reference_on_random_points():
    design = resolver.resolve(_bar(), {"temperature", "flow_rate"}, "foaming-tpu")
    points = RNG.uniform([-55, -17, -6], [55, 17, 6], (500, 3)).astype(np.float32)
    result = wf.sample(design, points, ["temperature", "flow_rate"], device="cpu")
    _, values, defined = evaluate(design, points, ["temperature", "flow_rate"])
    for name in ("temperature", "flow_rate"):
        assert (defined[name] == result.defined[name]).all()
        np.testing.assert_allclose(result.values[name][defined[name]], values[name][defined[name]], rtol=1e-5)


def test_step_table_and_user_model_kernel_against_reference():
    table = Table1D("steps", np.array([0.0, 1.0, 2.5, 4.0]), np.array([10.0, 20.0, 5.0, 7.0]), "mm", "%",
                    interpolation="step", x_name="shore_hardness", y_names=("infill_density",))
    step_model = Lookup1DModel("test_steps", table, "shore_hardness:scalar", ("infill_density:scalar",))
    body = wf.box(100.0).with_attribute("shore_hardness", wf.X)
    xs = np.array([-1.0, 0.0, 0.5, 1.0, 2.49, 2.5, 3.9, 4.0, 9.0], np.float32)
    points = np.stack([xs, 0 * xs, 0 * xs], -1)
    result = wf.sample(translate(body, step_model), points, ["infill_density"], device="cpu")
    np.testing.assert_allclose(result.values["infill_density"], [10, 10, 10, 20, 20, 5, 5, 7, 7])

    @models.model(inputs=["shore_hardness:scalar"], outputs=["infill_density:scalar"], tags=["test-printer"],
                  ranges={"shore_hardness:scalar": (0.0, 50.0)}, policy="undefined")
    def test_shore_to_infill(shore):
        return 20 + wf.sqrt(shore) * 3

    try:
        result = wf.sample(translate(body, test_shore_to_infill), points, ["infill_density"], device="cpu")
        inside = (xs >= 0) & (xs <= 50)
        assert (result.defined["infill_density"] == inside).all()
        np.testing.assert_allclose(result.values["infill_density"][inside], 20 + np.sqrt(xs[inside]) * 3, rtol=1e-6)
        values, defined = test_shore_to_infill.reference({"shore_hardness:scalar": xs.astype(float)})
        assert (defined == inside).all()
    finally:
        models.unregister("test_shore_to_infill")


def test_new_calibration_values_reuse_the_generated_kernel():
    fit = models.get("j750_shore").parameters
    base = j750_shore_model()
    import dataclasses

    from wfab.translation.calibration.shore_j750 import load_j750_shore_fit

    changed = dataclasses.replace(load_j750_shore_fit(), coefficients=tuple(c * 1.01 for c in fit["coefficients"]))
    other = j750_shore_model(changed)
    assert other.cache_id != base.cache_id
    first, second = translate(_bar(), base), translate(_bar(), other)
    assert first.node.key != second.node.key
    sources = [compiled(d.node, attribute_requests(d, ["volume_fractions"])).source for d in (first, second)]
    assert sources[0] == sources[1]
    table_model = models.get("j750_modulus_toughness")
    from wfab.translation.builtin import j750_modulus_toughness_model

    scaled = dataclasses.replace(table_model.table, values=np.clip(table_model.table.values * 0.9, 0, 1))
    gauge = wf.box(10.0).with_attribute("modulus", 10.0).with_attribute("toughness", 1.0)
    designs = [translate(gauge, m) for m in (table_model, j750_modulus_toughness_model(scaled))]
    sources = [compiled(d.node, attribute_requests(d, ["volume_fractions"])).source for d in designs]
    assert sources[0] == sources[1]
    values = [wf.sample(d, np.zeros((1, 3)), ["volume_fractions"], device="cpu").values["volume_fractions"]
              for d in designs]
    np.testing.assert_allclose(values[1], values[0], atol=1e-6)  # renormalised: scaling cancels
