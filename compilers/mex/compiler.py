"""The mex compiler: toolpaths straight from the SDF, gradient-informed process control, Marlin G-code.

Per layer (streamed, bounded memory): the layer grid is sampled at mid-height with its neighbours kept
for top/bottom solid decisions; perimeters and infill come from the SDF (:mod:`.toolpaths`); paths are
cut into bands of the process field and ordered band by band (:mod:`.bands`, :mod:`.ordering`), sampled
for temperature / flow / fractions along their length (:mod:`.process`), timed at their feed rates (capped
by the filament's melt throughput), the nozzle model schedules ``M104`` ahead and dwells where a jump
cannot be avoided (:mod:`.thermal`), a mixing hotend's ratios are led by its melt chamber
(:mod:`.mixing`), the flow is taken at the modelled nozzle temperature (:mod:`.realised`), and the layer
is written (:mod:`.gcode`). ``-o part.gcode`` writes that one file atomically; any other
``-o`` is a folder holding ``print.gcode``, ``report.json`` and ``manifest.json``.
"""

from __future__ import annotations

import copy
import json
import math
import threading
import time
from collections import defaultdict
from contextlib import nullcontext
from pathlib import Path

import numpy as np

import wfab as wf
from wfab.compilers.contract import Compiler, Manifest, Progress, no_progress, register_compiler
from wfab.compilers.staging import staged_output
from wfab.design.geometry import root_node
from wfab.errors import PlanError
from wfab.kernels.device import resolve_device

from .bands import BandField, band_order, connect_chains, filled, split_paths
from .batch import accumulate, path_sums
from .formatting import travel_lines
from .gcode import GcodeWriter, lines_between
from .layers import LayerFrame, planar_sdf
from .mixing import MixingModel, normalised
from .ordering import order_layer
from .output import staged_file
from .paths import (
    EXTERNAL_PERIMETER,
    INTERNAL_INFILL,
    PERIMETER,
    SKIRT,
    SOLID_INFILL,
    SPEED_KEY,
    ToolPath,
)
from .pipeline import planned_ahead
from .planning import MexOptions, MexPlan, make_plan, required_attributes
from .process import PathMoves, bead_area, bead_spacing, layer_moves
from .realised import flow_of_temperature, intent_of_temperature
from .report import ProcessReport, check_realised, summary
from .thermal import NozzleModel
from .timeline import LayerArrays, body_entries, layer_timeline, volumetric_feeds
from .toolpaths import LayerPaths, PathSettings, assign_tools, layer_windows, mean_along_paths, plan_layer

MAX_DWELLS = 12  # per layer
STAGES = ("layer grids", "contours and infill", "ordering", "sampling", "process", "writing")


@register_compiler
class MexCompiler(Compiler):
    """Material extrusion (Marlin / Prusa G-code), with temperature, flow and mixing along the paths."""

    name = "mex"
    requires = frozenset({"temperature", "flow_rate"})
    Options = MexOptions
    description = "material-extrusion G-code with temperature, flow and mixing following the design's fields"

    def required_attributes(self, design, options: MexOptions) -> set[str]:
        return required_attributes(design, options)

    def plan(self, design, options: MexOptions, out: Path | None = None) -> MexPlan:
        return make_plan(design, options, out)

    def run(self, plan: MexPlan, out: Path, progress: Progress | None = None) -> Manifest:
        out = Path(out)
        progress = progress or no_progress
        if out.suffix.lower() == ".gcode":
            with staged_file(out) as partial:
                report = MexRun(plan, progress).write(partial)
            return _manifest(plan, out, [out], report)
        with staged_output(out) as folder:
            report = MexRun(plan, progress).write(folder / "print.gcode")
            (folder / "report.json").write_text(json.dumps(report, indent=2))
            manifest = _manifest(plan, out, [Path(n) for n in ("print.gcode", "report.json", "manifest.json")],
                                 report)  # a folder's manifest names its files relative to it
            manifest.write(folder / "manifest.json")
        return manifest


def _manifest(plan: MexPlan, out: Path, files: list[Path], report: dict) -> Manifest:
    data = {"printer": plan.profile.name, "offset_mm": list(plan.offset), "line_width_mm": plan.width,
            "layer_heights_mm": sorted(set(np.round(plan.stack.height, 4).tolist())),
            "layer_grid": {"shape_xy": list(plan.grid.shape_xy), "pitch_mm": list(plan.grid.pitch_xy),
                           "layers": len(plan.grid.z)},
            "defaults_used": plan.defaults_used, "report": report, "summary": summary(report, "mex")}
    return Manifest("mex", str(out), [str(f) for f in files], data)


