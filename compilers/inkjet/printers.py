"""Inkjet printer profiles: slice grid, layer modes, colour limits and tray size (millimetres).

Built-in profiles (``j750``, ``j850``, ``j55``) are JSON files in ``data/printer_<name>.json``; a user
profile is a JSON file of the same shape passed by path to :func:`load_printer`::

    {"name": "J750", "dpi": [600, 300], "tray_mm": [490, 390, 200], "colour_limit": 6,
     "min_slices": 30, "default_mode": "high-mix",
     "layer_modes": {"high-mix": {"layer_mm": 0.027, "colour_limit": 6}, ...}}

The slice pixel pitch is derived from the dpi (25.4 / dpi mm), so 600 x 300 dpi gives
0.04233 x 0.08467 mm; the z pitch is the layer thickness of the chosen mode.

Voxel rule (:func:`validate_voxel`): a design voxel is printed as a whole block of printer cells,
``n`` pixels (or layers) per voxel along each axis. A voxel size is accepted when, on every axis,
``n = round(voxel / pitch) >= 1`` and the realized size ``n * pitch`` is within
:data:`VOXEL_TOLERANCE` (1 %) of the requested size. Finer than one printer cell cannot be printed,
and a size between two multiples would have to be resampled unevenly (some voxels one cell wider
than others), which the writers never do silently.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from wfab.errors import PlanError

MM_PER_INCH = 25.4
VOXEL_TOLERANCE = 0.01
_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class LayerMode:
    """One print mode: its layer thickness (mm) and how many colours a slice may hold."""

    name: str
    layer_mm: float
    colour_limit: int


@dataclass(frozen=True)
class PrinterProfile:
    """A voxel inkjet printer. All lengths in millimetres.

    Attributes:
        name: Display name, e.g. ``"J750"``.
        pitch_mm: Cell size (x, y, z); z is the default mode's layer thickness.
        dpi: Slice resolution (x, y) in dots per inch.
        colour_limit: Most material colours a slice may hold besides the background.
        tray_mm: Largest printable extent (x, y, z).
        modes: The layer modes, default mode first.
        min_slices: Fewest slices a job may have.
        default_material: The model material of a design that states no material intent at all
            (geometry only), as a slicer's default filament.
    """

    name: str
    pitch_mm: tuple[float, float, float]
    dpi: tuple[int, int]
    colour_limit: int
    tray_mm: tuple[float, float, float]
    modes: tuple[LayerMode, ...]
    min_slices: int = 30
    default_material: str = "VeroPureWhite"

    @property
    def layer_modes(self) -> dict[str, float]:
        """Layer thickness (mm) by mode name."""
        return {mode.name: mode.layer_mm for mode in self.modes}

    def mode(self, name: str | None = None) -> LayerMode:
        """The layer mode called ``name`` (case-insensitive); the default mode for ``None``."""
        if name is None:
            return self.modes[0]
        for mode in self.modes:
            if mode.name.lower() == name.lower():
                return mode
        known = ", ".join(mode.name for mode in self.modes)
        raise PlanError(f"unknown print mode {name!r}", f"printer {self.name}", f"use one of: {known}")

    def pitch_for(self, mode: str | None = None) -> tuple[float, float, float]:
        """Cell size (x, y, z) in mm for a layer mode."""
        return (self.pitch_mm[0], self.pitch_mm[1], self.mode(mode).layer_mm)


def builtin_printers() -> list[str]:
    """Names of the built-in printer profiles, e.g. ``["j55", "j750", "j850"]``."""
    data = resources.files("wfab.compilers.inkjet.data")
    names = [entry.name for entry in data.iterdir() if entry.name.startswith("printer_")]
    return sorted(name.removeprefix("printer_").removesuffix(".json") for name in names)


def load_printer(name_or_path: str | Path) -> PrinterProfile:
    """Load a built-in profile by name (``"j750"``, case-insensitive) or a user JSON file by path.

    Raises:
        PlanError: Unknown name, unreadable file or a malformed profile.
    """
    text, where = _profile_text(name_or_path)
    try:
        record = json.loads(text)
    except json.JSONDecodeError as error:
        raise PlanError(f"printer profile is not valid JSON: {error}", where, "fix the syntax") from error
    return profile_from_dict(record, where)


def _profile_text(name_or_path: str | Path) -> tuple[str, str]:
    candidate = Path(name_or_path)
    if isinstance(name_or_path, Path) or candidate.suffix.lower() == ".json" or len(candidate.parts) > 1:
        try:
            return candidate.read_text(encoding="utf-8"), str(candidate)
        except OSError as error:
            raise PlanError(f"cannot read printer profile: {error.strerror}", str(candidate),
                            "check the path") from error
    key = str(name_or_path).strip().lower()
    if key not in builtin_printers():
        raise PlanError(f"unknown printer {name_or_path!r}", "printer",
                        f"built-in printers are {', '.join(builtin_printers())}, or pass a JSON file path")
    data = resources.files("wfab.compilers.inkjet.data")
    return data.joinpath(f"printer_{key}.json").read_text(encoding="utf-8"), f"built-in printer {key}"


def profile_from_dict(record: dict, where: str = "printer profile") -> PrinterProfile:
    """Build a profile from its JSON record (see the module docstring for the shape)."""
    try:
        dpi = (int(record["dpi"][0]), int(record["dpi"][1]))
        modes = _modes_from_dict(record["layer_modes"], record.get("default_mode"))
        tray = tuple(float(value) for value in record["tray_mm"])
        profile = PrinterProfile(
            name=str(record["name"]),
            pitch_mm=(MM_PER_INCH / dpi[0], MM_PER_INCH / dpi[1], modes[0].layer_mm),
            dpi=dpi, colour_limit=int(record["colour_limit"]), tray_mm=tray, modes=modes,
            min_slices=int(record.get("min_slices", 30)),
            default_material=str(record.get("default_material", "VeroPureWhite")))
    except (KeyError, TypeError, ValueError, IndexError, ZeroDivisionError) as error:
        raise PlanError(f"malformed printer profile ({type(error).__name__}: {error})", where,
                        "a profile needs name, dpi [x, y], tray_mm [x, y, z], colour_limit and "
                        "layer_modes {mode: {layer_mm, colour_limit}}") from error
    _check_profile(profile, where)
    return profile


def _modes_from_dict(modes: dict, default: str | None) -> tuple[LayerMode, ...]:
    parsed = [LayerMode(str(name), float(spec["layer_mm"]), int(spec["colour_limit"]))
              for name, spec in modes.items()]
    if not parsed:
        raise ValueError("layer_modes is empty")
    default = default or parsed[0].name
    parsed.sort(key=lambda mode: mode.name != default)
    if parsed[0].name != default:
        raise KeyError(f"default_mode {default!r} is not among layer_modes")
    return tuple(parsed)


def _check_profile(profile: PrinterProfile, where: str) -> None:
    numbers = [*profile.dpi, *profile.tray_mm, profile.colour_limit, profile.min_slices]
    numbers += [mode.layer_mm for mode in profile.modes] + [mode.colour_limit for mode in profile.modes]
    if min(numbers) <= 0:
        raise PlanError("printer profile has a zero or negative size, dpi, layer or limit", where,
                        "every dpi, tray size, layer thickness and colour limit must be positive")


def validate_voxel(printer: PrinterProfile, voxel_mm: tuple[float, float, float],
                   mode: str | None = None) -> tuple[int, int, int]:
    """Check a design voxel size against the printer grid (rule in the module docstring).

    Args:
        printer: The target printer.
        voxel_mm: Voxel size (x, y, z) in mm.
        mode: Layer mode; the printer's default when ``None``.

    Returns:
        Printer cells per voxel along (x, y, z).

    Raises:
        PlanError: A voxel finer than one cell, or not within 1 % of a whole number of cells.
    """
    pitch = printer.pitch_for(mode)
    cells = []
    for axis, size, cell in zip(_AXES, voxel_mm, pitch, strict=True):
        if not math.isfinite(size):
            raise PlanError(f"voxel size {size} mm along {axis} is not a finite number", f"voxel_mm[{axis}]",
                            f"give a whole number of printer cells, e.g. {cell:.5f} mm")
        count = round(size / cell)
        if count < 1 or abs(count * cell - size) > VOXEL_TOLERANCE * size:
            raise PlanError(
                f"voxel size {size:g} mm along {axis} does not fit the {printer.name} grid "
                f"(cell {cell:.5f} mm, ratio {size / cell:.3f})",
                f"voxel_mm[{axis}]", _voxel_hint(axis, size, cell))
        cells.append(count)
    return tuple(cells)


def _voxel_hint(axis: str, size: float, cell: float) -> str:
    below = max(1, int(size / cell))
    sizes = sorted({below * cell, (below + 1) * cell})
    return f"use a whole number of cells along {axis}, e.g. " + " or ".join(f"{s:.5f} mm" for s in sizes)
