"""IR identity, JSON round trip and the command line (no heavy kernels)."""

import json
import subprocess
import sys

import pytest

import wfab as wf
from wfab.design.ir import OPS, Node
from wfab.design_files import from_json, load_design, save_design, to_json


def sample_design():
    bar = wf.box((100, 30, 10)).with_attribute("shore_hardness", wf.linear(65.0, 85.0, (-38, 0, 0), (38, 0, 0)))
    tabs = wf.box((20, 20, 4)).translate((-60, 0, 0)).with_attribute("volume_fractions", wf.fractions(vero=1.0))
    glow = wf.sphere(10).with_attribute(
        "color_rgba", wf.lerp(wf.vec4(1, 0, 0, 1), wf.vec4(0, 0, 1, 1), wf.clamp((wf.X + 10) / 20, 0, 1)))
    return wf.union(bar, tabs, glow, k=0.5, resolvers={"volume_fractions": "max",
                                                      "shore_hardness": lambda a, b: wf.max(a, b) - 1})


def test_content_key_is_stable_and_value_sensitive():
    assert sample_design().key == sample_design().key
    assert wf.sphere(1).key != wf.sphere(2).key
    assert wf.sphere(1).node.structure_key == wf.sphere(2).node.structure_key
    assert wf.sphere(1).key != wf.box(1).key


def test_op_codes_are_append_only():
    assert OPS[:5] == ("sphere", "box", "rounded_box", "cylinder", "cone")
    with pytest.raises(wf.DesignError, match="unknown op code"):
        Node("teapot")


def test_json_round_trip_keeps_the_key(tmp_path):
    design = sample_design()
    path = save_design(design, tmp_path / "design.json")
    again = load_design(path)
    assert again.key == design.key
    assert from_json(json.loads(json.dumps(to_json(again)))).key == design.key


def test_tampered_json_is_refused(tmp_path):
    document = to_json(sample_design())
    document["nodes"][0]["params"] = [1234.0]
    with pytest.raises(wf.DesignFileError, match="content key does not match"):
        from_json(document)


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "wfab", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_info_sample_explain(tmp_path):
    path = tmp_path / "design.py"
    path.write_text("import wfab as wf\ndesign = wf.box((10, 4, 2)).with_attribute('shore_hardness', 60 + wf.X)\n")
    info = run_cli("info", str(path))
    assert info.returncode == 0 and "size [10.0, 4.0, 2.0]" in info.stdout and "shore_hardness:scalar" in info.stdout
    sampled = run_cli("sample", str(path), "--at", "2,0,0", "--at", "20,0,0")
    assert sampled.returncode == 0, sampled.stderr
    assert "shore_hardness: 62." in sampled.stdout and "undefined" in sampled.stdout
    explained = run_cli("explain", str(path), "--source")
    assert "@wp.kernel" in explained.stdout and "sample_grid" in explained.stdout
    assert "content key:" in explained.stdout and "design.py:2" in explained.stdout


def test_cli_errors_are_one_line_and_exit_1(tmp_path):
    result = run_cli("info", str(tmp_path / "nope.py"))
    assert result.returncode == 1
    assert result.stderr.strip().count("\n") == 0 and "DesignFileError" in result.stderr
    debug = run_cli("--debug", "info", str(tmp_path / "nope.py"))
    assert debug.returncode != 0 and "Traceback" in debug.stderr