def _ahead(requested: np.ndarray) -> np.ndarray:
    """Requests with each travel (NaN) taking the request of the path it travels to: the nozzle prepares for it."""
    out = requested.copy()
    missing = ~np.isfinite(out)
    if missing.all() or not missing.any():
        return out
    index = np.where(~missing, np.arange(len(out)), len(out))
    nxt = np.minimum.accumulate(index[::-1])[::-1]
    fill = nxt < len(out)
    out[missing & fill] = out[nxt[missing & fill]]
    return out


class MexRun:
    """One execution of a mex plan."""

    def __init__(self, plan: MexPlan, progress: Progress):
        self.plan, self.progress = plan, progress
        p, o = plan.profile, plan.options
        self.settings = PathSettings(plan.width, o.perimeters, o.infill, o.infill_density, o.tolerance,
                                     o.skirt_loops, o.skirt_distance, o.brim_lines, o.temperature_tol,
                                     p.max_overhang_deg)
        g = plan.grid
        self.frame = LayerFrame(g.origin_xy, g.pitch_xy, (g.shape_xy[1], g.shape_xy[0]))
        t = p.temperatures
        self.nozzle = NozzleModel(p.thermal["tau_heat_s"], p.thermal["tau_cool_s"], t["min"], t["max"],
                                  o.temperature_step, o.temperature_interval)
        self.flow_of = flow_of_temperature(plan.design) if plan.fields.has_temperature else None
        self.intent_of = intent_of_temperature(plan.design) if plan.fields.has_temperature else None
        self.report = ProcessReport(tolerance=o.process_tolerance)
        self.times = defaultdict(float)
        self.ahead_times = defaultdict(float)  # the planning thread's (see :mod:`.pipeline`)
        self.warp_lock = threading.Lock() if resolve_device(plan.options.device) != "cpu" else nullcontext()
        self.position = np.zeros(2)
        self.tool = 0
        self.mixer = MixingModel(float(p.mixing.get("chamber_mm3", 0.0)), o.fraction_tol) if p.mixing else None

    def write(self, path: Path) -> dict:
        """Write the whole print to ``path``; returns the report (with per-stage times)."""
        started = time.perf_counter()
        with open(path, "w", newline="\n") as stream:
            self.writer = GcodeWriter(stream, self.plan.profile, self.plan.offset)
            pending = None
            for window, planned, cut in planned_ahead(self._windows(), self._plan_ahead):
                job = self._layer(window, planned, cut)
                if window.index == 0:
                    self._header(job)
                if pending is not None:
                    self._finish(pending, job)
                pending = job
                self.progress("layers", (window.index + 1) / len(self.plan.stack))
            if pending is not None:
                self._finish(pending, None)
            self._check_printed()
            self.writer.end()
            report = self.report.to_dict(self.plan.profile.filament_area_mm2)
            check_realised(report, self.plan)
            self.writer.comment("wfab process report\n" + json.dumps(report, indent=1))
            self.writer.flush()
        report["stage_seconds"] = {k: round(self.times[k] + self.ahead_times[k], 3) for k in STAGES}
        report["wall_seconds"] = round(time.perf_counter() - started, 3)
        return report

    def _windows(self):
        plan = self.plan
        samples = wf.sample_layers(plan.design, plan.grid, list(plan.layer_attributes), device=plan.options.device)
        below, above = plan.options.bottom_layers, plan.options.top_layers
        stream = layer_windows(self._with_planar(self._locked(samples)), below, above)
        while True:
            tick = time.perf_counter()
            window = next(stream, None)
            self.ahead_times["layer grids"] += time.perf_counter() - tick
            if window is None:
                return
            yield window

    def _locked(self, samples):
        """The layer samples, each taken holding the Warp lock (off the CPU, one thread launches at a time;
        on the CPU the sampler runs its own thread pool)."""
        while True:
            with self.warp_lock:
                sample = next(samples, None)
            if sample is None:
                return
            yield sample

    def _plan_ahead(self, window) -> tuple:
        """What a layer's order does not change, planned in the planning thread: paths and their band cuts."""
        tick = time.perf_counter()
        planned = plan_layer(window, self.frame, self.settings, float(self.plan.stack.height[window.index]))
        tick = self._stage("contours and infill", tick, self.ahead_times)
        cut = self._cut(window, planned.paths)
        self._stage("ordering", tick, self.ahead_times)
        return window, planned, cut

    def _check_printed(self) -> None:
        if not any(self.report.length_by_type.get(kind, 0) > 0 for kind in (EXTERNAL_PERIMETER, PERIMETER)):
            raise PlanError(f"the body is thinner than one line ({self.plan.width} mm) on every layer, so no "
                            "perimeter fits", root_node(self.plan.design).label(),
                            "thicken the part or use a thinner --line-width")

    def _with_planar(self, samples):
        for sample in samples:
            sample.planar = planar_sdf(sample.sdf, self.frame, self.settings.planar_depth)
            yield sample

    def _header(self, first_job: dict) -> None:
        plan, p = self.plan, self.plan.profile
        requested = first_job["timeline"]["requested"]
        known = requested[np.isfinite(requested)]
        first_t = float(np.round(known[0], 1)) if plan.fields.has_temperature and known.size \
            else self._first_temperature()
        h = plan.stack.height
        self.writer.comment(f"generated by wfab (mex target) for {p.name}\nmillimetres; design + offset "
                            f"{tuple(round(v, 4) for v in plan.offset)} = bed coordinates\n"
                            f"E = length x ((w - h) h + pi h^2 / 4) x flow / filament area (filament "
                            f"{p.filament_mm} mm); line width {plan.width} mm; layers {len(h)}\n"
                            f"process: {'profile defaults (no process intent)' if plan.defaults_used else 'design'}")
        thermal = p.thermal
        self.writer.write(f";NOZZLE_MODEL: tau_heat_s={thermal['tau_heat_s']:g} tau_cool_s={thermal['tau_cool_s']:g}")
        self.writer.start(p.temperatures["bed"], first_t, plan.filament.standby_c, plan.options.purge_mm)
        self.nozzle.temperature = self.nozzle.target = first_t
        if self.mixer is not None:
            fractions = first_job["timeline"]["fractions"]
            rows = fractions[np.isfinite(fractions[:, 0])] if len(fractions) else fractions
            first = normalised(rows[0]) if len(rows) else np.eye(len(p.filaments))[0]
            self.mixer.fed, self.mixer.delivered = first.copy(), first.copy()
            self.writer.mix(first, int(p.mixing.get("virtual_tool", 0)))

    def _first_temperature(self) -> float:
        """What the nozzle heats to before printing: the request at the first layer's first point."""
        plan = self.plan
        if not plan.fields.has_temperature:
            return plan.profile.temperatures["first_layer_nozzle"]
        lo = plan.grid.origin_xy
        xs = np.linspace(lo[0], lo[0] + plan.grid.shape_xy[0] * plan.grid.pitch_xy[0], 64)
        ys = np.linspace(lo[1], lo[1] + plan.grid.shape_xy[1] * plan.grid.pitch_xy[1], 64)
        pts = np.array([(x, y, plan.stack.z_mid[0]) for x in xs for y in ys])
        with self.warp_lock:
            res = wf.sample(plan.design, pts, ["temperature"], device=plan.options.device)
        inside = (res.sdf <= 0) & res.defined["temperature"]
        values = res.values["temperature"][inside]
        return float(np.round(values.mean(), 1)) if values.size else plan.profile.temperatures["nozzle"]

    def _layer(self, window, planned: LayerPaths, cut: tuple) -> dict:
        """Order a planned layer and take it up to its timeline (sampled moves); written by :meth:`_finish`."""
        plan = self.plan
        tick = time.perf_counter()
        self._note_layer(window, planned)
        start = self.position.copy()
        paths = self._ordered(window, *cut)
        tick = self._stage("ordering", tick)
        with self.warp_lock:
            moves = layer_moves(plan.design, paths, float(window.sample.z), plan.fields, plan.options.device)
        if window.index == 0 and not plan.fields.has_temperature:
            for m in moves:
                m.temperature[:] = plan.profile.temperatures["first_layer_nozzle"]
        tick = self._stage("sampling", tick)
        timeline = self._timeline(window, moves, start)
        timeline["z"] = float(plan.stack.z_top[window.index] + plan.offset[2])  # the layer's Z on the bed
        self._stage("process", tick)
        return {"index": window.index, "moves": moves, "timeline": timeline}

    def _finish(self, job: dict, following: dict | None) -> None:
        """Schedule the nozzle for a planned layer, looking ahead into the next one, then write it.

        Where the schedule cannot bring the nozzle within the process tolerance of a path's request in time
        (a jump in the field that no order avoids), the nozzle dwells before that path as long as the model
        needs (:meth:`_dwells`)."""
        tick = time.perf_counter()
        timeline = job["timeline"]
        commands, modelled = self._dwells(timeline, following)
        self._realise(job, modelled)
        self._account(timeline, modelled, job["moves"], commands)
        mixes = self._mix_schedule(job, following)
        tick = self._stage("process", tick)
        self._write_layer(job["index"], job["moves"], timeline, commands, mixes)
        self._stage("writing", tick)

    def _schedule(self, timeline: dict, following: dict | None) -> dict[int, float]:
        """Targets from each path's own request (its length-weighted median: slivers of a neighbouring band
        at a piece's end do not steer the nozzle), looking into the next layer."""
        start, duration, requested = timeline["start"], timeline["duration"], timeline["steering"]
        count = len(start)
        if following is not None and len(following["timeline"]["start"]):
            end = start[-1] + duration[-1] if count else 0.0
            start = np.concatenate([start, following["timeline"]["start"] + end])
            duration = np.concatenate([duration, following["timeline"]["duration"]])
            requested = np.concatenate([requested, following["timeline"]["steering"]])
        return {k: v for k, v in self.nozzle.schedule(start, duration, _ahead(requested)).items() if k < count}

    def _dwells(self, timeline: dict, following: dict | None) -> tuple[dict[int, float], np.ndarray]:
        """The layer's ``M104`` schedule and the modelled temperature of each entry, with dwells added (in
        ``timeline["dwell"]``, s) before paths that would start outside the process tolerance; each dwell
        lasts until the model comes within half of it. The nozzle's state advances to the layer's end."""
        timeline["dwell"] = np.zeros(len(timeline["start"]))
        tolerance = self.plan.options.process_tolerance
        starts = np.flatnonzero(~np.isfinite(timeline["requested"]))  # the travel before each path
        for _ in range(MAX_DWELLS):
            commands = self._schedule(timeline, following)
            trial = copy.copy(self.nozzle)
            modelled = trial.simulate(timeline["start"], timeline["duration"], commands)
            first = np.minimum(starts + 1, len(modelled) - 1)
            error = np.abs(modelled[first] - timeline["steering"][first])
            late = np.flatnonzero((error > tolerance) & np.isfinite(error))
            if not len(late):
                self.nozzle = trial
                return commands, modelled
            entry = int(starts[late[0]])
            tau = max(self.nozzle.tau_heat, self.nozzle.tau_cool)
            wait = float(np.clip(tau * math.log(error[late[0]] / (0.5 * tolerance)), 1.0, 4 * tau))
            timeline["dwell"][entry] += wait
            timeline["duration"][entry] += wait
            timeline["start"][entry + 1:] += wait
        commands = self._schedule(timeline, following)
        return commands, self.nozzle.simulate(timeline["start"], timeline["duration"], commands)

    def _mix_schedule(self, job: dict, following: dict | None) -> dict[int, np.ndarray]:
        """Mixing hotends: ratios sent one chamber volume ahead (:mod:`.mixing`); the delivered mix is reported."""
        if self.mixer is None:
            return {}
        timeline = job["timeline"]
        volume, fractions, count = timeline["volume"], timeline["fractions"], len(timeline["volume"])
        if following is not None and len(following["timeline"]["volume"]):
            volume = np.concatenate([volume, following["timeline"]["volume"]])
            fractions = np.concatenate([fractions, following["timeline"]["fractions"]])
        start = np.concatenate([[0.0], np.cumsum(volume)[:-1]]) if len(volume) else np.zeros(0)
        mixes = {k: v for k, v in self.mixer.schedule(start, volume, fractions).items() if k < count}
        delivered = self.mixer.simulate(start[:count], volume[:count], mixes)
        body = body_entries(job["moves"], timeline["arrays"])
        self.report.add_mix(timeline["fractions"][body], delivered[body], timeline["length"][body], len(mixes))
        return mixes

    def _stage(self, name: str, tick: float, times: dict | None = None) -> float:
        now = time.perf_counter()
        (self.times if times is None else times)[name] += now - tick
        return now

    def _note_layer(self, window, planned: LayerPaths) -> None:
        self.report.layers += 1
        if planned.thin:
            self.report.thin_layers.append(round(float(self.plan.stack.z_top[window.index]), 4))
        if planned.overhang_mm2 > 0:
            self.report.overhang_mm2 += planned.overhang_mm2
            self.report.overhang_layers += 1

    def _cut(self, window, paths: list[ToolPath]) -> tuple:
        """Paths on their tools (multi-tool printers), the layer's band field and the paths cut into bands."""
        values = window.sample.values
        p = self.plan.profile
        if p.tools and "volume_fractions" in values:
            matrix = self.plan.fields.channel_matrix(window.sample.materials["volume_fractions"])
            paths = assign_tools(paths, np.nan_to_num(values["volume_fractions"]) @ matrix, self.frame,
                                 self.plan.width)
        band = None if p.tools else self._band_field(window)
        width = self.plan.width
        pieces = split_paths(paths, band, self.frame, 0.5 * width, 2.0 * width) if band is not None else None
        return paths, band, pieces

    def _ordered(self, window, paths: list[ToolPath], band: BandField | None, pieces) -> list[ToolPath]:
        if band is not None:
            ordered = self._banded(window, pieces, band)
        else:
            ordered = self._unbanded(window, paths)
        if ordered:
            self.position = ordered[-1].end
        return ordered

    def _band_field(self, window) -> BandField | None:
        """The layer's process field to band: requested temperature, else a mixing hotend's first channel."""
        values, o = window.sample.values, self.plan.options
        if self.plan.fields.has_temperature and "temperature" in values:
            return BandField(filled(values["temperature"]), o.temperature_band)
        if self.plan.profile.mixing and "volume_fractions" in values:
            matrix = self.plan.fields.channel_matrix(window.sample.materials["volume_fractions"])
            return BandField(filled((values["volume_fractions"] @ matrix)[..., 0]), o.fraction_band)
        return None

    def _banded(self, window, pieces: list[tuple[int, ToolPath]], band: BandField) -> list[ToolPath]:
        """Band by band in monotone order (see :mod:`.bands`); inside a band the nearest piece comes next,
        whatever its feature (a band is a strip across the part: feature by feature it would be crossed
        several times)."""
        seam = self.plan.options.seam
        skirt = [q for _, q in pieces if q.kind == SKIRT]
        here = self.position
        ordered = order_layer(skirt, here, seam) if skirt else []
        here = ordered[-1].end if ordered else here
        by_band = defaultdict(list)
        for b, q in pieces:
            if q.kind != SKIRT:
                by_band[b].append(q)
        chains, bands = [], band_order(list(by_band), window.index)
        for b in bands:
            chains.append(order_layer(by_band[b], here, seam, improve=False, by_feature=False))
            here = chains[-1][-1].end  # (joining infill pieces keeps a chain's end)
        for chain in self._connected(window, chains, band, bands):
            ordered += chain
        return ordered

    def _unbanded(self, window, paths: list[ToolPath]) -> list[ToolPath]:
        temperature = window.sample.values.get("temperature")
        weight = self.plan.options.thermal_weight if temperature is not None else 0.0
        finite = np.nan_to_num(temperature) if temperature is not None else None

        def temperature_of(group: list[ToolPath]) -> np.ndarray:
            return mean_along_paths(finite, self.frame, group)

        ordered = order_layer(paths, self.position, self.plan.options.seam, temperature_of if weight else None,
                              weight)
        if self.plan.profile.tools:
            ordered = sorted(ordered, key=lambda q: q.tool != self.tool)  # stable: current tool's paths first
        return self._connected(window, [ordered])[0]

    def _connected(self, window, chains: list[list[ToolPath]], band: BandField | None = None,
                   bands: list[int] | None = None) -> list[list[ToolPath]]:
        """Consecutive infill lines of each chain joined along the infill boundary where the gap is short
        (zig-zag); with a band field, chain ``c`` stays in band ``bands[c]``."""
        spacing = bead_spacing(self.plan.width, float(self.plan.stack.height[window.index]))
        level = self.settings.infill_level(spacing) + 0.5 * max(self.frame.pitch)
        sparse = spacing / max(self.settings.infill_density / 100.0, 0.05)
        reach = {SOLID_INFILL: 2.5 * spacing, INTERNAL_INFILL: min(2.5 * sparse, 10.0)}
        return connect_chains(chains, window.sample.planar, self.frame, level, reach, band, bands)

    def _feed(self, kind: str, layer: int) -> float:
        speeds = self.plan.profile.speeds
        feed = speeds[SPEED_KEY[kind]]
        return min(feed, speeds["first_layer"]) if layer == 0 else feed

    def _timeline(self, window, moves: list[PathMoves], here: np.ndarray) -> dict[str, np.ndarray]:
        """Per entry (a travel before each path, then its moves): duration (s), request (°C), length (mm)."""
        p, layer = self.plan.profile, window.index
        k = len(p.filaments) if p.mixing else 0
        if not moves:
            return {"duration": np.zeros(0), "start": np.zeros(0), "requested": np.zeros(0), "length": np.zeros(0),
                    "feeds": np.zeros(0), "travel": np.zeros(0), "slowed": np.array(False),
                    "retract": np.zeros(0, bool), "volume": np.zeros(0), "fractions": np.zeros((0, k)),
                    "steering": np.zeros(0), "arrays": LayerArrays.of(moves)}
        arrays = LayerArrays.of(moves)
        height = float(self.plan.stack.height[layer])
        beads = np.array([bead_area(m.path.width or self.plan.width, height) for m in moves])
        kind_feeds = np.array([self._feed(m.path.kind, layer) for m in moves], float)
        capped = volumetric_feeds(arrays, beads, self.plan.max_volumetric_speed, self.flow_of,
                                  self.plan.options.process_tolerance)
        timeline = layer_timeline(moves, here, arrays, np.minimum(kind_feeds, capped), beads, k, p,
                                  window.sample.planar, self.frame, self.plan.width, self._slowdown)
        timeline["arrays"] = arrays
        return timeline

    def _realise(self, job: dict, modelled: np.ndarray) -> None:
        """Each move's modelled nozzle temperature, and its flow for that temperature (foaming filaments)."""
        arrays = job["timeline"]["arrays"]
        entries = arrays.travel_entries.tolist()
        flows = self.flow_of(modelled[arrays.move_entries]) if self.flow_of is not None else None
        for m, entry, first, count in zip(job["moves"], entries, arrays.firsts.tolist(), arrays.counts.tolist(),
                                          strict=True):
            m.modelled = modelled[entry + 1:entry + 1 + count]
            if flows is not None:
                m.requested_flow = m.flow
                m.flow = flows[first:first + count]

    def _slowdown(self, extrude_s: float, travel_s: float) -> float:
        """Feed factor (<= 1) so the layer takes at least the profile's minimum layer time."""
        minimum = self.plan.profile.fan.get("min_layer_time_s", 0.0)
        if extrude_s <= 0 or extrude_s + travel_s >= minimum:
            return 1.0
        return max(extrude_s / max(minimum - travel_s, 1e-9), 1e-3)

    def _account(self, timeline, modelled, moves: list[PathMoves], commands) -> None:
        arrays = timeline["arrays"]
        body = body_entries(moves, arrays)
        extruding = np.isfinite(timeline["requested"]) & body
        self.report.add_temperatures(timeline["requested"][extruding], modelled[extruding],
                                     timeline["length"][extruding], self.intent_of, timeline.get("z"))
        self.report.time_s += float(timeline["duration"].sum())
        self.report.travel_mm += float(timeline["travel"].sum())
        self.report.slowed_layers += int(timeline["slowed"])
        self.report.dwell_s += float(timeline["dwell"].sum())
        self.report.dwells += int(np.count_nonzero(timeline["dwell"]))
        self.report.temperature_commands += len(commands)
        for m, length in zip(moves, arrays.path_lengths.tolist(), strict=True):
            self.report.length_by_type[m.path.kind] += length
        self.report.flow_deviation = max([self.report.flow_deviation, *(m.flow_deviation for m in moves)])

    def _write_layer(self, layer: int, moves: list[PathMoves], timeline, commands: dict[int, float],
                     mixes: dict[int, np.ndarray]) -> None:
        plan, w = self.plan, self.writer
        height = float(plan.stack.height[layer])
        w.layer(layer, float(plan.stack.z_top[layer]), height)
        w.fan(self._fan(layer, bool(timeline["slowed"])))
        if not moves:
            return
        formatted = w.format_moves([m.points for m in moves], *self._extrusion(moves, timeline["feeds"], height))
        starts = np.array([m.points[0] for m in moves])
        travels, at = travel_lines(*(starts + np.asarray(plan.offset[:2])).T, w._travel_feed())
        keys = sorted(set(commands) | set(mixes))
        retract, dwell = timeline["retract"].tolist(), timeline["dwell"].tolist()
        lengths = timeline["arrays"].path_lengths.tolist()
        entry, feature = 0, None
        for index, m in enumerate(moves):
            if m.path.tool != self.tool:
                self._tool_change(m.path.tool)
            if entry in commands:
                w.temperature(commands[entry])
            w.travel_line(travels[at[index]:at[index + 1]], starts[index], retract[index])
            if dwell[entry] > 0:
                w.retract()
                w.write(f"G4 P{round(1000 * dwell[entry])} ; the nozzle reaches the request")
            width = m.path.width or plan.width
            if (m.path.kind, width) != feature:
                w.feature(m.path.kind, width)
                feature = (m.path.kind, width)
            if plan.fields.has_temperature and len(m.temperature):
                w.write(f";REQUESTED_T:{float(m.temperature @ m.length) / max(lengths[index], 1e-9):.2f}")
            count = len(m.length)
            before = {}
            if lines_between(keys, entry, entry + 1 + count):
                before = {i: [f"M104 S{commands[entry + 1 + i]:.1f}"] for i in range(count)
                          if entry + 1 + i in commands}
                self._mixing(entry, count, mixes, before)
            w.path_moves(formatted, index, before)
            entry += 1 + count

    def _extrusion(self, moves: list[PathMoves], path_feeds: np.ndarray, height: float) -> tuple[np.ndarray, ...]:
        """Every move's filament (mm) and feed (mm/s, capped per move for the melt cap) over the layer, path
        after path; the report's filament, time and melt figures are added path by path."""
        plan = self.plan
        counts = np.array([len(m.length) for m in moves])
        widths = [m.path.width or plan.width for m in moves]
        section = {width: bead_area(width, height) for width in set(widths)}
        area = np.repeat([section[width] / plan.profile.filament_area_mm2 for width in widths], counts)
        beads = np.repeat([section[width] for width in widths], counts)
        cap = np.repeat([plan.max_volumetric_speed / max(section[width], 1e-9) for width in widths], counts)
        length = np.concatenate([m.length for m in moves])
        flow = np.concatenate([m.flow for m in moves])
        feed = np.repeat(np.asarray(path_feeds, float), counts)
        e = length * area * flow
        feeds = np.minimum(feed, cap / np.maximum(flow, 1e-9))  # guarantee the melt cap per move
        slower = length / feeds - length / feed
        r = self.report
        if slower.any():  # (a path slowed nowhere adds exactly 0)
            r.time_s = accumulate(r.time_s, path_sums(slower, counts))
        r.max_volumetric = max(r.max_volumetric, float((feeds * beads * flow).max(initial=0)))
        r.filament_mm = accumulate(r.filament_mm, path_sums(e, counts))
        return e, feeds

    def _fan(self, layer: int, slowed: bool) -> float:
        fan = self.plan.profile.fan
        if layer == 0:
            return fan.get("first_layer", 0.0)
        return 1.0 if slowed else fan.get("speed", 1.0)

    def _mixing(self, entry: int, moves: int, mixes: dict[int, np.ndarray], before: dict[int, list[str]]) -> None:
        """Mixing hotend: the scheduled ``M163``/``M164`` before the path (its travel entry) or a move."""
        if not mixes:
            return
        tool = int(self.plan.profile.mixing.get("virtual_tool", 0))
        for i in range(-1, moves):
            weights = mixes.get(entry + 1 + i)
            if weights is not None:
                before.setdefault(max(i, 0), []).extend([*(f"M163 S{c} P{v:.3f}" for c, v in enumerate(weights)),
                                                         f"M164 S{tool}"])

    def _tool_change(self, tool: int) -> None:
        """``T<n>``, then a purge line of the profile's length at its purge place (bed coordinates)."""
        w, tools = self.writer, self.plan.profile.tools
        w.retract()
        w.write(f"T{tool}")
        x, y = tools.get("purge_at", [5.0, 5.0])
        purge = float(tools.get("purge_mm", 0.0))
        start = np.array([x, y]) - np.asarray(self.plan.offset[:2])
        w.travel(start)
        if purge > 0:
            w.feature("Wipe tower", self.plan.width)
            w.extrude(np.array([start, start + [20.0, 0.0]]), np.array([purge]), 10.0)
        self.tool = tool
