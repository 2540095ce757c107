"""User mistakes with the slicer-project targets: each raises its typed error naming what and where, and
leaves no project file behind."""

from __future__ import annotations

import subprocess
import sys

import pytest

import wfab as wf
from wfab.errors import MissingDependencyError, OutputError, PlanError, ResolutionError

BAR = wf.box((40, 20, 6)).with_attribute("infill_density", wf.linear(15, 45, (-20, 0, 0), (20, 0, 0)))


def compile_bar(tmp_path, design=BAR, name="part.3mf", **options):
    options.setdefault("coarse", True)
    return wf.compile(design, "prusaslicer", tmp_path / name, device="cpu", **options)


@pytest.mark.parametrize(("options", "match"), [
    ({"regions": 0}, "regions must be a whole number from 1 to 64, got 0"),
    ({"regions": 2.5}, "regions must be a whole number"),
    ({"setting": "speed"}, "unknown slicer setting 'speed'"),
    ({"binning": "log"}, "unknown binning 'log'"),
    ({"dither": "floyd"}, "unknown dither 'floyd'"),
    ({"profile": "ender9"}, "no built-in slicer profile named 'ender9'"),
    ({"setting": "perimeters"}, "the perimeters setting needs the attribute that drives it"),
    ({"voxel": 1.0}, "give either voxel or coarse, not both"),
    ({"layers": 3}, r"unknown option\(s\) \['layers'\] for target 'prusaslicer'"),
])
def test_bad_options(tmp_path, options, match):
    with pytest.raises(PlanError, match=match):
        compile_bar(tmp_path, **options)
    assert list(tmp_path.iterdir()) == []


def test_output_must_be_a_3mf_file(tmp_path):
    with pytest.raises(PlanError, match=r"a slicer project is one \.3mf file, got 'part.gcode'"):
        compile_bar(tmp_path, name="part.gcode")


def test_existing_output_is_not_replaced(tmp_path):
    (tmp_path / "part.3mf").write_text("mine")
    with pytest.raises(OutputError, match="existing file that wfab did not write"):
        compile_bar(tmp_path)
    assert (tmp_path / "part.3mf").read_text() == "mine"


def test_bad_filament_colour(tmp_path):
    design = wf.box((20, 20, 4)).with_attribute("color_rgb", wf.vec3(1.0, 0.5, 0.0))
    with pytest.raises(PlanError, match="filament colour 'orange' is not #rrggbb"):
        compile_bar(tmp_path, design=design, filaments=("#FF0000", "orange"))
    with pytest.raises(PlanError, match="colour mode needs 1 to 8 filaments, got 9"):
        compile_bar(tmp_path, design=design, filaments=("#FF0000",) * 9)


def test_malformed_profile_file(tmp_path):
    profile = tmp_path / "mine.ini"
    profile.write_text("layer_height = 0.2\nthis is not a setting\n")
    with pytest.raises(PlanError, match="line 2 is not 'key = value'") as error:
        compile_bar(tmp_path, profile=str(profile))
    assert str(profile) in str(error.value)


def test_design_larger_than_the_bed(tmp_path):
    big = wf.box((300, 20, 6)).with_attribute("infill_density", wf.constant(20.0))
    with pytest.raises(PlanError, match=r"does not fit the profile mk3s build volume .*over in x by 50\.00 mm"):
        compile_bar(tmp_path, design=big)


def test_field_missing_on_part_of_the_body(tmp_path):
    partial = wf.union(BAR, wf.box((10, 10, 6)).translate((30, 0, 0)))
    with pytest.raises(ResolutionError, match=r"provides infill_density.*region box#.*test_slicer_errors\.py"):
        compile_bar(tmp_path, design=partial, setting="fill_density")
    assert list(tmp_path.iterdir()) == []


def test_temperature_without_a_translation(tmp_path):
    plain = wf.box((20, 20, 4))
    with pytest.raises(ResolutionError, match="temperature"):
        compile_bar(tmp_path, design=plain)


def test_colour_field_for_a_scalar_setting(tmp_path):
    with pytest.raises(PlanError, match="the slicer field 'color_rgba' must be a scalar attribute"):
        compile_bar(tmp_path, setting="fill_density", field="color_rgba")


def test_missing_scikit_image_names_the_extra(monkeypatch):
    from wfab.compilers.slicer import meshing

    monkeypatch.setitem(sys.modules, "skimage.measure", None)
    with pytest.raises(MissingDependencyError, match="scikit-image") as error:
        meshing.marching_cubes()
    assert "wfab[slicer]" in str(error.value)


def test_cli_prints_one_line_and_exits_1(tmp_path):
    design = tmp_path / "design.py"
    design.write_text("import wfab as wf\ndesign = wf.box((20, 20, 4)).with_attribute('infill_density', "
                      "wf.constant(20.0))\n")
    result = subprocess.run([sys.executable, "-m", "wfab", "compile", str(design), "--target", "prusaslicer",
                             "-o", str(tmp_path / "part.3mf"), "--coarse", "--quiet", "--set", "regions=0"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "regions must be a whole number" in lines[0]
    assert not (tmp_path / "part.3mf").exists()
