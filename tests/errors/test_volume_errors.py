"""One test per user mistake with volumes and meshes: the error class and a fragment of its message."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
import trimesh
from pydicom.data import get_testdata_file

from wfab.errors import DesignError, MissingDependencyError, VolumeReadError
from wfab.kernels.mesh_sdf import MeshSdf
from wfab.sampled.volumes import (
    read_dicom,
    read_image_stack,
    read_mesh,
    read_nifti,
    read_npy,
    read_nvdb,
    read_vdb,
    read_volume,
    signed_distance_from_threshold,
    volume_from_array,
)
from wfab.sampled.volumes import vdb as vdb_module

ROCKS = os.path.join(os.path.dirname(__import__("warp").__file__), "examples", "assets", "rocks.nvdb")
NIFTI = os.path.join(os.path.dirname(__import__("nibabel").__file__), "tests", "data", "example4d.nii.gz")


def truncated_copy(source, target, fraction=0.5):
    data = open(source, "rb").read()
    target.write_bytes(data[: int(len(data) * fraction)])
    return target


def test_truncated_dicom_names_file():
    path = get_testdata_file("MR_truncated.dcm")
    with pytest.raises(VolumeReadError, match="truncated") as error:
        read_dicom(path)
    assert "MR_truncated.dcm" in str(error.value)


def test_garbage_dicom_names_file(tmp_path):
    (tmp_path / "x.dcm").write_bytes(b"\x00" * 10)
    with pytest.raises(VolumeReadError, match=r"x\.dcm"):
        read_dicom(tmp_path / "x.dcm")


def test_mixed_series_in_folder(tmp_path):
    for name, uid in (("a.dcm", "1.1"), ("b.dcm", "1.2")):
        shutil.copy(get_testdata_file("CT_small.dcm"), tmp_path / name)
        import pydicom

        ds = pydicom.dcmread(tmp_path / name)
        ds.SeriesInstanceUID = uid
        ds.save_as(tmp_path / name)
    with pytest.raises(VolumeReadError, match="mix 2 DICOM series") as error:
        read_dicom(tmp_path)
    assert "series_uid" in str(error.value)


def test_truncated_nifti(tmp_path):
    with pytest.raises(VolumeReadError, match="NIfTI"):
        read_nifti(truncated_copy(NIFTI, tmp_path / "cut.nii.gz"))


def test_4d_nifti_without_choice():
    with pytest.raises(VolumeReadError, match="volume_index"):
        read_nifti(NIFTI)


def test_truncated_nvdb(tmp_path):
    with pytest.raises(VolumeReadError, match="truncated") as error:
        read_nvdb(truncated_copy(ROCKS, tmp_path / "cut.nvdb"))
    assert "cut.nvdb" in str(error.value)


def test_not_nanovdb(tmp_path):
    (tmp_path / "fake.nvdb").write_bytes(b"hello world, not a grid" * 4)
    with pytest.raises(VolumeReadError, match="not a NanoVDB"):
        read_nvdb(tmp_path / "fake.nvdb")


def test_unknown_grid_lists_names():
    with pytest.raises(VolumeReadError, match=r"no grid named 'density'; grids: \['surface'\]"):
        read_nvdb(ROCKS, grid="density")


def test_vdb_without_vdb_tool(tmp_path, monkeypatch):
    monkeypatch.setattr(vdb_module.shutil, "which", lambda name: None)
    (tmp_path / "a.vdb").write_bytes(b"x")
    with pytest.raises(MissingDependencyError, match="libopenvdb-tools"):
        read_vdb(tmp_path / "a.vdb")


@pytest.mark.skipif(shutil.which("vdb_tool") is None, reason="vdb_tool not installed")
def test_corrupt_vdb(tmp_path):
    (tmp_path / "bad.vdb").write_bytes(b"\x20\x42\x44\x56" + b"\x00" * 64)
    with pytest.raises(VolumeReadError, match="bad.vdb"):
        read_vdb(tmp_path / "bad.vdb")


def test_corrupt_slice_image(tmp_path):
    (tmp_path / "s1.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"junk" * 8)
    with pytest.raises(VolumeReadError, match="s1.png"):
        read_image_stack(tmp_path, spacing_xyz=0.1)


def test_bad_spacing():
    with pytest.raises(VolumeReadError, match="spacing"):
        volume_from_array(np.zeros((2, 2, 2)), spacing_xyz=(0.1, 0.0, 0.1))


def test_pickled_npy_refused(tmp_path):
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(VolumeReadError, match="obj.npy"):
        read_npy(tmp_path / "obj.npy")


def test_unknown_volume_suffix(tmp_path):
    with pytest.raises(VolumeReadError, match="unsupported volume format"):
        read_volume(tmp_path / "a.xyz")


def test_threshold_outside_data_range():
    with pytest.raises(DesignError, match="puts no voxel inside"):
        signed_distance_from_threshold(volume_from_array(np.zeros((3, 3, 3))), level=1.0)


@pytest.mark.parametrize("suffix", ["stl", "ply", "glb"])
def test_truncated_mesh_names_file(tmp_path, suffix):
    trimesh.creation.icosphere(2).export(tmp_path / f"ball.{suffix}")
    cut = truncated_copy(tmp_path / f"ball.{suffix}", tmp_path / f"cut.{suffix}")
    with pytest.raises(VolumeReadError, match=f"cut.{suffix}"):
        read_mesh(cut)


def test_mesh_without_colour():
    box = trimesh.creation.box()
    from wfab.sampled.volumes import mesh_from_arrays

    with pytest.raises(VolumeReadError, match="no vertex colours"):
        MeshSdf(mesh_from_arrays(box.vertices, box.faces), device="cpu").surface_color(np.zeros((1, 3)))
