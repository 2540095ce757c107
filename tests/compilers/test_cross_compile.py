"""Cross-compilation acceptance: the paper's calibration bar and the dog-bone compile unchanged to inkjet
through the resolver; slices read back follow the calibrated fit."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
from slice_reading import read_stack

import wfab as wf
from wfab.translation.calibration import j750_shore_to_fractions

ROOT = Path(__file__).resolve().parents[2]


def load_example(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.design


def test_calibration_bar_vero_profile_follows_the_fit(tmp_path):
    design = load_example("10_calibration_bar")
    manifest = wf.compile(design, "inkjet", tmp_path / "bar", coarse=True, device="cpu", seed=1).to_dict()
    assert [m["name"] for m in manifest["materials"]] == ["Agilus30Clear", "VeroPureWhite"]
    manifest, labels = read_stack(tmp_path / "bar")
    nx, ny, nz = manifest["grid"]["shape_xyz"]
    x = manifest["grid"]["origin_mm"][0] + (np.arange(nx) + 0.5) * manifest["grid"]["voxel_mm"][0]
    shore = 65 + 20 * np.clip((x + 38) / 76, 0, 1)
    _, expected_vero, _ = j750_shore_to_fractions(shore)
    realised = (labels[:nz] == 2).mean(axis=(0, 1))
    sigma = np.sqrt(expected_vero * (1 - expected_vero) / (ny * nz))
    assert np.all(np.abs(realised - expected_vero) < 5 * sigma + 1e-3)
    fit = manifest["fidelity"]["materials"]["VeroPureWhite"]
    assert abs(fit["realised_fraction"] - fit["requested_fraction"]) < 2e-3


def test_dog_bone_resolves_region_wise_and_compiles(tmp_path):
    design = load_example("11_dog_bone")
    manifest = wf.compile(design, "inkjet", tmp_path / "bone", coarse=True, device="cpu").to_dict()
    assert [m["name"] for m in manifest["materials"]] == ["Agilus30Clear", "Liquid", "VeroPureWhite"]
    manifest, labels = read_stack(tmp_path / "bone")
    nx, ny, nz = manifest["grid"]["shape_xyz"]
    x = manifest["grid"]["origin_mm"][0] + (np.arange(nx) + 0.5) * manifest["grid"]["voxel_mm"][0]
    layer = labels[nz // 2]
    tab = layer[:, x < -35]
    gauge = layer[:, np.abs(x) < 20]
    assert np.all(tab[tab > 0] == 3)  # authored rigid tabs stay Vero
    inside = gauge[gauge > 0]
    soft, liquid, rigid = ((inside == label).mean() for label in (1, 2, 3))
    assert abs(soft - 0.516) < 0.05 and abs(rigid - 0.294) < 0.05 and abs(liquid - 0.190) < 0.05


def test_explain_prints_the_chain():
    result = subprocess.run([sys.executable, "-m", "wfab", "explain", str(ROOT / "examples" / "10_calibration_bar.py"),
                             "--target", "inkjet"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "shore_hardness --j750_shore@1--> volume_fractions(agilus30, vero)" in result.stdout
