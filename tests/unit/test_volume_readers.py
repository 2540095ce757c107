"""Volume readers against the packaged real data and synthetic files with known analytic content."""

from __future__ import annotations

import os
import shutil
import subprocess

import nibabel
import numpy as np
import pydicom
import pytest
from pydicom.data import get_testdata_file
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import CTImageStorage, ExplicitVRLittleEndian, generate_uid

from wfab.sampled.volumes import (
    read_dicom,
    read_image_stack,
    read_nifti,
    read_npy,
    read_nvdb,
    read_vdb,
    read_volume,
    signed_distance_from_threshold,
    volume_from_array,
)

NIBABEL_DATA = os.path.join(os.path.dirname(nibabel.__file__), "tests", "data")
WARP_ASSETS = os.path.join(os.path.dirname(__import__("warp").__file__), "examples", "assets")
ROCKS = os.path.join(WARP_ASSETS, "rocks.nvdb")


def hu_field(world: np.ndarray) -> np.ndarray:
    """The analytic radiodensity the synthetic series encodes (HU at world mm)."""
    return 2.0 * world[..., 0] - 3.0 * world[..., 1] + 5.0 * world[..., 2] + 100.0


def tilted_frame() -> np.ndarray:
    """A rotation whose columns are the row, column and normal directions of the synthetic slices."""
    axis = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
    angle = np.radians(25.0)
    cross = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross


def ct_dataset(rows: int, cols: int, frames: int, series: str) -> Dataset:
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID, meta.MediaStorageSOPInstanceUID = CTImageStorage, generate_uid()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID, ds.SOPInstanceUID = CTImageStorage, meta.MediaStorageSOPInstanceUID
    ds.Modality, ds.SeriesInstanceUID, ds.StudyInstanceUID = "CT", series, "1.2.3"
    ds.Rows, ds.Columns, ds.SamplesPerPixel, ds.PhotometricInterpretation = rows, cols, 1, "MONOCHROME2"
    ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 1
    if frames > 1:
        ds.NumberOfFrames = frames
    return ds


def encode(world: np.ndarray, slope: float, intercept: float) -> np.ndarray:
    return np.round((hu_field(world) - intercept) / slope).astype(np.int16)


def plane_world(origin, rotation, spacing_rc, rows, cols) -> np.ndarray:
    j, i = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    along_row = i[..., None] * spacing_rc[1] * rotation[:, 0]
    return origin + along_row + j[..., None] * spacing_rc[0] * rotation[:, 1]


def write_series(folder, count=7, rows=6, cols=5, series="1.2.3.4", step=1.5, seed=0,
                 prefix="img"):
    """A tilted CT series, files named and written in shuffled order, SliceThickness deliberately wrong."""
    rotation, origin, spacing = tilted_frame(), np.array([-20.0, 10.0, 40.0]), (0.8, 0.6)
    order = np.random.default_rng(seed).permutation(count)
    for file_number, k in enumerate(order):
        ds = ct_dataset(rows, cols, 1, series)
        position = origin + k * step * rotation[:, 2]
        slope, intercept = (0.5, -1024.0) if k % 2 else (1.0, -1000.0)
        ds.ImagePositionPatient = [float(v) for v in position]
        ds.ImageOrientationPatient = [float(v) for v in np.concatenate([rotation[:, 0], rotation[:, 1]])]
        ds.PixelSpacing, ds.SliceThickness = list(spacing), 5.0
        ds.RescaleSlope, ds.RescaleIntercept = slope, intercept
        plane = plane_world(position, rotation, spacing, rows, cols)
        ds.PixelData = encode(plane, slope, intercept).tobytes()
        ds.save_as(folder / f"{prefix}_{file_number:03d}.dcm", enforce_file_format=True)
    return rotation, origin, spacing


def assert_encodes_field(volume, tolerance=0.51):
    nz, ny, nx = volume.shape_zyx
    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    world = volume.index_to_world(np.stack([i, j, k], axis=-1))
    np.testing.assert_allclose(volume.data, hu_field(world), atol=tolerance)


def test_ct_small_rescale_and_geometry():
    path = get_testdata_file("CT_small.dcm")
    raw = pydicom.dcmread(path).pixel_array
    volume = read_dicom(path)
    assert volume.shape_zyx == (1, 128, 128) and volume.units == "HU" and volume.name == "radiodensity"
    np.testing.assert_array_equal(volume.data[0], raw.astype(np.float32) - 1024.0)
    np.testing.assert_allclose(volume.affine[:3, 3], [-158.135803, -179.035797, -75.699997])
    np.testing.assert_allclose(volume.spacing_xyz[:2], [0.661468, 0.661468])


def test_rtdose_multiframe_offsets():
    path = get_testdata_file("rtdose.dcm")
    dataset = pydicom.dcmread(path)
    volume = read_dicom(path)
    assert volume.shape_zyx == (15, 10, 10) and volume.name == "dose"
    np.testing.assert_allclose(volume.data, dataset.pixel_array * float(dataset.DoseGridScaling), rtol=1e-6)
    world = volume.index_to_world(np.array([[2, 3, 4]]))[0]
    np.testing.assert_allclose(world, [189.43125 + 20, 199.43125 + 30, -761.87 + 4 * 5.0])


