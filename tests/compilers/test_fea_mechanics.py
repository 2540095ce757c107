"""Element homogenisation for the FE target: bounds, exact density, the calibrated J750 mixture model evaluated
independently from its JSON file, and the errors for mixtures outside it."""

import json
from pathlib import Path

import numpy as np
import pytest

from wfab.errors import DesignError
from wfab.translation.calibration.mechanics import homogenise, load_mechanics

FORWARD = Path(__file__).resolve().parents[2] / "wfab/translation/calibration/data/j750_modulus_toughness_forward.json"
RNG = np.random.default_rng(7)


def forward_modulus(soft, rigid):
    surface = json.loads(FORWARD.read_text())["surfaces"][0]
    log10 = sum(c * soft**p * rigid**q for (p, q), c in zip(surface["exponents"], surface["coefficients"],
                                                             strict=True))
    return 10.0**log10


def test_voigt_hill_reuss_are_ordered_and_density_is_the_volume_average():
    soft = RNG.uniform(0, 1, 50)
    shares = np.stack([soft, 1 - soft], -1)
    rules = {rule: homogenise(shares, ["agilus30", "vero"], rule) for rule in ("voigt", "hill", "reuss")}
    assert np.all(rules["voigt"]["modulus"] >= rules["hill"]["modulus"])
    assert np.all(rules["hill"]["modulus"] >= rules["reuss"]["modulus"])
    table = load_mechanics().properties
    np.testing.assert_allclose(rules["voigt"]["density"], soft * table["agilus30"][2] + (1 - soft) * table["vero"][2])


def test_calibrated_rule_is_the_published_forward_model():
    soft = RNG.uniform(0, 0.8, 40)
    liquid = RNG.uniform(0, 0.3, 40) * (1 - soft)
    rigid = 1 - soft - liquid
    result = homogenise(np.stack([soft, liquid, rigid], -1), ["agilus30", "liquid", "vero"], "calibrated")
    np.testing.assert_allclose(result["modulus"], forward_modulus(soft, rigid), rtol=1e-9)
    pure = homogenise(np.eye(2), ["agilus30", "vero"], "calibrated")["modulus"]
    table = load_mechanics().properties
    np.testing.assert_allclose(pure, [table["agilus30"][0], table["vero"][0]], rtol=1e-3)


def test_excess_liquid_is_refused_or_scaled_back():
    share = np.array([[0.2, 0.5, 0.3]])  # agilus30, liquid, vero
    with pytest.raises(DesignError, match="30% liquid"):
        homogenise(share, ["agilus30", "liquid", "vero"], "calibrated")
    scaled = homogenise(share, ["agilus30", "liquid", "vero"], "calibrated", clamp_liquid=True)["modulus"]
    np.testing.assert_allclose(scaled, forward_modulus(0.2 * 0.7 / 0.5, 0.3 * 0.7 / 0.5), rtol=1e-9)


def test_unknown_materials_name_the_file_to_extend():
    with pytest.raises(DesignError, match="tango"):
        homogenise(np.array([[1.0]]), ["tango"], "voigt")
    with pytest.raises(DesignError, match="elastico"):
        homogenise(np.array([[0.5, 0.5]]), ["agilus30", "elastico"], "calibrated")
