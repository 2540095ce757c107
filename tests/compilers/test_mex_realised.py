"""Does the extrusion G-code print the field it was asked for? Replayed with a nozzle model written here.

The 100 x 30 x 10 mm foaming-TPU bar (Shore A 65 -> 85 between x = -38 and +38 mm, examples/12) and the
insole (examples/13) are compiled to G-code, then the G-code alone is replayed: time from each move's length
and feed rate, and a first-order nozzle that is 1.5 times slower than the printer profile's (an independent
model, not the writer's), driven by the ``M104`` targets in the file. The request at each move is sampled from
the design itself. Also checked from the file: ``M104`` per minute of printing, melt throughput against the
filament's cap, and the start and end a printer needs.
"""

from __future__ import annotations

import json
import math
import runpy
from pathlib import Path

import numpy as np
import pytest
from gcode_replay import Replayed, replay

import wfab as wf

ROOT = Path(__file__).resolve().parents[2]
PROFILES = ROOT / "compilers" / "mex" / "data"
SLOWER = 1.5  # the replay's nozzle time constants, as a multiple of the profile's
FILAMENT_AREA = math.pi * 1.75 ** 2 / 4
CAP = 1.5  # mm3/s: the foaming-TPU filament's melt cap (compilers/mex/data/filaments.json)


def compiled(tmp_path_factory, example: str, name: str, **options):
    design = runpy.run_path(str(ROOT / "examples" / example))["design"]
    out = tmp_path_factory.mktemp("realised") / f"{name}.gcode"
    manifest = wf.compile(design, "mex", out, workflow="foaming-tpu", device="cpu", **options)
    profile = json.loads((PROFILES / "generic_marlin.json").read_text())["thermal"]
    played = replay(out, SLOWER * profile["tau_heat_s"], SLOWER * profile["tau_cool_s"])
    offset = np.array(manifest.data["offset_mm"])
    resolved = wf.resolve(design, {"temperature", "flow_rate"}, "foaming-tpu")
    points = played.mid - offset
    points[:, 2] -= 0.1  # the layer's mid-height, where the planner samples it
    requested = wf.sample(resolved, points, ["temperature"]).values["temperature"]
    return manifest, played, requested, points


@pytest.fixture(scope="module")
def bar(tmp_path_factory):
    return compiled(tmp_path_factory, "12_foaming_tpu_bar.py", "bar")


@pytest.fixture(scope="module")
def insole(tmp_path_factory):
    return compiled(tmp_path_factory, "13_insole.py", "insole", coarse=True)


def share_within(played: Replayed, requested: np.ndarray, band: float) -> float:
    return float(played.length[np.abs(played.nozzle - requested) <= band].sum() / played.length.sum())


@pytest.mark.parametrize("job", ["bar", "insole"])
def test_the_replayed_nozzle_follows_the_request(job, request):
    """>= 90 % of the body's path within 3 degC of the request, with a nozzle 1.5x slower than the profile's."""
    manifest, played, requested, _ = request.getfixturevalue(job)
    assert share_within(played, requested, 3.0) >= 0.90, share_within(played, requested, 3.0)
    report = manifest.data["report"]["temperature_deviation"]
    assert report["share_within_3c"] >= 90.0


def test_both_plateaus_of_the_bar_get_their_temperature(bar):
    """65 A asks 228.5 degC (x < -38 mm), 85 A asks 211 degC (x > 38 mm): medians within 3 degC."""
    _, played, _, points = bar
    soft, hard = points[:, 0] < -40, points[:, 0] > 40
    assert abs(np.median(played.nozzle[soft]) - 228.5) <= 3.0
    assert abs(np.median(played.nozzle[hard]) - 211.0) <= 3.0


@pytest.mark.parametrize("job", ["bar", "insole"])
def test_heater_commands_are_few_enough_for_the_firmware_watch(job, request):
    """At most 30 M104 per minute of printing (Marlin restarts its watch at every new target)."""
    _, played, _, _ = request.getfixturevalue(job)
    per_minute = played.m104 / (played.print_seconds / 60)
    assert 0 < per_minute <= 30, per_minute


