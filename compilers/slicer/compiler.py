"""The slicer-project compilers: ``prusaslicer`` and ``orcaslicer`` targets writing one ``.3mf`` project.

Stages: sample the resolved design on the region grid (``sample``), bin the field or halftone the colour
into regions, mesh each region (``mesh``), write the project (``write``). The manifest (also stored in the
project as ``Metadata/wfab_manifest.json``, without the timings, so a project is byte-identical for the same
design and options) lists every region with its field range, setting, voxel count
and mesh volume, and the sum of region volumes against the body's own mesh volume (mm³).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wfab.analysis.catalog import attribute_catalog
from wfab.compilers.contract import Compiler, Manifest, Plan, Progress, no_progress, register_compiler
from wfab.compilers.mex.profiles import load_filament
from wfab.compilers.mex.realised import design_workflows
from wfab.compilers.shared.preflight import check_build_volume
from wfab.compilers.slicer.halftone import DEFAULT_FILAMENTS, color_volume, parse_colours
from wfab.compilers.slicer.meshing import RegionMesher
from wfab.compilers.slicer.options import (
    BINNINGS,
    COARSE_VOXEL_MM,
    COLOR_VOXEL_MM,
    DEFAULT_FIELDS,
    DEFAULT_VOXEL_MM,
    SETTINGS,
    SlicerOptions,
)
from wfab.compilers.slicer.orca import orca_members
from wfab.compilers.slicer.profile import Profile, load_profile
from wfab.compilers.slicer.project import Project, extruder_overrides, placement_for
from wfab.compilers.slicer.prusa import prusa_members
from wfab.compilers.slicer.regions import RegionVolume, check_memory, region_grid, scalar_volume
from wfab.compilers.slicer.threemf import write_package
from wfab.design.attributes import key_type
from wfab.errors import OutputError, PlanError
from wfab.kernels.allocate.factory import ALLOCATORS
from wfab.kernels.grid import Grid, voxel_size

MAX_REGIONS = 64


@dataclass
class SlicerPlan(Plan):
    """A validated slicer-project compile: what drives the regions, on which grid, with which profile."""

    setting: str = ""
    attribute: str = ""
    grid: Grid | None = None
    profile: Profile | None = None
    filaments: tuple[str, ...] = field(default_factory=tuple)


def choose_setting(design, options: SlicerOptions) -> str:
    """The setting regions carry: the option, else colour / infill density / temperature from the design."""
    if options.setting is not None:
        if options.setting not in SETTINGS:
            raise PlanError(f"unknown slicer setting {options.setting!r}", "setting",
                            f"choose one of {', '.join(SETTINGS)}")
        return options.setting
    catalog = attribute_catalog(design.node)
    if "color_rgba:rgba" in catalog or "color_rgb:vec3" in catalog:
        return "color"
    return "fill_density" if "infill_density:scalar" in catalog else "temperature"


def field_attribute(setting: str, options: SlicerOptions) -> str:
    """The attribute name whose bins drive ``setting``."""
    if options.field is not None:
        name, type_ = key_type(options.field, "slicer field")
        if type_ != "scalar" or setting == "color":
            raise PlanError(f"the slicer field {options.field!r} must be a scalar attribute", "field",
                            "colour regions come from color_rgba; give a scalar attribute for other settings")
        return name
    if setting not in DEFAULT_FIELDS:
        raise PlanError(f"the {setting} setting needs the attribute that drives it", "field",
                        f"pass --set field=NAME (a scalar attribute of the design) with --set setting={setting}")
    return DEFAULT_FIELDS[setting]


class SlicerProjectCompiler(Compiler):
    """Shared plan/run of both slicer layouts; subclasses name the layout."""

    requires = frozenset({"temperature", "flow_rate"})  # the default process pair; see required_attributes
    Options = SlicerOptions
    layout = ""

    def required_attributes(self, design, options: SlicerOptions) -> set[str]:
        setting = choose_setting(design, options)
        extra = {"flow_rate"} if setting == "temperature" else set()
        return {field_attribute(setting, options)} | extra

    def plan(self, design, options: SlicerOptions, out: Path | None = None) -> SlicerPlan:
        setting = choose_setting(design, options)
        _check_options(options, out)
        voxel = _voxel(options, setting)
        grid = region_grid(design, voxel)
        check_memory(grid, 13, f"{self.name} region grid")
        profile = load_profile(options.profile)
        check_build_volume(grid.size_mm - 2 * np.asarray(voxel), profile.build_volume(), f"profile {profile.name}",
                           self.name)
        filaments = tuple(options.filaments or DEFAULT_FILAMENTS) if setting == "color" else ()
        if filaments:
            parse_colours(filaments)
        return SlicerPlan(self.name, design, options, {"setting": setting, "voxel_mm": voxel, "grid": grid.shape},
                          setting=setting, attribute=field_attribute(setting, options), grid=grid, profile=profile,
                          filaments=filaments)

    def run(self, plan: SlicerPlan, out: Path, progress: Progress | None = None) -> Manifest:
        return SlicerRun(plan, Path(out), progress or no_progress, self.layout).execute()


def _check_options(options: SlicerOptions, out: Path | None) -> None:
    if not isinstance(options.regions, int) or not 1 <= options.regions <= MAX_REGIONS:
        raise PlanError(f"regions must be a whole number from 1 to {MAX_REGIONS}, got {options.regions!r}",
                        "regions", "e.g. --regions 4")
    if options.binning not in BINNINGS:
        raise PlanError(f"unknown binning {options.binning!r}", "binning", f"choose one of {', '.join(BINNINGS)}")
    if options.dither not in ALLOCATORS:
        raise PlanError(f"unknown dither {options.dither!r}", "dither",
                        f"choose one of {', '.join(sorted(ALLOCATORS))}")
    if out is not None and Path(out).suffix.lower() != ".3mf":
        raise PlanError(f"a slicer project is one .3mf file, got {Path(out).name!r}", str(out),
                        "name the output like part.3mf")


def _voxel(options: SlicerOptions, setting: str) -> tuple[float, float, float]:
    if options.voxel is not None and options.coarse:
        raise PlanError("give either voxel or coarse, not both", "slicer options", "drop one of them")
    if options.coarse:
        return (COARSE_VOXEL_MM,) * 3
    default = COLOR_VOXEL_MM if setting == "color" else DEFAULT_VOXEL_MM
    return voxel_size(default if options.voxel is None else options.voxel)


class SlicerRun:
    """One execution of a slicer plan into ``out``."""

    def __init__(self, plan: SlicerPlan, out: Path, progress: Progress, layout: str):
        self.plan, self.out, self.progress, self.layout = plan, out, progress, layout
        self.timings: dict[str, float] = {}

    def execute(self) -> Manifest:
        started = time.perf_counter()
        volume = self._timed("sample_s", self._regions)
        meshes, body = self._timed("mesh_s", lambda: self._meshes(volume))
        project = self._project(volume, meshes)
        data = self._report(volume, meshes, body)
        self.progress("write", 0.0)
        if self.out.exists():
            raise OutputError("the output appeared while compiling; wfab will not replace it", str(self.out),
                              "remove it or choose another path")
        self.out.parent.mkdir(exist_ok=True)
        self._timed("write_s", lambda: write_package(self.out, self._members(project, data)))
        self.progress("write", 1.0)
        self.timings["total_s"] = time.perf_counter() - started
        data["samples_per_second"] = self.plan.grid.count / max(self.timings["total_s"], 1e-9)
        return Manifest(self.plan.compiler, str(self.out), [self.out.name], data)

    def _timed(self, key: str, work):
        tick = time.perf_counter()
        result = work()
        self.timings[key] = time.perf_counter() - tick
        return result

    def _regions(self) -> RegionVolume:
        plan, options = self.plan, self.plan.options
        if plan.setting == "color":
            return color_volume(plan.design, plan.grid, plan.filaments, options.dither, options.seed, options.device,
                                self.progress)
        return scalar_volume(plan.design, plan.grid, plan.setting, plan.attribute, options.regions, options.binning,
                             options.device, self.progress)

    def _meshes(self, volume: RegionVolume):
        mesher = RegionMesher(volume)
        meshes = []
        for number, region in enumerate(volume.regions):
            meshes.append(mesher.region_mesh(region.index))
            self.progress("mesh", (number + 1) / (len(volume.regions) + 1))
        body = mesher.body_mesh()
        self.progress("mesh", 1.0)
        return meshes, body

    def _project(self, volume: RegionVolume, meshes) -> Project:
        plan = self.plan
        filaments = [r.color for r in volume.regions] if plan.setting == "color" else None
        overrides = extruder_overrides(volume, plan.setting, list(plan.filaments) if filaments else None)
        return Project(plan.options.name, plan.setting, volume.regions, meshes,
                       placement_for(meshes, plan.profile.bed_centre()), overrides,
                       virtual_extruders=plan.setting == "temperature",
                       wait_temperature=plan.options.wait_temperature,
                       max_volumetric_speed=workflow_volumetric_cap(plan.design))

    def _members(self, project: Project, data: dict):
        stored = {key: value for key, value in data.items() if key != "timings"}  # same design, same bytes
        extra = [("Metadata/wfab_manifest.json", json.dumps(stored, indent=2, default=_plain))]
        if self.layout == "orca":
            return orca_members(project, extra)
        return prusa_members(project, self.plan.profile, extra)

    def _report(self, volume: RegionVolume, meshes, body) -> dict:
        cell = volume.voxel_volume
        regions = [{"index": r.index, "low": r.low, "high": r.high, "value": r.value, "flow": r.flow, "color": r.color,
                    "voxels": r.voxels, "voxel_volume_mm3": r.voxels * cell, "mesh_volume_mm3": m.volume,
                    "triangles": int(len(m.faces))} for r, m in zip(volume.regions, meshes, strict=True)]
        total = float(sum(m.volume for m in meshes))
        plan = self.plan
        return {"layout": self.layout, "setting": plan.setting, "attribute": plan.attribute,
                "binning": plan.options.binning, "profile": plan.profile.name,
                "grid": {"origin_mm": plan.grid.origin, "voxel_mm": plan.grid.voxel, "shape_xyz": plan.grid.shape},
                "edges": None if volume.edges is None else volume.edges.tolist(), "regions": regions,
                "volume": {"body_voxels": volume.body_voxels, "body_voxel_volume_mm3": volume.body_voxels * cell,
                           "body_mesh_volume_mm3": body.volume, "regions_mesh_volume_mm3": total,
                           "relative_difference": (total - body.volume) / max(body.volume, 1e-12)},
                "filaments": volume.extra.get("filaments"), "color_fidelity": volume.extra.get("color_fidelity"),
                "timings": self.timings,
                "units": "mm, mm³, °C; flow as a multiplier", "summary": _summary(plan.setting, regions, total, body)}


def workflow_volumetric_cap(design) -> float | None:
    """The melt throughput cap (mm³/s) of the filament of the design's workflow (``foaming-tpu``: 1.5, as
    slicers ship flexible filaments), from the filament presets the mex target uses; None without a workflow."""
    workflows = design_workflows(design)
    return load_filament(None, workflows[0]).max_volumetric_speed if workflows else None


def _summary(setting: str, regions: list[dict], total: float, body) -> str:
    """One line for the CLI: region count, setting values and the tiling check."""
    values = ", ".join(f"{r['value']:g}" if r["color"] is None else r["color"] for r in regions)
    return (f"{len(regions)} region(s) of {setting}: {values}; region meshes {total:.0f} mm³ vs body "
            f"{body.volume:.0f} mm³ ({100 * (total - body.volume) / max(body.volume, 1e-12):+.3f} %)")


def _plain(value):
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)


@register_compiler
class PrusaSlicerCompiler(SlicerProjectCompiler):
    """PrusaSlicer ``.3mf`` project with per-region volumes and settings."""

    name = "prusaslicer"
    layout = "prusa"
    description = "PrusaSlicer .3mf project: one volume per field region with its own settings"


@register_compiler
class OrcaSlicerCompiler(SlicerProjectCompiler):
    """OrcaSlicer ``.3mf`` project with per-region parts and settings."""

    name = "orcaslicer"
    layout = "orca"
    description = "OrcaSlicer .3mf project: one part per field region with its own settings"
