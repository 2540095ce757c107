"""What the output viewers read: G-code interpreted into extruding segments (layers, feature types,
temperature, flow, width), inkjet and raster stacks read back to the same layer colours, the design probe
giving wf.sample's values, and typed errors for unreadable input or a port already taken."""

import json
import socket

import numpy as np
import pytest

import wfab as wf
from wfab.cli import main
from wfab.compilers.base import compile_design
from wfab.errors import DesignError, VolumeReadError
from wfab.viewer.fields import DesignFields
from wfab.viewer.gcode import parse_line, read_gcode
from wfab.viewer.stack import read_stack

UNMARKED = """G90
M82
M104 S200
G92 E0
G1 Z0.3 F900
G1 X10 Y0 E1.0 ; first layer line
G1 X10 Y10 E2.0
G1 E1.2 ; retract
G0 X0 Y10
G1 E2.0 ; unretract
G1 X0 Y0 E3.0
G92 E0
G1 Z0.6
T1
M104 T1 S250
M221 T1 S90
G91
G1 X5 Y5 E0.5
G1 X-5 Y0 E0.25
"""


def test_parse_line_reads_words_and_comments():
    assert parse_line("G1 X1.5 Y-2 E.03 ; wall") == ("G1", {"X": 1.5, "Y": -2.0, "E": 0.03}, " wall")
    assert parse_line(";TYPE:Perimeter") == ("", {}, "TYPE:Perimeter")
    assert parse_line("g1 x2") == ("G1", {"X": 2.0}, None)


def test_unmarked_gcode_layers_by_height_absolute_and_relative(tmp_path):
    path = tmp_path / "p.gcode"
    path.write_text(UNMARKED)
    toolpath = read_gcode(path)
    assert toolpath.layer_z == [0.3, 0.6]
    assert toolpath.layer.tolist() == [0, 0, 0, 1, 1]  # the retraction and the travel are not segments
    np.testing.assert_allclose(toolpath.start[2], [0, 10, 0.3])  # after the unretract, from (0, 10)
    np.testing.assert_allclose(toolpath.end[2], [0, 0, 0.3])
    np.testing.assert_allclose(toolpath.end[3], [5, 5, 0.6])  # G91: relative to (0, 0)
    np.testing.assert_allclose(toolpath.end[4], [0, 5, 0.6])
    assert toolpath.temperature.tolist() == [200, 200, 200, 250, 250]  # T1 has its own temperature
    assert toolpath.flow.tolist() == [100, 100, 100, 90, 90]
    np.testing.assert_allclose(toolpath.extrusion, [0.1, 0.1, 0.1, 0.5 / np.hypot(5, 5), 0.05], rtol=1e-6)
    assert np.isnan(toolpath.width).all() and toolpath.features == [""]


def test_marked_gcode_types_widths_and_flow(tmp_path):
    path = tmp_path / "m.gcode"
    path.write_text("M83\n;LAYER_CHANGE\n;Z:0.2\n;TYPE:Perimeter\n;WIDTH:0.42\nG1 X1 Y0 E0.1\n"
                    ";TYPE:Solid infill\n;WIDTH:0.5\nG1 X1 Y1 E0.1\nG1 X0 Y1 E-0.5\n"
                    ";LAYER_CHANGE\n;Z:0.4\nM221 S120\nG1 X0 Y0 E0.1\n")
    toolpath = read_gcode(path)
    assert toolpath.layer_z == [0.2, 0.4] and toolpath.layer.tolist() == [0, 0, 1]
    assert toolpath.features == ["Perimeter", "Solid infill"]
    assert toolpath.feature.tolist() == [0, 1, 1]
    np.testing.assert_allclose(toolpath.width, [0.42, 0.5, 0.5])
    assert toolpath.flow.tolist() == [100, 100, 120]


def test_gcode_without_extrusion_and_missing_file_are_typed_errors(tmp_path):
    path = tmp_path / "travel.gcode"
    path.write_text("G28\nG0 X10 Y10\n")
    with pytest.raises(VolumeReadError, match="no extruding moves"):
        read_gcode(path)
    with pytest.raises(VolumeReadError, match="cannot read G-code"):
        read_gcode(tmp_path / "missing.gcode")


