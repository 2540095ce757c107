"""User mistakes with sampled data: typed errors that name the file, grid or node."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
import warp as wp
from pydicom.data import get_testdata_file

import wfab as wf
from wfab.design.ir import Node
from wfab.errors import AttributeTypeError, DesignError, VolumeReadError
from wfab.sampled import sources as sampled

ROCKS = os.path.join(os.path.dirname(wp.__file__), "examples", "assets", "rocks.nvdb")


def test_truncated_nanovdb_names_the_file(tmp_path):
    path = tmp_path / "cut.nvdb"
    path.write_bytes(open(ROCKS, "rb").read()[:5000])
    with pytest.raises(VolumeReadError, match="truncated") as error:
        sampled.volume(path)
    assert str(path) in str(error.value)


def test_corrupt_dicom_names_the_file(tmp_path):
    path = tmp_path / "broken.dcm"
    path.write_bytes(open(get_testdata_file("CT_small.dcm"), "rb").read()[:3000])
    with pytest.raises(VolumeReadError) as error:
        sampled.volume(path)
    assert "broken.dcm" in str(error.value)


def test_corrupt_mesh_names_the_file(tmp_path):
    path = tmp_path / "part.stl"
    path.write_bytes(b"solid part\n facet normal 0 0 1\n outer loop\n vertex 0 0")
    with pytest.raises(VolumeReadError) as error:
        sampled.mesh(path)
    assert "part.stl" in str(error.value)


def test_unknown_grid_lists_the_grids():
    with pytest.raises(VolumeReadError, match="no grid named 'density'") as error:
        sampled.volume(ROCKS, attribute={"density": "density"})
    assert "surface" in str(error.value) and "rocks.nvdb" in str(error.value)


@pytest.mark.skipif(shutil.which("vdb_tool") is not None, reason="vdb_tool is installed")
def test_missing_vdb_tool_names_the_package(tmp_path):
    path = tmp_path / "smoke.vdb"
    path.write_bytes(b"\x20BDV")
    with pytest.raises(wf.errors.MissingDependencyError, match="libopenvdb-tools"):
        sampled.volume(path)


def test_image_folder_needs_spacing(tmp_path):
    from PIL import Image

    Image.fromarray(np.zeros((4, 4), np.uint8)).save(tmp_path / "slice_0.png")
    with pytest.raises(DesignError, match="voxel pitch"):
        sampled.volume(tmp_path)


def test_bad_outside_policy_and_channel_mismatch():
    with pytest.raises(DesignError, match="outside policy"):
        sampled.volume(np.zeros((2, 2, 2)), attribute="density", outside="wrap")
    with pytest.raises(AttributeTypeError, match="radiodensity"):
        sampled.volume(np.zeros((2, 2, 2, 3)), attribute="radiodensity")


def test_threshold_errors():
    colour = sampled.volume(np.zeros((2, 2, 2, 4)), attribute="color_rgba")
    with pytest.raises(AttributeTypeError, match="scalar"):
        colour.threshold(0.5)
    flat = sampled.volume(np.zeros((3, 3, 3)), attribute="density")
    with pytest.raises(DesignError, match="level"):
        flat.threshold(0.5)
    with pytest.raises(DesignError, match="no sampled attribute"):
        sampled.threshold(wf.box(3), 0.0)


def test_data_not_loaded_in_this_process_is_named():
    node = Node("sampled", ("dense", 1, "scalar", (), "undefined", "feedfacefeedfacefeedface"), (0.0,) * 13)
    design = wf.box(5).with_attribute("density", wf.Field(node))
    with pytest.raises(DesignError, match="not loaded in this process"):
        wf.sample(design, [[0.0, 0.0, 0.0]], ["density"], device="cpu")
