"""mex target: G-code re-read with an independent parser (gcodeparser) and checked against the design.

The bar is 60 x 12 x 3 mm, Shore A 65 -> 85 between x = -20 and +20 mm (clamped beyond), compiled through
the foaming-TPU workflow; expectations come from calibration.md and from sampling the design itself.
"""

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from gcodeparser import parse_gcode_lines

import wfab as wf

ROOT = Path(__file__).resolve().parents[2]
PROFILES = ROOT / "compilers" / "mex" / "data"
BAR = wf.box((60, 12, 3)).with_attribute("shore_hardness", wf.linear(65, 85, (-20, 0, 0), (20, 0, 0)))
INSIDE = ("External perimeter", "Perimeter", "Solid infill", "Internal infill")


@dataclass
class Move:
    start: np.ndarray
    end: np.ndarray
    z: float
    e: float
    feed: float
    kind: str
    width: float
    height: float
    target: float
    mix: tuple = ()
    tool: int = 0
    time_s: float = 0.0
    waited: bool = False  # an M109 (heat and wait) came before this move

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))


@dataclass
class Program:
    moves: list = field(default_factory=list)
    targets: list = field(default_factory=list)
    layers: list = field(default_factory=list)
    relative_e: bool = False
    tool_changes: int = 0


def read_gcode(path: Path) -> Program:
    """Every G0/G1 move with the state the comments and M-codes set (parsed by gcodeparser)."""
    program = Program()
    pos = np.zeros(3)
    state = {"feed": 0.0, "kind": "", "width": 0.0, "height": 0.0, "target": math.nan, "tool": 0}
    weights, mix = {}, ()
    for line in parse_gcode_lines(path.read_text(), include_comments=True):
        command, params, comment = line.command, line.params, line.comment or ""
        if command == (";", None):
            key, _, value = comment.partition(":")
            if key == "TYPE":
                state["kind"] = value
            elif key in ("WIDTH", "HEIGHT"):
                state[key.lower()] = float(value)
            elif key == "Z":
                program.layers.append(float(value))
            continue
        if command == ("M", 83):
            program.relative_e = True
        elif command in (("M", 104), ("M", 109)):
            state["target"] = float(params["S"])
            state["waited"] = command == ("M", 109)
            program.targets.append((state["target"], pos.copy()))
        elif command == ("M", 163):
            weights[int(params["S"])] = float(params["P"])
        elif command == ("M", 164):
            mix = tuple(weights[i] for i in sorted(weights))
        elif command == ("G", 4):  # dwell: time passes where the nozzle is
            wait = Move(pos[:2].copy(), pos[:2].copy(), pos[2], 0.0, state["feed"], "", state["width"],
                        state["height"], state["target"], mix, state["tool"])
            wait.time_s = params.get("P", 0.0) / 1000 + params.get("S", 0.0)
            program.moves.append(wait)
        elif command[0] == "T":
            state["tool"], program.tool_changes = command[1], program.tool_changes + 1
        elif command in (("G", 0), ("G", 1)):
            if "F" in params:
                state["feed"] = params["F"] / 60.0
            end = pos.copy()
            for i, axis in enumerate("XYZ"):
                if axis in params:
                    end[i] = params[axis]
            move = Move(pos[:2].copy(), end[:2].copy(), end[2], float(params.get("E", 0.0)), state["feed"],
                        state["kind"], state["width"], state["height"], state["target"], mix, state["tool"])
            distance = float(np.linalg.norm(end - pos))
            move.time_s = distance / state["feed"] if state["feed"] else 0.0
            move.waited, state["waited"] = state.get("waited", False), False
            program.moves.append(move)
            pos = end
    return program


def offset_of(manifest) -> np.ndarray:
    return np.asarray(manifest.data["offset_mm"], float)


@pytest.fixture(scope="module")
def bar(tmp_path_factory):
    out = tmp_path_factory.mktemp("mex") / "bar.gcode"
    manifest = wf.compile(BAR, "mex", out, workflow="foaming-tpu", device="cpu", pitch_fraction=1.0,
                          perimeters=2, top_layers=2, bottom_layers=2)
    return manifest, read_gcode(out), out


def extrusions(program: Program, kinds=INSIDE) -> list[Move]:
    return [m for m in program.moves if m.e > 0 and m.kind in kinds and m.length > 0]


