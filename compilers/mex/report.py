"""The process report: requested vs modelled nozzle temperature, flow deviation, lengths, filament, time.

Temperature figures are over extrusion moves, weighted by their length (mm): mean, 95th percentile and
maximum of ``|modelled - requested|`` at each move's middle, and the mm of path outside ±2 °C.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

OUTSIDE_BAND = 2.0  # °C


def weighted_percentile(values: np.ndarray, weights: np.ndarray, q: float) -> float:
    """The ``q`` (0..100) percentile of ``values`` weighted by ``weights``."""
    if len(values) == 0:
        return 0.0
    order = np.argsort(values)
    cumulative = np.cumsum(weights[order])
    target = q / 100.0 * cumulative[-1]
    return float(values[order][min(np.searchsorted(cumulative, target), len(values) - 1)])


@dataclass
class ProcessReport:
    """Accumulates per-layer figures while G-code is written."""

    deviation: list[np.ndarray] = field(default_factory=list)
    weight: list[np.ndarray] = field(default_factory=list)
    requested_range: list[float] = field(default_factory=lambda: [np.inf, -np.inf])
    length_by_type: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    flow_deviation: float = 0.0
    filament_mm: float = 0.0
    travel_mm: float = 0.0
    time_s: float = 0.0
    layers: int = 0
    thin_layers: list[float] = field(default_factory=list)
    overhang_mm2: float = 0.0
    overhang_layers: int = 0
    slowed_layers: int = 0
    temperature_commands: int = 0

    def add_temperatures(self, requested: np.ndarray, modelled: np.ndarray, length: np.ndarray) -> None:
        if len(requested):
            self.deviation.append(np.abs(modelled - requested))
            self.weight.append(length)
            self.requested_range = [min(self.requested_range[0], float(requested.min())),
                                    max(self.requested_range[1], float(requested.max()))]

    def temperature_figures(self) -> dict[str, float]:
        if not self.deviation:
            return {"mean_c": 0.0, "p95_c": 0.0, "max_c": 0.0, "mm_outside_2c": 0.0}
        dev, w = np.concatenate(self.deviation), np.concatenate(self.weight)
        return {"mean_c": float(np.average(dev, weights=np.maximum(w, 1e-12))),
                "p95_c": weighted_percentile(dev, w, 95.0), "max_c": float(dev.max()),
                "mm_outside_2c": float(w[dev > OUTSIDE_BAND].sum())}

    def to_dict(self, filament_area_mm2: float, filament_density: float | None = None) -> dict:
        figures = self.temperature_figures()
        low, high = self.requested_range
        return {
            "layers": self.layers,
            "length_mm": {k: round(v, 3) for k, v in sorted(self.length_by_type.items())},
            "extrusion_mm": round(sum(self.length_by_type.values()), 3),
            "travel_mm": round(self.travel_mm, 3),
            "filament_mm": round(self.filament_mm, 3),
            "filament_cm3": round(self.filament_mm * filament_area_mm2 / 1000.0, 4),
            "estimated_time_s": round(self.time_s, 1),
            "temperature_requested_c": [low, high] if np.isfinite(low) else None,
            "temperature_deviation": figures,
            "temperature_commands": self.temperature_commands,
            "flow_deviation_max": self.flow_deviation,
            "thin_layers_z_mm": self.thin_layers,
            "overhang": {"area_mm2": round(self.overhang_mm2, 2), "layers": self.overhang_layers},
            "slowed_layers": self.slowed_layers,
        }


def summary(report: dict, target: str) -> str:
    """A few lines for the command line."""
    t = report["temperature_deviation"]
    minutes = report["estimated_time_s"] / 60.0
    lines = [f"{target}: {report['layers']} layers, {report['extrusion_mm'] / 1000:.2f} m of extrusion, "
             f"{report['filament_mm'] / 1000:.2f} m of filament, about {minutes:.1f} min",
             f"nozzle temperature vs request: mean {t['mean_c']:.2f} degC, p95 {t['p95_c']:.2f}, max {t['max_c']:.2f}, "
             f"{t['mm_outside_2c']:.1f} mm of path outside +-2 degC; flow deviation max "
             f"{report['flow_deviation_max']:.4f}"]
    if report["overhang"]["area_mm2"] > 0:
        lines.append(f"overhangs beyond the profile's limit: {report['overhang']['area_mm2']:.1f} mm2 on "
                     f"{report['overhang']['layers']} layer(s) (supports are not generated)")
    if report["thin_layers_z_mm"]:
        lines.append(f"{len(report['thin_layers_z_mm'])} layer(s) thinner than one line were skipped")
    return "\n".join(lines)
