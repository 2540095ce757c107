"""Options and plan of the mex target: everything validated before any layer is sampled (millimetres).

Placement: the design's footprint is centred on ``position`` (bed coordinates; the bed centre by default)
and its lowest point sits on the plate, so G-code coordinates are design coordinates plus
:attr:`MexPlan.offset`. Process intent: a design that carries no attribute other than those this target
reads directly (``volume_fractions``, ``infill_density``, colour) prints at the profile's nozzle
temperature with flow 1; any other attribute must be translatable to ``temperature`` and ``flow_rate``
by the resolver, which otherwise says why not.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import wfab as wf
from wfab.analysis.catalog import attribute_catalog
from wfab.compilers.contract import Plan
from wfab.design.geometry import root_node
from wfab.errors import PlanError
from wfab.kernels.grid import LayerGrid, design_bounds

from .gcode import PURGE_Y
from .layers import LayerStack, layer_stack
from .perimeters import margin_mm
from .process import ProcessFields
from .profiles import Filament, MexProfile, load_filament, load_profile
from .realised import design_workflows

PROCESS_NEUTRAL = {"volume_fractions", "infill_density", "color_rgba", "color_rgb"}
INFILLS = ("rectilinear", "gyroid")
SEAMS = ("aligned", "nearest")


def _opt(default, help_text: str, flag: str | None = None):
    metadata = {"help": help_text, **({"flag": flag} if flag else {})}
    return field(default=default, metadata=metadata)


@dataclass(frozen=True, kw_only=True)
class MexOptions:
    """Material-extrusion compile options (lengths mm, densities %, temperatures °C)."""

    printer: str = _opt("generic_marlin", "printer profile name or JSON file", "--printer")
    layer_height: float | None = _opt(None, "layer height (mm; the profile's when unset)", "--layer-height")
    first_layer_height: float | None = _opt(None, "first layer height (mm)", "--first-layer-height")
    line_width: float | None = _opt(None, "line width (mm; the profile's when unset)", "--line-width")
    perimeters: int = _opt(2, "perimeters per layer", "--perimeters")
    infill: str = _opt("rectilinear", "infill pattern: rectilinear or gyroid", "--infill")
    infill_density: float = _opt(20.0, "sparse infill density (percent) where the design has no infill_density",
                                 "--infill-density")
    top_layers: int = _opt(4, "solid layers under a top surface", "--top-layers")
    bottom_layers: int = _opt(3, "solid layers over a bottom surface", "--bottom-layers")
    skirt_loops: int = _opt(1, "skirt loops on the first layer", "--skirt")
    skirt_distance: float = _opt(3.0, "skirt distance from the body (mm)", "--skirt-distance")
    brim_lines: int = _opt(0, "brim lines on the first layer", "--brim")
    seam: str = _opt("aligned", "seam placement: aligned (rear) or nearest", "--seam")
    position: str | tuple[float, float] | None = _opt(None, "bed x,y (mm) of the footprint centre", "--position")
    pitch_fraction: float = _opt(1.0, "layer grid pitch as a fraction of the line width", "--pitch-fraction")
    tolerance: float = _opt(0.02, "contour simplification tolerance (mm)", "--tolerance")
    state_step: float = _opt(0.5, "attribute sampling step along paths (mm)", "--state-step")
    temperature_tol: float = _opt(0.5, "temperature change that splits a move (degC)")
    flow_tol: float = _opt(0.005, "flow change that splits a move")
    fraction_tol: float = _opt(0.02, "mixing-fraction change that splits a move")
    thermal_weight: float = _opt(2.0, "ordering cost of 1 degC of change, in mm of travel (without bands)")
    temperature_band: float = _opt(1.5, "band width of the requested temperature printed together (degC)",
                                   "--temperature-band")
    fraction_band: float = _opt(0.05, "band width of a mixing fraction printed together", "--fraction-band")
    temperature_step: float = _opt(1.0, "smallest M104 change issued (degC)", "--temperature-step")
    temperature_interval: float = _opt(5.0, "shortest time between two M104 (s)", "--temperature-interval")
    process_tolerance: float = _opt(3.0, "modelled-vs-requested temperature within which the field counts as "
                                    "realised (degC)", "--process-tolerance")
    realised_share: float = _opt(90.0, "share of the body's path (percent) that must be within the process "
                                 "tolerance; below it the compile warns (or fails with --strict-process)",
                                 "--realised-share")
    strict_process: bool = _opt(False, "fail instead of warning when the field is not realised", "--strict-process")
    filament: str | None = _opt(None, "filament preset (pla, flex, foaming_tpu, foaming_lwpla; default from the "
                                "workflow)", "--filament")
    max_volumetric_speed: float | None = _opt(None, "melt throughput cap (mm3/s of filament; the filament's when "
                                              "unset)", "--max-volumetric-speed")
    purge_mm: float = _opt(60.0, "purge line length along the bed's front edge (mm; 0 for none)", "--purge")
    coarse: bool = _opt(False, "coarse planning grid and sampling (fast previews and tests)")
    device: str | None = _opt(None, "Warp device (cpu, cuda)", "--device")


@dataclass
class MexPlan(Plan):
    """A validated mex compile: profile, layers, grid, placement and what to sample."""

    profile: MexProfile | None = None
    stack: LayerStack | None = None
    grid: LayerGrid | None = None
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    width: float = 0.45
    fields: ProcessFields | None = None
    layer_attributes: tuple[str, ...] = ()
    defaults_used: bool = False
    filament: Filament | None = None
    max_volumetric_speed: float = 15.0


def process_intent(design) -> set[str]:
    """Attribute names of the design that only a translation to temperature and flow can serve."""
    return {info.name for info in attribute_catalog(root_node(design)).values()} - PROCESS_NEUTRAL


def required_attributes(design, options: MexOptions) -> set[str]:
    """``temperature`` and ``flow_rate`` when the design has process intent; fractions for multi-filament."""
    required = {"temperature", "flow_rate"} if process_intent(design) else set()
    names = {info.name for info in attribute_catalog(root_node(design)).values()}
    if load_profile(options.printer).filaments and "volume_fractions" in names:
        required.add("volume_fractions")
    return required


def make_plan(design, options: MexOptions, out: Path | None = None) -> MexPlan:
    """Check options, profile and placement; decide layers, the layer grid and the sampled attributes."""
    _check_options(options)
    profile = load_profile(options.printer)
    width = options.line_width or profile.line_width_mm
    lo, hi = body_extent(design, *design_bounds(design), width, options.device)
    stack = layer_stack(lo[2], hi[2], options.layer_height or profile.layer_height_mm,
                        options.first_layer_height or profile.first_layer_height_mm)
    margin = margin_mm(width, options.skirt_loops, options.skirt_distance, options.brim_lines)
    offset = _placement(design, profile, options, lo, hi, margin)
    pitch = width * (1.0 if options.coarse else options.pitch_fraction)
    pad = margin + 2 * width + 2 * pitch
    shape = tuple(int(np.ceil((hi[a] - lo[a] + 2 * pad) / pitch)) for a in range(2))
    grid = LayerGrid((float(lo[0] - pad), float(lo[1] - pad)), (pitch, pitch), shape, tuple(stack.z_mid.tolist()))
    fields, layer_attrs = _fields(design, profile, options)
    workflows = design_workflows(design)
    filament = load_filament(options.filament, next(iter(workflows), None))
    _check_purge(design, profile, options, lo, hi, offset, margin)
    return MexPlan("mex", design, options, {"out": str(out) if out else None}, profile, stack, grid, offset,
                   width, fields, layer_attrs, defaults_used="temperature" not in fields.attributes,
                   filament=filament,
                   max_volumetric_speed=options.max_volumetric_speed or filament.max_volumetric_speed)


def _check_purge(design, profile: MexProfile, options: MexOptions, lo, hi, offset, margin: float) -> None:
    """The purge line (front edge, from x = 5 mm) must stay clear of the footprint and fit on the bed."""
    if options.purge_mm <= 0:
        return
    clear = lo[1] + offset[1] - margin - PURGE_Y
    if clear < 3.0 or 5.0 + options.purge_mm > profile.bed_mm[0]:
        raise PlanError(f"the purge line (y = {PURGE_Y} mm, {options.purge_mm} mm long) would run within "
                        f"{clear:.1f} mm of the part or off the {profile.name} bed", root_node(design).label(),
                        "move the part back with --position x,y, shorten it with --purge, or --purge 0")


def body_extent(design, lo: np.ndarray, hi: np.ndarray, pitch: float, device=None) -> tuple[np.ndarray, np.ndarray]:
    """The body's tight box (mm), from its bounding box (which may be conservative) inwards.

    For each side, a plane of samples ``pitch`` apart is moved inwards by its smallest SDF (sphere tracing)
    until it touches the body.
    """
    lo, hi = np.array(lo, float), np.array(hi, float)
    tight_lo, tight_hi = lo.copy(), hi.copy()
    for axis in range(3):
        tight_lo[axis] = _trace(design, lo, hi, axis, +1, pitch, device)
        tight_hi[axis] = _trace(design, lo, hi, axis, -1, pitch, device)
    if np.any(tight_hi <= tight_lo):
        raise PlanError("the design has no material (its SDF is positive everywhere sampled)",
                        root_node(design).label(), "check the design's booleans and sizes")
    return tight_lo, tight_hi


def _trace(design, lo: np.ndarray, hi: np.ndarray, axis: int, direction: int, pitch: float, device) -> float:
    others = [a for a in range(3) if a != axis]
    u, v = (np.arange(lo[a] + pitch / 2, hi[a], pitch) for a in others)
    uu, vv = np.meshgrid(u, v)
    points = np.zeros((uu.size, 3))
    points[:, others[0]], points[:, others[1]] = uu.ravel(), vv.ravel()
    position = lo[axis] if direction > 0 else hi[axis]
    for _ in range(64):
        points[:, axis] = position
        step = float(wf.sample(design, points, device=device).sdf.min())
        if step < 1e-3 or not (lo[axis] <= position <= hi[axis]):
            break
        position += direction * step
    return float(np.clip(position, lo[axis], hi[axis]))


def _check_options(options: MexOptions) -> None:
    checks = {"infill": options.infill in INFILLS, "seam": options.seam in SEAMS,
              "perimeters": options.perimeters >= 1, "infill_density": 0 <= options.infill_density <= 100,
              "pitch_fraction": 0.05 <= options.pitch_fraction <= 1.0,
              "top_layers/bottom_layers": min(options.top_layers, options.bottom_layers) >= 0}
    positive = ("layer_height", "first_layer_height", "line_width")
    checks.update({k: getattr(options, k) is None or getattr(options, k) > 0 for k in positive})
    checks.update({k: getattr(options, k) > 0 for k in ("tolerance", "state_step", "temperature_tol", "flow_tol",
                                                         "fraction_tol", "temperature_step", "temperature_band",
                                                         "fraction_band", "process_tolerance")})
    checks.update({"temperature_interval": options.temperature_interval >= 0, "purge_mm": options.purge_mm >= 0,
                   "realised_share": 0 <= options.realised_share <= 100,
                   "max_volumetric_speed": options.max_volumetric_speed is None or options.max_volumetric_speed > 0})
    bad = [k for k, ok in checks.items() if not ok]
    if bad:
        shown = ", ".join(f"{k}={getattr(options, k.split('/')[0])!r}" for k in bad)
        raise PlanError(f"bad mex option(s): {shown}",
                        "mex options", f"infill: {', '.join(INFILLS)}; seam: {', '.join(SEAMS)}; perimeters >= 1; "
                        "densities 0..100 %; lengths and tolerances positive")


def _placement(design, profile: MexProfile, options: MexOptions, lo, hi, margin: float):
    """The shift from design to bed coordinates; raises when the footprint (with skirt) leaves the bed."""
    bed = np.asarray(profile.bed_mm, float)
    centre = _position(options.position, bed)
    shift = centre - (lo[:2] + hi[:2]) / 2
    low, high = lo[:2] + shift - margin, hi[:2] + shift + margin
    over = {f"-{a}": -low[i] for i, a in enumerate("xy") if low[i] < -1e-6}
    over.update({f"+{a}": high[i] - bed[i] for i, a in enumerate("xy") if high[i] > bed[i] + 1e-6})
    if hi[2] - lo[2] > bed[2] + 1e-6:
        over["+z"] = hi[2] - lo[2] - bed[2]
    if over:
        sides = ", ".join(f"{side} by {value:.2f} mm" for side, value in over.items())
        raise PlanError(f"the design (with {margin:.1f} mm of skirt/brim) is off the {profile.name} bed "
                        f"{bed.round(1).tolist()} mm: over {sides}", root_node(design).label(),
                        "move it with --position x,y, scale it down, or drop the skirt (--skirt 0)")
    return (float(shift[0]), float(shift[1]), float(-lo[2]))


def _position(position, bed: np.ndarray) -> np.ndarray:
    """The footprint centre on the bed (mm): ``(x, y)``, ``"x,y"`` or the bed centre when None."""
    if position is None:
        return bed[:2] / 2
    try:
        values = np.asarray([float(v) for v in position.split(",")] if isinstance(position, str) else position, float)
    except (TypeError, ValueError):
        values = np.zeros(0)
    if values.shape != (2,) or not np.all(np.isfinite(values)):
        raise PlanError(f"position must be two numbers x,y (mm on the bed), got {position!r}", "--position",
                        "e.g. --position 110,110")
    return values


def _fields(design, profile: MexProfile, options: MexOptions) -> tuple[ProcessFields, tuple[str, ...]]:
    catalog = attribute_catalog(root_node(design))
    names = {info.name for info in catalog.values()}
    attrs = [a for a in ("temperature", "flow_rate") if a in names]
    filaments = profile.filaments if "volume_fractions" in names else ()
    if filaments:
        _check_filaments(catalog, profile)
        attrs.append("volume_fractions")
    step = 2.0 if options.coarse else options.state_step
    channels = {m: profile.channel_of(m) for i in catalog.values() if i.name == "volume_fractions"
                for m in i.materials} if filaments else None
    fields = ProcessFields(tuple(attrs), profile.temperatures["nozzle"], filaments, step, options.temperature_tol,
                           options.flow_tol, options.fraction_tol, channels)
    layer_attrs = [a for a in ("temperature", "infill_density") if a in names]
    if (profile.tools or profile.mixing) and filaments:
        layer_attrs.append("volume_fractions")
    if options.infill == "gyroid" and "infill_density" in names:
        raise PlanError("gyroid infill takes one density; this design has an infill_density field",
                        root_node(design).label(), "use --infill rectilinear for a density field")
    return fields, tuple(layer_attrs)


def _check_filaments(catalog, profile: MexProfile) -> None:
    materials = set().union(*(i.materials for i in catalog.values() if i.name == "volume_fractions"))
    unknown = sorted(m for m in materials if profile.channel_of(m) is None)
    if unknown:
        raise PlanError(f"volume_fractions names {unknown}, which the {profile.name} does not load",
                        profile.source, f"its filaments: {', '.join(profile.filaments)}; name fractions after them, "
                        "map them with the profile's substitutes, or choose another --printer")