def test_every_extrusion_lies_inside_the_body(bar):
    """The bead (a disc of half a line width around each sampled centre point, in its layer) is inside."""
    manifest, program, _ = bar
    radius = manifest.data["line_width_mm"] / 2 - 0.03
    centres = []
    for m in extrusions(program):
        for t in (0.0, 0.5, 1.0):
            centres.append([*(m.start + (m.end - m.start) * t), m.z - m.height / 2])
    centres = np.array(centres) - offset_of(manifest)
    angles = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros(8)], axis=1) * radius
    points = (centres[:, None, :] + ring[None, :, :]).reshape(-1, 3)
    sdf = wf.sample(BAR, np.vstack([centres, points])).sdf
    assert sdf.max() <= 0.0, f"a bead edge is {sdf.max():.3f} mm outside the body"


def test_perimeters_and_infill_on_every_layer(bar):
    _, program, _ = bar
    by_layer = {}
    for m in extrusions(program):
        by_layer.setdefault(round(m.z, 3), set()).add(m.kind)
    assert sorted(by_layer) == sorted(round(z, 3) for z in program.layers)
    expected_layers = 1 + round((3.0 - 0.25) / 0.2)
    assert len(by_layer) == expected_layers
    for z, kinds in by_layer.items():
        assert "External perimeter" in kinds and "Perimeter" in kinds, z
        assert kinds & {"Solid infill", "Internal infill"}, z
    assert any("Internal infill" in kinds for kinds in by_layer.values())


def nozzle_at_moves(program: Program) -> np.ndarray:
    """The profile's first-order nozzle replayed from the G-code alone (feed-rate time): °C at each move's
    middle."""
    thermal = json.loads((PROFILES / "generic_marlin.json").read_text())["thermal"]
    temperature, out = None, []
    for m in program.moves:
        temperature = m.target if temperature is None or m.waited else temperature
        tau = thermal["tau_heat_s"] if m.target > temperature else thermal["tau_cool_s"]
        out.append(m.target + (temperature - m.target) * math.exp(-m.time_s / 2 / tau))
        temperature = m.target + (temperature - m.target) * math.exp(-m.time_s / tau)
    return np.array(out)


def test_extrusion_equals_length_times_section_times_flow(bar):
    """E = length x bead section x flow / filament area, the flow being the calibration's at the temperature the
    profile's nozzle model has there (the bead is sized for the plastic that comes out)."""
    manifest, program, _ = bar
    assert program.relative_e
    filament = json.loads((PROFILES / "generic_marlin.json").read_text())["filament_mm"]
    area_filament = math.pi * filament ** 2 / 4
    table = np.loadtxt(ROOT / "wfab/translation/calibration/data/tpu_temperature_to_flow.csv", delimiter=",",
                       comments="#", skiprows=9)
    nozzle = nozzle_at_moves(program)
    picked = [(m, t) for m, t in zip(program.moves, nozzle, strict=True)
              if m.e > 0 and m.kind in INSIDE and m.length >= 0.3]
    ratios = []
    for m, t in picked:
        w, h = m.width, m.height
        section = (w - h) * h + math.pi * h * h / 4
        ratios.append(m.e / (m.length * section * np.interp(t, table[:, 0], table[:, 1]) / area_filament))
    ratios = np.array(ratios)
    assert np.median(np.abs(ratios - 1)) < 0.005 and np.abs(ratios - 1).max() < 0.03


def test_nozzle_targets_follow_the_calibration_at_the_ends(bar):
    """65 A asks 228.5 degC and 85 A 211 degC (calibration.md); targets never leave that range while printing."""
    manifest, program, _ = bar
    targets = np.array([t for t, _ in program.targets if t > 175])  # S0: heaters off at the end; 170: homing
    assert targets.max() == pytest.approx(228.5, abs=0.05)
    assert targets.min() == pytest.approx(211.0, abs=0.05)
    assert manifest.data["report"]["temperature_requested_c"] == pytest.approx([211.0, 228.5], abs=0.05)
    offset = offset_of(manifest)
    first_layer = [m for m in extrusions(program) if m.z == pytest.approx(program.layers[0])]
    x = np.array([(m.start[0] + m.end[0]) / 2 for m in first_layer]) - offset[0]
    e_per_mm = np.array([m.e / m.length for m in first_layer])
    soft, hard = e_per_mm[x < -25].mean(), e_per_mm[x > 25].mean()
    assert hard / soft == pytest.approx(1.351 / 0.747, rel=0.04)  # flow compensation follows the temperature