def test_synthetic_tilted_series_matches_field(tmp_path):
    rotation, origin, spacing = write_series(tmp_path)
    volume = read_dicom(tmp_path)
    assert volume.shape_zyx == (7, 6, 5)
    np.testing.assert_allclose(volume.affine[:3, 3], origin, atol=1e-5)
    np.testing.assert_allclose(volume.affine[:3, 2], 1.5 * rotation[:, 2], atol=1e-5)  # not SliceThickness
    assert_encodes_field(volume)
    files = sorted(tmp_path.iterdir(), reverse=True)
    assert_encodes_field(read_dicom(files))


def test_enhanced_multiframe_frames_sorted(tmp_path):
    rotation, rows, cols, count, spacing = tilted_frame(), 4, 3, 5, (0.7, 0.9)
    origin, order = np.array([5.0, -3.0, 12.0]), [3, 0, 4, 1, 2]
    ds = ct_dataset(rows, cols, count, "9.8.7")
    shared = Dataset()
    orientation, measures, scaling = Dataset(), Dataset(), Dataset()
    orientation.ImageOrientationPatient = [float(v) for v in np.concatenate([rotation[:, 0], rotation[:, 1]])]
    measures.PixelSpacing, measures.SliceThickness = list(spacing), 9.0
    scaling.RescaleSlope, scaling.RescaleIntercept, scaling.RescaleType = 0.25, -500.0, "HU"
    shared.PlaneOrientationSequence, shared.PixelMeasuresSequence = [orientation], [measures]
    shared.PixelValueTransformationSequence = [scaling]
    ds.SharedFunctionalGroupsSequence, per_frame, pixels = [shared], [], []
    for k in order:
        item, position = Dataset(), Dataset()
        position.ImagePositionPatient = [float(v) for v in origin + k * 2.0 * rotation[:, 2]]
        item.PlanePositionSequence = [position]
        per_frame.append(item)
        pixels.append(encode(plane_world(origin + k * 2.0 * rotation[:, 2], rotation, spacing, rows, cols),
                             0.25, -500.0))
    ds.PerFrameFunctionalGroupsSequence = per_frame
    ds.PixelData = np.stack(pixels).tobytes()
    ds.save_as(tmp_path / "enhanced.dcm", enforce_file_format=True)
    volume = read_dicom(tmp_path / "enhanced.dcm")
    assert volume.shape_zyx == (5, 4, 3)
    assert_encodes_field(volume, tolerance=0.13)


def test_series_uid_selects_one_of_mixed(tmp_path):
    write_series(tmp_path, series="1.1", count=4)
    write_series(tmp_path, series="1.2", count=3, seed=1, prefix="other")
    (tmp_path / "notes.txt").write_text("not dicom")  # skipped in a folder
    volume = read_dicom(tmp_path, series_uid="1.2")
    assert volume.metadata["series_uid"] == "1.2" and volume.shape_zyx == (3, 6, 5)
    assert_encodes_field(volume)


def test_nifti_anatomical_affine():
    path = os.path.join(NIBABEL_DATA, "anatomical.nii")
    image = nibabel.load(path)
    volume = read_nifti(path)
    assert volume.shape_zyx == (25, 41, 33)
    np.testing.assert_array_equal(volume.affine, image.affine)
    assert volume.data[7, 5, 3] == np.asarray(image.dataobj)[3, 5, 7]


def test_nifti_4d_volume_or_vector():
    path = os.path.join(NIBABEL_DATA, "example4d.nii.gz")
    raw = np.asarray(nibabel.load(path).dataobj, dtype=np.float32)
    one = read_nifti(path, volume_index=1)
    vector = read_volume(path, as_vector=True)
    assert one.shape_zyx == raw.shape[2::-1] and vector.channels == raw.shape[3]
    np.testing.assert_array_equal(one.data, raw[..., 1].transpose(2, 1, 0))
    np.testing.assert_array_equal(vector.data[..., 1], one.data)


def test_nvdb_rocks_transform_and_samples():
    grid = read_nvdb(ROCKS, device="cpu")
    assert grid.name == "surface" and grid.value_type == "float"
    np.testing.assert_allclose(np.diag(grid.index_to_world)[:3], [0.2, 0.2, 0.2], rtol=1e-6)
    dense = grid.to_volume_data()
    rng = np.random.default_rng(3)
    ijk = rng.integers(0, np.array(dense.shape_zyx[::-1]), size=(200, 3))
    values = grid.sample_world(dense.index_to_world(ijk), linear=False)
    np.testing.assert_array_equal(values, dense.data[ijk[:, 2], ijk[:, 1], ijk[:, 0]])
    assert dense.data.min() < 0 < dense.data.max()  # a level set: inside and outside


