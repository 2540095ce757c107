"""Options of the slicer-project compilers (schedule, not design: they never live on nodes). Lengths in mm."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

SETTINGS = ("fill_density", "perimeters", "solid_layers", "temperature", "color")
"""What the regions carry: infill density (%), perimeter count, top/bottom solid layers, temperature + flow
(virtual extruders), or colour (one filament per region, halftoned)."""

DEFAULT_FIELDS = {"fill_density": "infill_density", "temperature": "temperature", "color": "color_rgba"}
BINNINGS = ("uniform", "adaptive")
COARSE_VOXEL_MM = 2.0
DEFAULT_VOXEL_MM = 0.5
COLOR_VOXEL_MM = 1.0
"""Colour halftone cell: about two extrusion widths of a 0.4 mm nozzle."""


@dataclass(frozen=True, kw_only=True)
class SlicerOptions:
    """Slicer-project compile options.

    Attributes:
        regions: Number of bins of the field (scalar settings); for colour the palette size is the filament count.
        setting: What the regions carry (see :data:`SETTINGS`); chosen from the design's attributes when None.
        field: The attribute whose bins drive a scalar setting (``name`` or ``name:scalar``); defaults to
            ``infill_density`` for fill_density and ``temperature`` for temperature; perimeters and
            solid_layers need one (its values are rounded to whole counts).
        binning: ``uniform`` (equal value steps between the body's minimum and maximum) or ``adaptive``
            (equal voxel counts: edges at the field's quantiles over the body).
        voxel: Region grid pitch in mm (one number for x, y, z, or three); 0.5 mm for fields, 1 mm for colour
            (the halftone cell) when None.
        coarse: A 2 mm region grid (fast previews and tests).
        device: Warp device (cpu, cuda, cuda:0); CUDA when available if None.
        profile: Slicer profile: a built-in name (``mk3s``) or a PrusaSlicer ``.ini`` file.
        filaments: Colour mode: filament sRGB colours as ``#rrggbb`` strings (the profile's when None).
        dither: Colour mode halftoning: stochastic, error-diffusion or blue-noise.
        seed: Seed of the stochastic halftoning.
        name: Object name shown in the slicer.
        wait_temperature: Temperature regions: each tool change waits for the next region's nozzle
            temperature (``M109 R``) instead of setting it and printing on (``M104``).
    """

    regions: int = dataclasses.field(default=4, metadata={"help": "number of regions (bins of the field)",
                                                          "flag": "--regions"})
    setting: str | None = dataclasses.field(default=None, metadata={
        "help": "what regions carry: fill_density, perimeters, solid_layers, temperature or color",
        "flag": "--setting"})
    field: str | None = dataclasses.field(default=None, metadata={"help": "attribute driving the setting",
                                                                  "flag": "--field"})
    binning: str = dataclasses.field(default="uniform", metadata={"help": "uniform or adaptive (histogram) bins",
                                                      "flag": "--binning"})
    voxel: tuple[float, float, float] | float | None = None
    coarse: bool = False
    device: str | None = None
    profile: str = dataclasses.field(default="mk3s", metadata={"help": "built-in profile name or PrusaSlicer .ini",
                                                   "flag": "--profile"})
    filaments: tuple[str, ...] | None = dataclasses.field(default=None, metadata={
        "help": "colour mode: filament colours #rrggbb,...", "flag": "--filaments"})
    dither: str = "error-diffusion"
    seed: int = 0
    name: str = "wfab part"
    wait_temperature: bool = dataclasses.field(default=False, metadata={
        "help": "tool changes wait for each region's temperature (M109 R)", "flag": "--wait-temperature"})
