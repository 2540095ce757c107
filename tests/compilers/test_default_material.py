"""A geometry-only design prints in the printer profile's default material, and says so."""

import json
import subprocess
import sys

import numpy as np
from slice_reading import read_stack

import wfab as wf
from wfab.compilers.inkjet.printers import load_printer


def test_geometry_only_design_prints_in_the_default_material(tmp_path):
    manifest = wf.compile(wf.sphere(2.0), "inkjet", tmp_path / "s", coarse=True, device="cpu", gcvf=False)
    default = load_printer("j750").default_material
    assert [m["name"] for m in manifest.data["materials"]] == [default]
    assert any(default in note and "default" in note for note in manifest.data["notes"])
    _, labels = read_stack(tmp_path / "s")
    assert set(np.unique(labels)) == {0, 1} and (labels == 1).sum() == manifest.data["voxels"]["inside"]


def test_the_cli_states_the_default_material(tmp_path):
    design = tmp_path / "ball.py"
    design.write_text("import wfab as wf\ndesign = wf.sphere(2.0)\n")
    result = subprocess.run([sys.executable, "-m", "wfab", "compile", str(design), "--target", "inkjet", "-o",
                             str(tmp_path / "out"), "--coarse", "--quiet"], capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    assert "prints in VeroPureWhite" in result.stdout and "wall" in result.stdout
    assert json.loads((tmp_path / "out" / "manifest.json").read_text())["notes"]


def test_a_design_with_material_intent_has_no_note(tmp_path):
    part = wf.sphere(2.0).with_attribute("volume_fractions", wf.fractions(agilus30=1.0))
    manifest = wf.compile(part, "inkjet", tmp_path / "s", coarse=True, device="cpu", gcvf=False)
    assert manifest.data["notes"] == [] and manifest.data["materials"][0]["name"].startswith("Agilus")


def test_recompiling_a_single_file_output_needs_force(tmp_path):
    from wfab.errors import OutputError

    design = wf.box((6.0, 4.0, 0.6))
    out = tmp_path / "part.gcode"
    wf.compile(design, "mex", out, device="cpu")
    first = out.read_bytes()
    try:
        wf.compile(design, "mex", out, device="cpu")
    except OutputError as error:
        assert "--force" in str(error)
    else:
        raise AssertionError("replacing without --force must fail")
    wf.compile(design, "mex", out, device="cpu", force=True)
    assert out.read_bytes() == first
    foreign = tmp_path / "notes.gcode"
    foreign.write_text("G28\n")
    try:
        wf.compile(design, "mex", foreign, device="cpu", force=True)
    except OutputError as error:
        assert "did not write" in str(error)
    else:
        raise AssertionError("a file wfab did not write is never replaced")
    assert foreign.read_text() == "G28\n"
