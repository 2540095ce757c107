"""Built-in mechanical translation models: Shore A hardness -> Young's modulus (Gent 1958).

``shore_a_modulus_gent``: ``E = 0.0981 (56 + 7.62336 S) / (0.137505 (254 - 2.54 S))`` MPa, A. N. Gent, "On the
relation between indentation hardness and Young's modulus", Trans. Inst. Rubber Ind. 34 (1958) 46-57, the
relation ASTM D2240 users quote for rubbers; calibrated range Shore A 10-90 (it diverges at 100). Tagged
``any`` and ``mechanics``: every workflow may use it where a compiler needs a modulus (the FE target).
The element-level mixture models (rule of mixtures, Voigt-Reuss, the J750 calibrated forward model) live in
:mod:`wfab.translation.calibration.mechanics`.
"""

from __future__ import annotations

import numpy as np

from wfab.design import attributes
from wfab.translation.keys import MODULUS, SHORE
from wfab.translation.kinds import ExpressionModel
from wfab.translation.model import TranslationModel

attributes.declare_attribute("poisson_ratio", "scalar", "1", (-1.0, 0.5), "Poisson's ratio (isotropic)")

GENT_RANGE = (10.0, 90.0)
GENT = {"a": 0.0981, "b": 56.0, "c": 7.62336, "d": 0.137505, "e": 254.0, "f": 2.54,
        "source": "A. N. Gent, Trans. Inst. Rubber Ind. 34 (1958) 46-57 (Shore A -> E, MPa)"}


def gent_modulus(shore):
    """Gent's relation, Shore A -> E in MPa (numpy or field arithmetic)."""
    return GENT["a"] * (GENT["b"] + GENT["c"] * shore) / (GENT["d"] * (GENT["e"] - GENT["f"] * shore))


def shore_modulus_gent_model(policy: str = "error") -> ExpressionModel:
    """Shore A -> Young's modulus (MPa) by Gent's relation, range Shore A 10-90 enforced."""
    low, high = GENT_RANGE

    def reference(inputs):
        shore = np.asarray(inputs[SHORE], np.float64)
        defined = np.isfinite(shore)
        if policy == "error":
            defined &= (shore >= low) & (shore <= high)
        elif policy == "clamp":
            shore = np.clip(shore, low, high)
        return {MODULUS: gent_modulus(shore)}, defined

    return ExpressionModel("shore_a_modulus_gent", (SHORE,), (MODULUS,), gent_modulus, reference, version=1,
                           parameters=GENT, tags=("any", "mechanics"), ranges={SHORE: GENT_RANGE}, policy=policy,
                           units={SHORE: "Shore A", MODULUS: "MPa"},
                           description="Shore A -> Young's modulus (Gent 1958)")


def mechanics_models() -> list[TranslationModel]:
    """The built-in mechanical models."""
    return [shore_modulus_gent_model()]