def graded_bar():
    bar = wf.box((24, 8, 2)).with_attribute("shore_hardness", wf.linear(45, 90, (-12, 0, 0), (12, 0, 0)))
    return bar


def test_raster_stack_reads_back_as_the_inkjet_slices(tmp_path):
    compile_design(graded_bar(), "inkjet", tmp_path / "ink", coarse=True)
    compile_design(graded_bar(), "raster", tmp_path / "ras", coarse=True)
    inkjet, raster = read_stack(tmp_path / "ink"), read_stack(tmp_path / "ras")
    assert raster.layers == raster.shape[2] > 2 and raster.target == "raster"
    assert inkjet.layers >= raster.layers  # inkjet stacks are padded with empty slices to a minimum count
    for k in (0, raster.layers // 2, raster.layers - 1):
        np.testing.assert_array_equal(inkjet.layer_rgba(k), raster.layer_rgba(k))
    assert (inkjet.layer_rgba(inkjet.layers - 1)[..., 3] == 0).all()  # padding: white, i.e. no material
    colours = {tuple(c) for c in np.unique(inkjet.layer_rgba(0).reshape(-1, 4), axis=0)}
    assert colours <= {tuple(m.rgba) for m in inkjet.materials} | {(0, 0, 0, 0)}
    assert [row["material"] for row in inkjet.fidelity_rows()] == [m.name for m in inkjet.materials]


def test_broken_stacks_are_typed_errors(tmp_path):
    with pytest.raises(VolumeReadError, match="no manifest.json"):
        read_stack(tmp_path)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(VolumeReadError, match="not a wfab stack manifest"):
        read_stack(tmp_path)
    grid = {"origin_mm": [0, 0, 0], "voxel_mm": [0.1, 0.1, 0.1], "shape_xyz": [4, 4, 1]}
    (tmp_path / "manifest.json").write_text(json.dumps({"grid": grid, "materials": [{"name": "vero"}]}))
    with pytest.raises(VolumeReadError, match="no layer images"):
        read_stack(tmp_path)
    (tmp_path / "slice_00000.png").write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    with pytest.raises(VolumeReadError, match="slice_00000.png"):
        read_stack(tmp_path).layer_rgba(0)


def test_probe_gives_wf_sample_values_with_realization_attributes():
    fields = DesignFields(graded_bar(), target="inkjet", device="cpu")
    assert [(e.name, e.role) for e in fields.entries] == [("shore_hardness", "design"),
                                                          ("volume_fractions", "realization")]
    assert "shore_hardness --" in fields.chain and "--> volume_fractions" in fields.chain
    probe = fields.probe((6.123456, 1, 0.5))
    assert probe.point == (6.1235, 1.0, 0.5)
    expected = wf.sample(fields.viewed, [probe.point], ["shore_hardness", "volume_fractions"])
    assert probe.values["shore_hardness:scalar"] == pytest.approx([float(expected.values["shore_hardness"][0])])
    assert probe.values["volume_fractions:fractions"] == pytest.approx(expected.values["volume_fractions"][0])
    outside = fields.probe((40, 0, 0))
    assert outside.sdf > 0 and outside.values["shore_hardness:scalar"] is None


def test_unknown_attribute_and_material_are_design_errors():
    fields = DesignFields(graded_bar(), target="inkjet", device="cpu")
    with pytest.raises(DesignError, match="no attribute 'stiffness'"):
        fields.entry("stiffness")
    from wfab.viewer.fields import scalar_column

    with pytest.raises(DesignError, match="tango"):
        scalar_column(np.zeros((1, 2)), fields.entry("volume_fractions"), "tango")


def test_port_in_use_is_one_line_error(tmp_path, capsys):
    path = tmp_path / "part.gcode"
    path.write_text("M83\nG1 X1 Y0 E0.1\n")
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["view", str(path), "--port", str(port)]) == 1
    error = capsys.readouterr().err
    assert "OutputError" in error and f"127.0.0.1:{port}" in error and "--port" in error
    assert len(error.strip().splitlines()) == 1