def test_modelled_temperature_within_the_reported_figures(bar):
    """A first-order nozzle simulated from the G-code alone (feed-rate time) matches the report."""
    manifest, program, _ = bar
    report = manifest.data["report"]["temperature_deviation"]
    resolved = wf.resolve(BAR, {"temperature", "flow_rate"}, "foaming-tpu")
    mids = np.array([[*(m.start + m.end) / 2, m.z - m.height / 2] for m in program.moves]) - offset_of(manifest)
    requested = wf.sample(resolved, mids, ["temperature"]).values["temperature"]
    body = np.array([m.e > 0 and m.kind in INSIDE for m in program.moves])
    deviation = np.abs(nozzle_at_moves(program) - requested)[body]
    weights = np.array([m.length for m in program.moves])[body]
    assert deviation.max() <= report["max_c"] + 0.3
    assert np.average(deviation, weights=weights) == pytest.approx(report["mean_c"], abs=0.3)
    outside = weights[deviation > 2.0].sum()
    assert outside == pytest.approx(report["mm_outside_2c"], rel=0.1, abs=20.0)


def test_layers_start_on_the_bed_and_step_by_the_layer_height(bar):
    _, program, _ = bar
    z = np.array(program.layers)
    assert z[0] == pytest.approx(0.25)
    assert np.allclose(np.diff(z), 0.2, atol=1e-3)


def test_the_same_design_compiles_for_inkjet_and_mex(tmp_path):
    design = wf.box((20, 8, 2)).with_attribute("shore_hardness", wf.linear(65, 85, (-8, 0, 0), (8, 0, 0)))
    inkjet = wf.compile(design, "inkjet", tmp_path / "ij", coarse=True, device="cpu", gcvf=False)
    mex = wf.compile(design, "mex", tmp_path / "part.gcode", workflow="foaming-tpu", coarse=True, device="cpu",
                     skirt_loops=0)
    assert inkjet.data["voxels"]["inside"] > 0
    requested = mex.data["report"]["temperature_requested_c"]
    assert requested[0] == pytest.approx(211.0, abs=0.05) and requested[1] == pytest.approx(228.5, abs=0.05)
    assert (tmp_path / "part.gcode").stat().st_size > 0


def test_folder_output_and_cancel_leave_nothing_partial(tmp_path):
    design = wf.box((20, 8, 2))
    manifest = wf.compile(design, "mex", tmp_path / "job", coarse=True, device="cpu")
    assert sorted(p.name for p in (tmp_path / "job").iterdir()) == ["manifest.json", "print.gcode", "report.json"]
    report = json.loads((tmp_path / "job" / "report.json").read_text())
    assert report["layers"] == manifest.data["report"]["layers"] == 1 + round((2 - 0.25) / 0.2)

    def interrupt(stage, fraction):
        if stage == "layers" and fraction > 0.3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        wf.compile(design, "mex", tmp_path / "cut.gcode", coarse=True, device="cpu", progress=interrupt)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["job"]


def test_gap_fill_where_the_second_perimeter_does_not_fit(tmp_path):
    """A 1.2 mm neck (depth 0.6 mm) takes the external perimeter but not perimeter 1 (0.675 mm deep)."""
    design = wf.box((30, 1.2, 3)) | wf.box((10, 10, 3)).translate((-15, 0, 0))
    out = tmp_path / "neck.gcode"
    manifest = wf.compile(design, "mex", out, device="cpu", pitch_fraction=0.5)
    program = read_gcode(out)
    gaps = [m for m in program.moves if m.kind == "Gap fill" and m.e > 0 and m.length > 0]
    assert gaps and all(m.width == pytest.approx(0.225) for m in gaps)
    x = np.array([(m.start[0] + m.end[0]) / 2 for m in gaps]) - offset_of(manifest)[0]
    assert x.min() > -10.5 and x.max() > 10  # along the neck, not in the square block
    centres = np.array([[*(m.start + m.end) / 2, m.z - m.height / 2] for m in gaps]) - offset_of(manifest)
    angles = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros(8)], axis=1) * (0.225 / 2)
    assert wf.sample(design, (centres[:, None, :] + ring[None]).reshape(-1, 3)).sdf.max() <= 0.0
    filament_area = np.pi * 1.75 ** 2 / 4
    for m in gaps:
        if m.length >= 0.3:
            section = (m.width - m.height) * m.height + np.pi * m.height ** 2 / 4
            assert m.e == pytest.approx(m.length * section / filament_area, rel=0.01)