@pytest.mark.parametrize("job", ["bar", "insole"])
def test_melt_throughput_never_exceeds_the_filament_cap(job, request):
    """Filament mm3/s of every move (of at least 0.05 mm: shorter ones are below what 0.001 mm coordinates and
    5-decimal E can time) within the foaming-TPU cap."""
    _, played, _, _ = request.getfixturevalue(job)
    timed = played.length >= 0.05
    volumetric = played.e[timed] * FILAMENT_AREA / played.seconds[timed]
    assert volumetric.max() <= CAP * 1.01, volumetric.max()


def test_flow_follows_the_modelled_nozzle_not_the_request(bar):
    """The bead is sized for the plastic that comes out: E per mm follows the calibration's flow at the
    temperature the nozzle is at (here: the replay's slower nozzle), within what the lag between models allows."""
    _, played, requested, _ = bar
    flow_table = np.loadtxt(ROOT / "wfab/translation/calibration/data/tpu_temperature_to_flow.csv", delimiter=",",
                            comments="#", skiprows=9)
    per_mm = played.e / played.length
    section = (0.45 - 0.2) * 0.2 + math.pi * 0.2 ** 2 / 4
    layer_gt_0 = played.mid[:, 2] > 0.3
    flow = per_mm[layer_gt_0] * FILAMENT_AREA / section
    expected = np.interp(played.nozzle[layer_gt_0], flow_table[:, 0], flow_table[:, 1])
    assert np.median(np.abs(flow / expected - 1)) < 0.03


def test_start_and_end_leave_a_printer_ready_for_the_next_job(bar):
    """Homing below the oozing temperature, a purge line, G92 E0 every layer, flow 100 % and heaters off."""
    _, played, _, _ = bar
    code = [line.split(";")[0].strip() for line in played.lines]
    home = code.index("G28")
    heats = [float(c.split("S")[1]) for c in code[:home] if c.startswith(("M104", "M109"))]
    assert heats and max(heats) <= 180
    assert any(line.startswith(";TYPE:Purge") for line in played.lines)
    layers = sum(1 for line in played.lines if line.startswith(";LAYER_CHANGE"))
    assert sum(1 for c in code if c == "G92 E0") >= layers
    tail = code[max(i for i, line in enumerate(played.lines) if line.startswith(";LAYER_CHANGE")):]
    assert "M221 S100" in tail and "M104 S0" in tail and "M140 S0" in tail
    assert not any(c.startswith("M221") and c != "M221 S100" for c in code)


def test_a_jump_no_order_avoids_is_waited_for_and_reported(tmp_path):
    """65 A and 85 A halves meeting at x = 0: the nozzle must cool 17.5 degC at the seam; the compile dwells as
    long as its model needs there, says how long, and the replayed (slower) nozzle still prints the field."""
    soft = wf.box((50, 30, 4)).translate((-25, 0, 0)).with_attribute("shore_hardness", 65.0)
    hard = wf.box((50, 30, 4)).translate((25, 0, 0)).with_attribute("shore_hardness", 85.0)
    design = soft | hard
    out = tmp_path / "step.gcode"
    manifest = wf.compile(design, "mex", out, workflow="foaming-tpu", device="cpu")
    profile = json.loads((PROFILES / "generic_marlin.json").read_text())["thermal"]
    played = replay(out, SLOWER * profile["tau_heat_s"], SLOWER * profile["tau_cool_s"])
    points = played.mid - np.array(manifest.data["offset_mm"])
    points[:, 2] -= 0.1
    resolved = wf.resolve(design, {"temperature", "flow_rate"}, "foaming-tpu")
    requested = wf.sample(resolved, points, ["temperature"]).values["temperature"]
    assert share_within(played, requested, 3.0) >= 0.90
    dwell = manifest.data["report"]["dwell"]
    assert dwell["count"] > 0 and dwell["seconds"] > 0
    waits = [line for line in played.lines if line.startswith("G4 P")]
    assert len(waits) == dwell["count"]
    assert sum(int(w.split()[1][1:]) for w in waits) / 1000 == pytest.approx(dwell["seconds"], abs=1.0)
