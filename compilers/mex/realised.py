"""What the nozzle actually delivers: flow at the modelled temperature and the intent it realises.

A resolved design carries its translation chain as ``translate_attrs`` nodes. When the design's
``flow_rate`` comes from ``temperature`` through a registered model (foaming filaments: the flow that
compensates the foaming expansion at that temperature), the bead must be sized for the temperature the
nozzle is modelled to have, not the one requested: :func:`flow_of_temperature` finds that model and
tabulates its numpy reference every 0.05 °C (linear in between; the calibration tables are piecewise
linear on whole degrees, so this is exact for them). :func:`intent_of_temperature` inverts the model that
made ``temperature`` from a scalar intent (Shore hardness, density), so the report can say which hardness
the modelled nozzle prints against the one asked for.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wfab.design.geometry import root_node
from wfab.translation import library as models

TEMPERATURE, FLOW = "temperature:scalar", "flow_rate:scalar"
TABLE_RANGE, TABLE_STEP = (100.0, 350.0), 0.05  # °C: flow(T) is tabulated once from the model's reference


def _translations(design) -> list:
    """The registered models of every ``translate_attrs`` node in the design (each once)."""
    found, seen, stack = [], set(), [root_node(design)]
    while stack:
        node = stack.pop()
        if node.key in seen:
            continue
        seen.add(node.key)
        if node.op == "translate_attrs":
            model = models.find(str(node.static[0]).split("@")[0])
            if model is not None and model.cache_id == node.static[0] and model not in found:
                found.append(model)
        stack.extend(node.children)
    return found


def flow_of_temperature(design) -> Callable[[np.ndarray], np.ndarray] | None:
    """``flow(T)`` when the design's flow comes from temperature through a model; else None."""
    for model in _translations(design):
        if model.inputs == (TEMPERATURE,) and FLOW in model.outputs:
            grid = np.arange(TABLE_RANGE[0], TABLE_RANGE[1] + TABLE_STEP / 2, TABLE_STEP)
            out, defined = model.reference({TEMPERATURE: grid})
            values = np.asarray(out[FLOW], np.float64).reshape(-1)
            if not defined.any():
                return None
            values = np.interp(grid, grid[defined], values[defined])

            def flow(temperature: np.ndarray, grid=grid, values=values) -> np.ndarray:
                return np.interp(temperature, grid, values)
            return flow
    return None


@dataclass(frozen=True)
class IntentScale:
    """A scalar intent (``name``, e.g. shore_hardness) as a monotone function of nozzle temperature."""

    name: str
    temperature: np.ndarray
    intent: np.ndarray

    def __call__(self, temperature: np.ndarray) -> np.ndarray:
        return np.interp(temperature, self.temperature, self.intent)


def intent_of_temperature(design, samples: int = 513) -> IntentScale | None:
    """The inverse of the model ``intent -> temperature`` over its calibrated range, when monotone."""
    for model in _translations(design):
        if TEMPERATURE in model.outputs and len(model.inputs) == 1 and model.inputs[0].endswith(":scalar"):
            key = model.inputs[0]
            if key not in model.ranges:
                continue
            x = np.linspace(*model.ranges[key], samples)
            out, defined = model.reference({key: x})
            t = np.asarray(out[TEMPERATURE], np.float64)[defined]
            x = x[defined]
            order = np.argsort(t)
            if len(t) < 2 or np.any(np.diff(t[order]) <= 0):
                keep = np.concatenate([[True], np.diff(t[order]) > 0])
                order = order[keep]
            if len(order) >= 2:
                return IntentScale(key.split(":")[0], t[order], x[order])
    return None


def design_workflows(design) -> list[str]:
    """Workflow tags of the translation models in a resolved design (e.g. ``foaming-tpu``), in order."""
    tags = []
    for model in _translations(design):
        tags += [t for t in model.tags if t != "any" and t not in tags]
    return tags