@pytest.mark.skipif(shutil.which("vdb_tool") is None, reason="vdb_tool (libopenvdb-tools) not installed")
def test_vdb_conversion_matches_nvdb_and_selects_grids(tmp_path):
    subprocess.run(["vdb_tool", "-quiet", "-read", ROCKS, "-write", str(tmp_path / "rocks.vdb")], check=True)
    original, converted = read_nvdb(ROCKS), read_vdb(tmp_path / "rocks.vdb")
    points = np.random.default_rng(4).uniform(*original.world_bounds(), size=(500, 3))
    np.testing.assert_allclose(converted.sample_world(points), original.sample_world(points), atol=1e-6)
    subprocess.run(["vdb_tool", "-quiet", "-sphere", "voxel=0.5", "radius=5", "name=ball", "-sphere",
                    "voxel=0.25", "radius=3", "center=(10,0,0)", "name=small", "-write",
                    str(tmp_path / "two.vdb")], check=True)
    small = read_vdb(tmp_path / "two.vdb", grid="small")
    assert set(small.grid_names) == {"ball", "small"}
    np.testing.assert_allclose(small.sample_world(np.array([[13.0, 0, 0], [10.0, 2.5, 0]])), [0.0, -0.5],
                               atol=1e-5)


def test_nvdb_two_segments_select_by_position(tmp_path):
    torus = os.path.join(os.path.dirname(WARP_ASSETS), "..", "tests", "assets", "torus.nvdb")
    combined = tmp_path / "two.nvdb"
    combined.write_bytes(open(ROCKS, "rb").read() + open(torus, "rb").read())  # NanoVDB segments concatenate
    second, alone = read_nvdb(combined, grid=1), read_nvdb(torus)
    assert second.grid_names == ("surface", "surface")
    np.testing.assert_allclose(second.index_to_world, alone.index_to_world)
    points = np.random.default_rng(7).uniform(*alone.world_bounds(), size=(100, 3))
    np.testing.assert_array_equal(second.sample_world(points), alone.sample_world(points))


def test_image_stack_natural_order_and_pitch(tmp_path):
    import OpenImageIO as oiio

    expected = np.arange(12 * 4 * 5, dtype=np.uint16).reshape(12, 4, 5) * 7
    for k in np.random.default_rng(5).permutation(12):
        out = oiio.ImageOutput.create(str(tmp_path / f"slice_{k}.tif"))
        out.open(str(tmp_path / f"slice_{k}.tif"), oiio.ImageSpec(5, 4, 1, "uint16"))
        out.write_image(expected[k][:, :, None])
        out.close()
    volume = read_image_stack(tmp_path, spacing_xyz=(0.1, 0.2, 0.05), origin_xyz=(1, 2, 3))
    np.testing.assert_array_equal(volume.data, expected)
    np.testing.assert_allclose(volume.index_to_world(np.array([[4, 3, 11]]))[0], [1.4, 2.6, 3.55])


def test_npy_and_array_bounds(tmp_path):
    array = np.random.default_rng(6).random((3, 4, 5)).astype(np.float32)
    np.save(tmp_path / "a.npy", array)
    volume = read_npy(tmp_path / "a.npy", spacing_xyz=(1.0, 2.0, 3.0), origin_xyz=(10, 0, 0))
    np.testing.assert_array_equal(volume.data, array)
    lower, upper = volume.world_bounds()
    np.testing.assert_allclose(lower, [9.5, -1.0, -1.5])
    np.testing.assert_allclose(upper, [14.5, 7.0, 7.5])
    np.testing.assert_allclose(volume.world_to_index_matrix() @ volume.affine, np.eye(4), atol=1e-12)


def sphere_grid(field, spacing=(0.5, 0.6, 0.7), shape_xyz=(60, 50, 44)):
    axes = [np.arange(n) * h - n * h / 2 for n, h in zip(shape_xyz, spacing, strict=True)]
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    radius = np.sqrt(x * x + y * y + z * z)
    origin = [a[0] for a in axes]
    return volume_from_array(field(radius), spacing, origin), radius


@pytest.mark.parametrize("field, level", [(lambda r: 9.0 - r, 0.0),
                                          (lambda r: np.exp(-(r / 10.0) ** 2), np.exp(-0.81))])
def test_threshold_sdf_of_sampled_sphere(field, level):
    volume, radius = sphere_grid(field)
    sdf = signed_distance_from_threshold(volume, level)
    truth = radius - 9.0
    near = np.abs(truth) < 1.0
    assert sdf.units == "mm" and sdf.data.shape == volume.data.shape
    assert np.abs(sdf.data - truth)[near].max() < 0.05  # sub-voxel near the surface (pitch 0.5-0.7 mm)
    assert np.abs(sdf.data - truth).max() < 0.6 * 0.7  # under about half a voxel everywhere
    assert np.all(np.sign(sdf.data[np.abs(truth) > 0.05]) == np.sign(truth[np.abs(truth) > 0.05]))
