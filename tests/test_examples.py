"""Every example runs headless at a coarse size and compiles for the inkjet target."""

import runpy
import subprocess
import sys
from pathlib import Path

import pytest

import wfab as wf
from wfab.design_files import load_design

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("[0-9][0-9]_*.py"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_and_compiles(path, tmp_path):
    header = path.read_text().splitlines()[:4]
    assert any(line.startswith(("#", '"""')) for line in header), "examples start with a header saying what they show"
    if "__main__" in path.read_text():
        result = subprocess.run([sys.executable, str(path), "--coarse"], capture_output=True, text=True,
                                cwd=tmp_path, timeout=300)
        assert result.returncode == 0, result.stderr[-2000:]
    design = load_design(path)
    workflow = runpy.run_path(str(path)).get("workflow")  # an example may name its material system
    manifest = wf.compile(design, "inkjet", tmp_path / "out", coarse=True, device="cpu", gcvf=False,
                          workflow=workflow)
    assert (tmp_path / "out" / "manifest.json").exists() and manifest.data["voxels"]["inside"] > 0
