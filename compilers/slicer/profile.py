"""Slicer profiles: PrusaSlicer ``key = value`` configurations, with per-extruder keys expanded per region.

A profile is a built-in name (``data/profile_<name>.ini``) or a PrusaSlicer ``.ini`` export. Per-extruder
keys (printer extruder and filament settings) hold one value per extruder: numbers separated by ``,``,
strings by ``;``. :meth:`Profile.with_extruders` repeats the profile's values for ``n`` (virtual) extruders
and applies per-extruder overrides.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from wfab.errors import PlanError

NUMBER_VECTOR_KEYS = frozenset({
    "nozzle_diameter", "min_layer_height", "max_layer_height", "retract_length", "retract_lift",
    "retract_lift_above", "retract_lift_below", "retract_speed", "deretract_speed", "retract_restart_extra",
    "retract_before_travel", "retract_layer_change", "wipe", "retract_before_wipe", "retract_length_toolchange",
    "retract_restart_extra_toolchange", "filament_diameter", "filament_soluble", "filament_max_volumetric_speed",
    "extrusion_multiplier", "filament_density", "filament_cost", "filament_spool_weight", "temperature",
    "first_layer_temperature", "bed_temperature", "first_layer_bed_temperature", "fan_always_on", "cooling",
    "min_fan_speed", "max_fan_speed", "bridge_fan_speed", "disable_fan_first_layers", "full_fan_speed_layer",
    "fan_below_layer_time", "slowdown_below_layer_time", "min_print_speed",
})
POINT_VECTOR_KEYS = frozenset({"extruder_offset"})
STRING_VECTOR_KEYS = frozenset({"filament_colour", "extruder_colour", "filament_type", "filament_notes",
                                "start_filament_gcode", "end_filament_gcode", "filament_settings_id"})


@dataclass(frozen=True)
class Profile:
    """A slicer configuration: ordered ``key -> value`` text, as PrusaSlicer writes it."""

    name: str
    values: dict[str, str] = field(default_factory=dict)

    def get(self, key: str, default: str = "") -> str:
        return self.values.get(key, default)

    def per_extruder(self, key: str) -> list[str]:
        """The profile's per-extruder values of ``key`` (one or more)."""
        text = self.values.get(key, "")
        separator = ";" if key in STRING_VECTOR_KEYS else ","
        return [part.strip() for part in text.split(separator)] if text else [""]

    def with_extruders(self, count: int, overrides: dict[str, list[str]] | None = None,
                       settings: dict[str, str] | None = None) -> Profile:
        """A copy with every per-extruder key holding ``count`` values, ``overrides`` per extruder, and
        ``settings`` replacing single values."""
        overrides = overrides or {}
        values = dict(self.values)
        vector_keys = NUMBER_VECTOR_KEYS | POINT_VECTOR_KEYS | STRING_VECTOR_KEYS
        for key in sorted(vector_keys & (set(values) | set(overrides))):
            given = overrides.get(key) or self.per_extruder(key)
            items = [given[i] if i < len(given) else given[-1] for i in range(count)]
            values[key] = (";" if key in STRING_VECTOR_KEYS else ",").join(items)
        values.update(settings or {})
        return Profile(self.name, values)

    def bed_box(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` (mm) of the bed polygon ``bed_shape``."""
        try:
            points = [tuple(float(v) for v in p.split("x")) for p in self.get("bed_shape", "0x0,200x200").split(",")]
            xs, ys = zip(*points, strict=True)
        except ValueError as error:
            raise PlanError(f"bed_shape {self.get('bed_shape')!r} is not a list of XxY points", self.name,
                            "write it as PrusaSlicer does: 0x0,250x0,250x210,0x210") from error
        return min(xs), min(ys), max(xs), max(ys)

    def bed_centre(self) -> tuple[float, float]:
        """The centre (mm) of the bed's bounding box."""
        x0, y0, x1, y1 = self.bed_box()
        return (x0 + x1) / 2, (y0 + y1) / 2

    def build_volume(self) -> tuple[float, float, float]:
        """Bed width, depth and the maximum print height (mm)."""
        x0, y0, x1, y1 = self.bed_box()
        return x1 - x0, y1 - y0, float(self.get("max_print_height", "200") or 200)

    def ini_text(self, prefix: str = "; ") -> str:
        """``key = value`` lines (PrusaSlicer's ``Slic3r_PE.config`` uses the ``; `` prefix)."""
        return "".join(f"{prefix}{key} = {value}\n" for key, value in self.values.items())


def parse_ini(text: str, where: str) -> dict[str, str]:
    """``key = value`` lines (``#`` comments and blank lines skipped; a leading ``; `` is allowed)."""
    values: dict[str, str] = {}
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if line.startswith("; "):
            line = line[2:]
        if not line or line.startswith(("#", ";", "[")):
            continue
        key, sep, value = line.partition("=")
        if not sep or not key.strip().replace("_", "").isalnum():
            raise PlanError(f"line {number} is not 'key = value': {raw[:60]!r}", where,
                            "export a config from PrusaSlicer (File > Export > Export Config)")
        values[key.strip()] = value.strip()
    return values


def load_profile(name_or_path: str) -> Profile:
    """A built-in profile by name, or a PrusaSlicer ``.ini`` file.

    Raises:
        PlanError: Unknown name, unreadable or malformed file.
    """
    path = Path(name_or_path)
    if path.suffix == ".ini" or path.exists():
        try:
            text = path.read_text()
        except OSError as error:
            raise PlanError(f"cannot read the slicer profile: {error.strerror or error}", str(path),
                            f"built-in profiles: {', '.join(builtin_profiles())}") from error
        return Profile(path.stem, parse_ini(text, str(path)))
    if name_or_path not in builtin_profiles():
        raise PlanError(f"no built-in slicer profile named {name_or_path!r}", "profile",
                        f"built-in profiles: {', '.join(builtin_profiles())}; or pass a PrusaSlicer .ini file")
    text = resources.files("wfab.compilers.slicer.data").joinpath(f"profile_{name_or_path}.ini").read_text()
    return Profile(name_or_path, parse_ini(text, f"built-in profile {name_or_path}"))


def builtin_profiles() -> list[str]:
    """Names of the profiles shipped in ``data/``."""
    folder = resources.files("wfab.compilers.slicer.data")
    return sorted(p.name[len("profile_"):-len(".ini")] for p in folder.iterdir()
                  if p.name.startswith("profile_") and p.name.endswith(".ini"))
