"""G-code writer, Marlin / Prusa dialect (millimetres, mm/min feeds, °C).

Slicer comments (``;LAYER_CHANGE``, ``;Z:``, ``;HEIGHT:``, ``;TYPE:``, ``;WIDTH:``) let existing viewers colour
the output. Extrusion is relative (``M83``) or absolute (``M82``) as the profile says; travel retracts
and hops when longer than the profile's ``min_travel_mm``. Temperatures: ``M104``/``M109`` (nozzle),
``M140``/``M190`` (bed); ``M221 S100`` (flow lives in E); fan ``M106``/``M107``; mixing ``M163``/``M164``;
tools ``T<n>`` with a purge line.
"""

from __future__ import annotations

from typing import TextIO

import numpy as np

from .profiles import MexProfile


class GcodeWriter:
    """Writes one print to ``stream``; coordinates passed in are the design's frame, shifted by ``offset``."""

    def __init__(self, stream: TextIO, profile: MexProfile, offset: tuple[float, float, float]):
        self.stream, self.profile = stream, profile
        self.offset = np.asarray(offset, float)
        self.e_total = 0.0
        self.z = 0.0
        self.feed = None
        self.xy = np.zeros(2)
        self.retracted = False
        self.lines = 0

    def write(self, *lines: str) -> None:
        self.stream.write("\n".join(lines) + "\n")
        self.lines += len(lines)

    def comment(self, text: str) -> None:
        self.write(*[f"; {line}" if line else ";" for line in text.splitlines()])

    def start(self, bed: float, nozzle: float, mixing_tool: int | None = None) -> None:
        """Units, E mode, heat-up (bed first, then nozzle, waiting) and the profile's start G-code."""
        p = self.profile
        self.write("G21 ; millimetres", "G90 ; absolute positions", "M83" if p.relative_e else "M82",
                   f"M140 S{bed:.0f}", f"M104 S{nozzle:.1f}", f"M190 S{bed:.0f}", f"M109 S{nozzle:.1f}",
                   "M221 S100 ; flow is in E", "M107")
        self.write(*[self._fill(line) for line in p.start_gcode])
        if "print" in p.acceleration:
            self.write(f"M204 P{p.acceleration['print']:.0f} T{p.acceleration.get('travel', 0):.0f}")
        self.write("G92 E0")
        self.e_total = 0.0

    def end(self) -> None:
        self.retract()
        self.write(*[self._fill(line) for line in self.profile.end_gcode])

    def _fill(self, line: str) -> str:
        x, y, z = self.profile.bed_mm
        return line.replace("{bed_x}", f"{x:g}").replace("{bed_y}", f"{y:g}").replace("{bed_z}", f"{z:g}")

    def layer(self, index: int, z: float, height: float) -> None:
        self.z = float(z + self.offset[2])
        self.write(";LAYER_CHANGE", f";Z:{self.z:.3f}", f";HEIGHT:{height:.3f}", f"; layer {index}",
                   f"G1 Z{self.z:.3f} F{self.profile.speeds['z'] * 60:.0f}")
        self.feed = None

    def feature(self, kind: str, width: float) -> None:
        self.write(f";TYPE:{kind}", f";WIDTH:{width:.3f}")

    def temperature(self, value: float, tool: int | None = None) -> None:
        self.write(f"M104 S{value:.1f}" + (f" T{tool}" if tool is not None else ""))

    def fan(self, fraction: float) -> None:
        value = int(round(255 * min(max(fraction, 0.0), 1.0)))
        self.write(f"M106 S{value}" if value else "M107")

    def mix(self, weights: np.ndarray, tool: int) -> None:
        self.write(*[f"M163 S{i} P{w:.3f}" for i, w in enumerate(weights)], f"M164 S{tool}")

    def retract(self) -> None:
        r = self.profile.retraction
        if self.retracted or r.get("length_mm", 0) <= 0:
            return
        self._e_move(-r["length_mm"], r["speed_mm_s"])
        self.retracted = True

    def unretract(self) -> None:
        r = self.profile.retraction
        if self.retracted:
            self._e_move(r["length_mm"], r["speed_mm_s"])
            self.retracted = False

    def _e_move(self, amount: float, speed: float) -> None:
        self.e_total += amount
        e = amount if self.profile.relative_e else self.e_total
        self.write(f"G1 E{e:.5f} F{speed * 60:.0f}")
        self.feed = None

    def travel(self, xy: np.ndarray) -> float:
        """Move to ``xy`` without extruding (retract and hop when long); returns the distance (mm)."""
        distance = float(np.linalg.norm(np.asarray(xy) - self.xy))
        p = self.profile
        x, y = np.asarray(xy) + self.offset[:2]
        travel_f = p.speeds["travel"] * 60
        if distance > p.retraction.get("min_travel_mm", 0.0):
            hop = p.retraction.get("z_hop_mm", 0.0)
            self.retract()
            if hop > 0:
                self.write(f"G1 Z{self.z + hop:.3f} F{p.speeds['z'] * 60:.0f}")
            self.write(f"G0 X{x:.3f} Y{y:.3f} F{travel_f:.0f}")
            if hop > 0:
                self.write(f"G1 Z{self.z:.3f} F{p.speeds['z'] * 60:.0f}")
        elif distance > 0:
            self.write(f"G0 X{x:.3f} Y{y:.3f} F{travel_f:.0f}")
        self.feed = None
        self.xy = np.asarray(xy, float)
        return distance

    def extrude(self, points: np.ndarray, e: np.ndarray, feed_mm_s: float,
                before: dict[int, list[str]] | None = None) -> None:
        """Moves through ``points[1:]`` extruding ``e[i]`` mm of filament on move ``i``.

        Args:
            points: (m + 1, 2) mm, the first being the current position.
            e: (m,) filament length per move (mm).
            feed_mm_s: Feed rate.
            before: Lines to write before move ``i`` (temperature or mixing changes).
        """
        self.unretract()
        xy = points[1:] + self.offset[:2]
        before = before or {}
        feed = f" F{feed_mm_s * 60:.0f}"
        out = []
        for i in range(len(xy)):
            if i in before:
                out += before[i]
            self.e_total += e[i]
            value = e[i] if self.profile.relative_e else self.e_total
            out.append(f"G1 X{xy[i, 0]:.3f} Y{xy[i, 1]:.3f} E{value:.5f}{feed if i == 0 else ''}")
        self.write(*out)
        self.xy = np.asarray(points[-1], float)
