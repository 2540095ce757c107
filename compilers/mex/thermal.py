"""A first-order nozzle model: schedule ``M104`` ahead so the nozzle is at the requested temperature in time.

After a new target ``u`` the nozzle follows ``T(t) = u + (T0 - u) exp(-t / tau)``, ``tau`` being the
profile's ``tau_heat_s`` when heating and ``tau_cool_s`` when cooling (°C, seconds). The schedule looks one
time constant ahead along the timeline of moves: before each move the target becomes the temperature
requested ``tau`` seconds later (the request taken as constant over each entry; heating or cooling constant,
whichever way that goes), clamped to the
hotend's range. A new ``M104`` is issued only when the target moved by ``step`` °C (or settled on the
request) and at least ``interval`` seconds after the previous one: firmware restarts its thermal-runaway
and heating watch at every new target, so targets that change several times a second would defeat it.
Time runs at the programmed feed rates (no acceleration), the same clock the report's estimate uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SETTLED = 0.05  # °C: a target this close to the current request is issued even below ``step``


@dataclass
class NozzleModel:
    """The nozzle's thermal state across layers. Temperatures °C, times s."""

    tau_heat: float
    tau_cool: float
    t_min: float
    t_max: float
    step: float = 1.0
    interval: float = 5.0
    temperature: float = 0.0
    target: float = 0.0
    since_command: float = float("inf")  # s from the last M104 to the start of the next timeline

    def tau(self, target: float, start: float) -> float:
        return self.tau_heat if target > start else self.tau_cool

    def schedule(self, start: np.ndarray, duration: np.ndarray, requested: np.ndarray) -> dict[int, float]:
        """Targets to issue before timeline entries: ``{entry index: °C}``.

        Args:
            start: Start time (s) of each entry (moves and travels) within the layer.
            duration: Duration (s) of each entry.
            requested: Requested temperature of each entry (NaN for travels).
        """
        known = np.isfinite(requested)
        if not known.any():
            return {}
        filled = _filled(requested)

        def at(t: np.ndarray) -> np.ndarray:
            return filled[np.clip(np.searchsorted(start, t, side="right") - 1, 0, len(start) - 1)]

        now, heat, cool = filled, at(start + self.tau_heat), at(start + self.tau_cool)
        goal = np.where(heat > now + SETTLED, heat, np.where(cool < now - SETTLED, cool, now))
        goal = np.round(np.clip(goal, self.t_min, self.t_max), 1)
        return self._issue(goal, now, start)

    def _issue(self, goal: np.ndarray, now: np.ndarray, start: np.ndarray) -> dict[int, float]:
        """Walk the entries: a target goes out where ``interval`` has passed since the last one and it moved by
        ``step`` (or settled on the request). Each next command is found with array work from the last."""
        commands, last, last_time = {}, self.target, -self.since_command
        wait, step, small = self.interval - 1e-9, self.step - 1e-9, 0.1 - 1e-9
        settled = np.abs(goal - now) < SETTLED
        i = 0
        while i < len(goal):
            change = np.abs(goal[i:] - last)
            ready = ~(start[i:] - last_time < wait) & ((change >= step) | ((change >= small) & settled[i:]))
            found = int(np.argmax(ready))
            if not ready[found]:
                break
            i += found
            last, last_time = float(goal[i]), float(start[i])
            commands[i] = last
            i += 1
        return commands

    def simulate(self, start: np.ndarray, duration: np.ndarray, commands: dict[int, float]) -> np.ndarray:
        """Modelled temperature at the middle of each entry; advances the state to the layer's end."""
        cuts = sorted(commands)
        bounds = [0, *[c for c in cuts if c > 0], len(start)]
        mid_temperature = np.empty(len(start))
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            if a in commands:
                self.target = commands[a]
            t0 = start[a] if b > a else 0.0
            tau = self.tau(self.target, self.temperature)
            mid = start[a:b] + duration[a:b] / 2 - t0
            mid_temperature[a:b] = self.target + (self.temperature - self.target) * np.exp(-mid / tau)
            if b > a:
                end = start[b - 1] + duration[b - 1] - t0
                self.temperature = self.target + (self.temperature - self.target) * math.exp(-end / tau)
        total = float(start[-1] + duration[-1]) if len(start) else 0.0
        last = max((c for c in commands if c < len(start)), default=None)
        self.since_command = total - float(start[last]) if last is not None else self.since_command + total
        return mid_temperature


def _filled(requested: np.ndarray) -> np.ndarray:
    """NaN entries (travels) take the previous request (the first ones the first request)."""
    known = np.isfinite(requested)
    index = np.where(known, np.arange(len(requested)), -1)
    last = np.maximum.accumulate(index)
    last[last < 0] = int(np.flatnonzero(known)[0])
    return requested[last]
