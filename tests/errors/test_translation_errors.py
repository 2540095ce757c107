"""User mistakes around translation: no route, ambiguous routes, out-of-range requests, bad models."""

from __future__ import annotations

import numpy as np
import pytest

import wfab as wf
from wfab.errors import DesignError, OutOfRangeError, ResolutionError, UndefinedAttributeError
from wfab.translation import library as models
from wfab.translation import resolver
from wfab.translation.defined import check_defined
from wfab.translation.model import translate


def _bar(low=65, high=85):
    return wf.box((100, 30, 10)).with_attribute("shore_hardness", wf.linear(low, high, (-38, 0, 0), (38, 0, 0)))


def test_no_path_names_missing_available_and_routes():
    with pytest.raises(ResolutionError) as error:
        resolver.resolve(_bar(), {"color_rgba"})
    text = str(error.value)
    assert "no translation chain provides color_rgba" in text and "available: shore_hardness:scalar" in text
    assert "color_rgb --rgb_to_rgba@1--> color_rgba" in text and "region box#" in text


def test_no_path_for_a_workflow_names_models_it_excludes():
    with pytest.raises(ResolutionError, match=r"workflow 'foaming-tpu'.*j750_shore@1--> volume_fractions.*tags j750"):
        resolver.resolve(_bar(), {"volume_fractions"}, "foaming-tpu")


def test_ambiguous_path_names_both_chains():
    with pytest.raises(ResolutionError) as error:
        resolver.resolve(_bar(), {"temperature", "flow_rate"})
    text = str(error.value)
    assert "ambiguous" in text and "lwpla_temperature_flow@1" in text and "tpu_temperature_flow@1" in text
    assert "--workflow" in text


def test_region_without_inputs_is_named():
    design = wf.union(_bar(), wf.sphere(4).translate((0, 0, 20)))
    with pytest.raises(ResolutionError, match=r"available: no attributes \[region sphere#"):
        resolver.resolve(design, {"volume_fractions"})


def test_shore_outside_calibration_raises_with_value_range_model_point():
    design = resolver.resolve(_bar(30, 85), {"volume_fractions"}, "j750")
    points = np.array([[0, 0, 0], [-45, 0, 0]], np.float32)
    result = wf.sample(design, points, ["volume_fractions"], device="cpu")
    assert result.defined["volume_fractions"].tolist() == [True, False]
    with pytest.raises(OutOfRangeError, match=r"shore_hardness 30 Shore A is outside the calibrated range "
                                              r"40.8-91.*j750_shore@1.*\(-45, 0, 0\) mm"):
        check_defined(design, "volume_fractions", result.defined["volume_fractions"], points, "inkjet")


def test_unreachable_modulus_toughness_names_nearest_reachable():
    gauge = wf.box(10.0).with_attribute("modulus", 3000.0).with_attribute("toughness", 6.0)
    design = resolver.resolve(gauge, {"volume_fractions"}, "j750")
    points = np.array([[1, 2, 3]], np.float32)
    result = wf.sample(design, points, ["volume_fractions"], device="cpu")
    with pytest.raises(OutOfRangeError, match=r"not reachable.*\(1, 2, 3\) mm.*nearest reachable: modulus"):
        check_defined(design, "volume_fractions", result.defined["volume_fractions"], points)


def test_undefined_for_other_reasons_stays_undefined_attribute_error():
    design = translate(_bar(30, 85), models.get("j750_shore"), policy="undefined")
    points = np.array([[-45, 0, 0]], np.float32)
    result = wf.sample(design, points, ["volume_fractions"], device="cpu")
    with pytest.raises(UndefinedAttributeError, match="volume_fractions"):
        check_defined(design, "volume_fractions", result.defined["volume_fractions"], points)


def test_clamp_policy_fills_outside_range():
    design = translate(_bar(30, 85), models.get("j750_shore"), policy="clamp")
    result = wf.sample(design, np.array([[-45, 0, 0]], np.float32), ["volume_fractions"], device="cpu")
    assert result.defined["volume_fractions"].all()
    np.testing.assert_allclose(result.values["volume_fractions"][0], [1.0, 0.0], atol=1e-6)


def test_bad_policy_and_duplicate_model_names():
    with pytest.raises(DesignError, match="unknown out-of-range policy 'nearest'"):
        translate(_bar(), models.get("j750_shore"), policy="nearest")
    with pytest.raises(DesignError, match="already registered"):
        models.register(models.get("j750_shore").__class__("j750_shore", ["shore_hardness:scalar"],
                                                           ["volume_fractions:fractions"], lambda s: s))
    with pytest.raises(DesignError, match="needs a type"):
        models.ExpressionModel("untyped", ["shore_hardness"], ["temperature:scalar"], lambda s: s)
