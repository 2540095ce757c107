"""G-code writer, Marlin / Prusa dialect (millimetres, mm/min feeds, °C).

Slicer comments (``;LAYER_CHANGE``, ``;Z:``, ``;HEIGHT:``, ``;TYPE:``, ``;WIDTH:``) let existing viewers colour
the output. Extrusion is relative (``M83``) or absolute (``M82``) as the profile says; travel retracts
and hops when longer than the profile's ``min_travel_mm``. Temperatures: ``M104``/``M109`` (nozzle),
``M140``/``M190`` (bed); ``M221 S100`` (flow lives in E); fan ``M106``/``M107``; mixing ``M163``/``M164``;
tools ``T<n>`` with a purge line.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import TextIO

import numpy as np

from .formatting import move_lines, travel_lines
from .profiles import MexProfile

PURGE_Y = 3.0  # mm (bed coordinates): the purge line's y, along the front edge
PURGE_SPEED = 15.0  # mm/s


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
        self.pending: list[str] = []  # text not yet written to the stream (see :meth:`flush`)

    def write(self, *lines: str) -> None:
        self.pending.append("\n".join(lines) + "\n")
        self.lines += len(lines)

    def flush(self) -> None:
        """Hand what was written so far to the stream (done at every layer change and by :meth:`end`)."""
        self.stream.write("".join(self.pending))
        self.pending = []

    def comment(self, text: str) -> None:
        self.write(*[f"; {line}" if line else ";" for line in text.splitlines()])

    def start(self, bed: float, nozzle: float, standby: float, purge_mm: float = 0.0) -> None:
        """Units and E mode; bed and nozzle heated to ``standby`` (below oozing) for the profile's start
        G-code (homing, probing); then the nozzle to its first print temperature and a purge line along the
        bed's front edge (``purge_mm`` long)."""
        p = self.profile
        standby = min(standby, nozzle)
        self.write("G21 ; millimetres", "G90 ; absolute positions", "M83" if p.relative_e else "M82",
                   f"M140 S{bed:.0f}", f"M104 S{standby:.1f} ; standby: no oozing while homing",
                   f"M190 S{bed:.0f}", f"M109 S{standby:.1f}", "M221 S100 ; flow is in E", "M107")
        self.write(*[self._fill(line) for line in p.start_gcode])
        if "print" in p.acceleration:
            self.write(f"M204 P{p.acceleration['print']:.0f} T{p.acceleration.get('travel', 0):.0f}")
        self.write(f"M109 S{nozzle:.1f} ; print temperature", "G92 E0")
        self.e_total = 0.0
        if purge_mm > 0:
            self._purge(purge_mm)

    def _purge(self, length: float) -> None:
        """A purge line on the bed's front edge (bed coordinates), 0.3 mm high, then a retraction."""
        x0, y = 5.0, PURGE_Y
        section = (0.6 - 0.3) * 0.3 + math.pi * 0.3 ** 2 / 4
        e = length * section / self.profile.filament_area_mm2
        self.write(";TYPE:Purge", f"G0 X{x0:.3f} Y{y:.3f} F{self.profile.speeds['travel'] * 60:.0f}",
                   f"G1 Z0.300 F{self.profile.speeds['z'] * 60:.0f}")
        self.write(f"G1 X{x0 + length:.3f} E{self._e_value(e):.5f} F{PURGE_SPEED * 60:.0f}")
        self.retract()
        self.write(f"G1 Z2.000 F{self.profile.speeds['z'] * 60:.0f}")
        self.xy = np.array([x0 + length, y]) - self.offset[:2]

    def _e_value(self, amount: float) -> float:
        self.e_total += amount
        return amount if self.profile.relative_e else self.e_total

    def end(self) -> None:
        """Retract, flow back to 100 % (the next print must not inherit ours), then the profile's end G-code
        (which turns heaters off)."""
        self.retract()
        self.write("M221 S100")
        self.write(*[self._fill(line) for line in self.profile.end_gcode])
        if not any(line.split(";")[0].strip().startswith("M104 S0") for line in self.profile.end_gcode):
            self.write("M104 S0", "M140 S0")
        self.flush()

    def _fill(self, line: str) -> str:
        x, y, z = self.profile.bed_mm
        return line.replace("{bed_x}", f"{x:g}").replace("{bed_y}", f"{y:g}").replace("{bed_z}", f"{z:g}")

    def layer(self, index: int, z: float, height: float) -> None:
        self.flush()
        self.z = float(z + self.offset[2])
        self.write(";LAYER_CHANGE", f";Z:{self.z:.3f}", f";HEIGHT:{height:.3f}", f"; layer {index}",
                   f"G1 Z{self.z:.3f} F{self.profile.speeds['z'] * 60:.0f}", "G92 E0")
        self.e_total = 0.0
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

    def travel(self, xy: np.ndarray, retract: bool | None = None) -> float:
        """Move to ``xy`` without extruding; returns the distance (mm). ``retract`` says whether to retract
        and hop (None: when longer than the profile's ``min_travel_mm``)."""
        distance = float(np.linalg.norm(np.asarray(xy) - self.xy))
        if retract is None:
            retract = distance > self.profile.retraction.get("min_travel_mm", 0.0)
        x, y = np.asarray(xy) + self.offset[:2]
        text, _ = travel_lines(np.array([x]), np.array([y]), self._travel_feed())
        self.travel_line(text, xy, retract)
        return distance

    def _travel_feed(self) -> str:
        return f" F{self.profile.speeds['travel'] * 60:.0f}"

    def travel_line(self, line: str, xy: np.ndarray, retract: bool) -> None:
        """A travel to ``xy`` whose ``G0`` line (newline included, :func:`~.formatting.travel_lines`) is
        given; with ``retract``, retracted and hopped; no line when the nozzle is already there."""
        p = self.profile
        if retract:
            hop = p.retraction.get("z_hop_mm", 0.0)
            self.retract()
            if hop > 0:
                self.write(f"G1 Z{self.z + hop:.3f} F{p.speeds['z'] * 60:.0f}")
            self.pending.append(line)
            self.lines += 1
            if hop > 0:
                self.write(f"G1 Z{self.z:.3f} F{p.speeds['z'] * 60:.0f}")
        elif xy[0] != self.xy[0] or xy[1] != self.xy[1]:
            self.pending.append(line)
            self.lines += 1
        self.feed = None
        self.xy = np.asarray(xy, float)

    def extrude(self, points: np.ndarray, e: np.ndarray, feed_mm_s,
                before: dict[int, list[str]] | None = None) -> None:
        """Moves through ``points[1:]`` extruding ``e[i]`` mm of filament on move ``i``.

        Args:
            points: (m + 1, 2) mm, the first being the current position.
            e: (m,) filament length per move (mm).
            feed_mm_s: Feed rate (mm/s), one for all moves or one per move.
            before: Lines to write before move ``i`` (temperature or mixing changes).
        """
        e = np.asarray(e, float)
        moves = self.format_moves([points], e, np.broadcast_to(np.asarray(feed_mm_s, float), (len(e),)))
        self.path_moves(moves, 0, before or {})

    def format_moves(self, points: list[np.ndarray], e: np.ndarray, feed_mm_s: np.ndarray) -> FormattedMoves:
        """The ``G1`` lines of several paths, formatted together (:func:`~.formatting.move_lines`), each path
        as :meth:`extrude` writes it; :meth:`path_moves` writes them path by path, in this order.

        Args:
            points: Per path, its (m + 1, 2) vertices (mm), the first being where the nozzle is.
            e: All paths' moves' filament lengths (mm), path after path.
            feed_mm_s: Feed rate (mm/s) of every move.
        """
        counts = np.array([len(p) - 1 for p in points], np.int64)
        firsts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        xy = np.vstack([p[1:] for p in points]) + self.offset[:2] if len(points) else np.zeros((0, 2))
        feeds = np.rint(np.asarray(feed_mm_s, float) * 60).astype(np.int64)
        changed = np.ones(len(xy), bool)
        changed[1:] = feeds[1:] != feeds[:-1]
        changed[firsts[counts > 0]] = True
        moves = FormattedMoves("", [0], firsts.tolist(), counts.tolist(), [p[-1] for p in points], e, xy, feeds,
                               changed)
        if self.profile.relative_e:
            moves.text, at = move_lines(xy[:, 0], xy[:, 1], e, feeds, changed)
            moves.at = at.tolist()
        return moves

    def path_moves(self, moves: FormattedMoves, k: int, before: dict[int, list[str]]) -> None:
        """Path ``k`` of ``moves``, with ``before[i]`` written before its move ``i``."""
        self.unretract()
        first, count = moves.firsts[k], moves.counts[k]
        text, at = moves.text, moves.at
        if not self.profile.relative_e:  # absolute E counts on from what was extruded and retracted so far
            part = slice(first, first + count)
            text, at = move_lines(moves.xy[part, 0], moves.xy[part, 1], self.e_total + np.cumsum(moves.e[part]),
                                  moves.feeds[part], moves.changed[part])
            at, first = at.tolist(), 0
            self.e_total += float(moves.e[part].sum())
        cut = first
        for i in sorted(before):
            if i < count:
                self.pending.append(text[at[cut]:at[first + i]])
                self.write(*before[i])
                cut = first + i
        self.pending.append(text[at[cut]:at[first + count]] if count else "\n")  # (no moves: an empty line)
        self.lines += count
        self.xy = np.asarray(moves.ends[k], float)


@dataclass
class FormattedMoves:
    """Paths' ``G1`` lines in one text: path ``k``'s moves are lines ``firsts[k]`` to ``firsts[k] + counts[k]``,
    line ``i`` is ``text[at[i]:at[i + 1]]`` (relative E; with absolute E each path is formatted as it is
    written); ``ends[k]`` is where path ``k`` leaves the nozzle."""

    text: str
    at: list[int]
    firsts: list[int]
    counts: list[int]
    ends: list[np.ndarray]
    e: np.ndarray
    xy: np.ndarray
    feeds: np.ndarray
    changed: np.ndarray


def lines_between(keys: list[int], low: int, high: int) -> list[int]:
    """The sorted ``keys`` in ``[low, high)``."""
    return keys[bisect.bisect_left(keys, low):bisect.bisect_left(keys, high)]
