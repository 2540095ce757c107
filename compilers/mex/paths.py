"""Toolpaths of one layer: open or closed polylines in mm, each with a feature type."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Feature types, named as PrusaSlicer's ``;TYPE:`` comments so that G-code viewers colour them.
EXTERNAL_PERIMETER = "External perimeter"
PERIMETER = "Perimeter"
SOLID_INFILL = "Solid infill"
INTERNAL_INFILL = "Internal infill"
GAP_FILL = "Gap fill"
SKIRT = "Skirt/Brim"
SPEED_KEY = {EXTERNAL_PERIMETER: "external_perimeter", PERIMETER: "perimeter", SOLID_INFILL: "solid_infill",
             INTERNAL_INFILL: "infill", GAP_FILL: "perimeter", SKIRT: "skirt"}
INSIDE_TYPES = (EXTERNAL_PERIMETER, PERIMETER, SOLID_INFILL, INTERNAL_INFILL, GAP_FILL)


@dataclass
class ToolPath:
    """One extrusion: ``points`` (n, 2) mm in the design's frame; closed loops repeat their first point.

    Attributes:
        kind: Feature type (one of this module's constants).
        points: Vertices (mm).
        closed: Whether it is a loop (its start may be rotated to place the seam).
        order: Sort key within the layer (perimeters inside-out, then infill).
        tool: Tool index on multi-tool printers.
        width: Bead width (mm) when not the print's line width (gap fill).
    """

    kind: str
    points: np.ndarray
    closed: bool
    order: int = 0
    tool: int = 0
    width: float | None = None

    @property
    def start(self) -> np.ndarray:
        return self.points[0]

    @property
    def end(self) -> np.ndarray:
        return self.points[-1]

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())
