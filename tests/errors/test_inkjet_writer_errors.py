"""User mistakes around the inkjet writers: each raises its typed error with a useful message."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from wfab.compilers.inkjet.gcvf import write_gcvf
from wfab.compilers.inkjet.printers import load_printer, validate_voxel
from wfab.compilers.shared.materials import Material, MaterialLibrary, palette_for
from wfab.compilers.shared.png_stack import SliceStackWriter, pick_compressor
from wfab.compilers.shared.preflight import check_free_space
from wfab.compilers.staging import staged_output
from wfab.errors import OutputError, PlanError

PALETTE = np.array([[255, 255, 255, 255], [0, 90, 158, 255]], dtype=np.uint8)


@pytest.fixture
def j750():
    return load_printer("j750")


def test_unknown_printer():
    with pytest.raises(PlanError, match="unknown printer 'j760'.*j750"):
        load_printer("j760")


def test_malformed_printer_file(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"name": "X", "dpi": [600]}')
    with pytest.raises(PlanError, match="malformed printer profile"):
        load_printer(path)
    path.write_text("{not json")
    with pytest.raises(PlanError, match="not valid JSON"):
        load_printer(path)


def test_unknown_mode(j750):
    with pytest.raises(PlanError, match="unknown print mode 'draft'.*high-quality"):
        j750.mode("draft")


@pytest.mark.parametrize(("voxel", "axis", "ratio"),
                         [((0.02, 0.0847, 0.027), "x", "0.472"), ((0.0423, 0.12, 0.027), "y", "1.417"),
                          ((0.0423, 0.0847, 0.04), "z", "1.481")])
def test_voxel_not_on_printer_grid(j750, voxel, axis, ratio):
    with pytest.raises(PlanError, match=f"along {axis}.*ratio {ratio}") as caught:
        validate_voxel(j750, voxel)
    assert caught.value.where == f"voxel_mm[{axis}]" and "mm" in caught.value.hint


def test_unknown_material_suggests_close_names(j750):
    with pytest.raises(PlanError, match="unknown material 'VeroCyann'.*VeroCyan"):
        palette_for(["VeroCyann"], j750)


def test_too_many_materials(j750):
    names = ["VeroCyan", "VeroMgnt", "VeroYellow", "VeroBlack", "VeroPureWhite", "VeroClear", "agilus30"]
    with pytest.raises(PlanError, match="7 materials.*at most 6"):
        palette_for(names, j750)
    with pytest.raises(PlanError, match="4 materials.*high-speed.*at most 3"):
        palette_for(names[:4], j750, "high-speed")


def test_shared_slice_colour(j750):
    library = MaterialLibrary.builtin()
    library.add(Material("FakeCyan", "rigid", "fake", (0, 90, 158, 255)))
    with pytest.raises(PlanError, match="VeroCyan and FakeCyan share slice colour"):
        palette_for(["VeroCyan", "FakeCyan"], j750, library=library)
    with pytest.raises(PlanError, match="share slice colour"):
        palette_for(["vero", "VeroPureWhite"], j750)


def test_material_with_background_colour(j750):
    library = MaterialLibrary.builtin()
    library.add(Material("Snow", "colour", "snow", (255, 255, 255, 255)))
    with pytest.raises(PlanError, match="Snow has the slice background colour"):
        palette_for(["Snow"], j750, library=library)


def test_bad_material_role_and_duplicate():
    library = MaterialLibrary.builtin()
    with pytest.raises(PlanError, match="unknown material role 'squishy'"):
        library.add(Material("Goo", "squishy", "goo", (1, 1, 1, 255)))
    with pytest.raises(PlanError, match="'VeroCyan' already exists"):
        library.add(Material("VeroCyan", "colour", "vero", (1, 1, 1, 255)))


def test_label_without_palette_entry(tmp_path):
    writer = SliceStackWriter(tmp_path, "s_", PALETTE, workers=1, min_slices=1)
    writer.write_slab(np.full((1, 4, 4), 2, np.uint8))
    with pytest.raises(PlanError, match="label 2 has no palette entry") as caught:
        writer.close()
    assert caught.value.where == "layer 0"


def test_bad_slab_shape_dtype_and_closed_writer(tmp_path):
    writer = SliceStackWriter(tmp_path, "s_", PALETTE, workers=1, min_slices=1)
    with pytest.raises(PlanError, match="expected \\(nz, ny, nx\\) uint8"):
        writer.write_slab(np.zeros((4, 4), np.uint8))
    with pytest.raises(PlanError, match="expected \\(nz, ny, nx\\) uint8"):
        writer.write_slab(np.zeros((1, 4, 4), np.int32))
    writer.write_slab(np.zeros((1, 4, 4), np.uint8))
    with pytest.raises(PlanError, match="earlier ones were \\(4, 4\\)"):
        writer.write_slab(np.zeros((1, 4, 5), np.uint8))
    writer.close()
    with pytest.raises(PlanError, match="already closed"):
        writer.write_slab(np.zeros((1, 4, 4), np.uint8))


def test_writer_folder_missing_and_bad_prefix(tmp_path):
    with pytest.raises(OutputError, match="does not exist"):
        SliceStackWriter(tmp_path / "nope", "s_", PALETTE)
    with pytest.raises(PlanError, match="path separator"):
        SliceStackWriter(tmp_path, "sub/s_", PALETTE)


def test_bad_palette_and_compressor(tmp_path):
    with pytest.raises(PlanError, match="expected \\(n_materials \\+ 1, 4\\)"):
        SliceStackWriter(tmp_path, "s_", np.zeros((3, 3), np.uint8))
    with pytest.raises(PlanError, match="compressor 'lz4' is not available"):
        pick_compressor("lz4")


def test_unwritable_output_parent(tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    with pytest.raises(OutputError, match="cannot write into the output folder") as caught:
        with staged_output(blocker / "job"):
            pass
    assert caught.value.where == str(blocker)


def test_not_enough_disk_space(tmp_path):
    with pytest.raises(PlanError, match=r"needs 1000000000.00 GB but only .* is free"):
        check_free_space(tmp_path, 10**18)


def test_gcvf_without_slices_or_with_too_many_materials(tmp_path, j750):
    with pytest.raises(PlanError, match="no slice files"):
        write_gcvf(tmp_path / "a.gcvf", [], j750, None, [])
    cyan = MaterialLibrary.builtin().get("VeroCyan")
    slice_file = tmp_path / "s_00000.png"
    slice_file.write_bytes(b"png")
    with pytest.raises(PlanError, match="4 materials but J750 allows 3"):
        write_gcvf(tmp_path / "a.gcvf", [slice_file], j750, "high-speed", [(cyan, 1)] * 4)


def test_gcvf_unwritable(tmp_path, j750):
    slice_file = tmp_path / "s_00000.png"
    Image.new("RGBA", (4, 3)).save(slice_file)
    cyan = MaterialLibrary.builtin().get("VeroCyan")
    with pytest.raises(OutputError, match="cannot write GCVF archive"):
        write_gcvf(tmp_path / "missing" / "a.gcvf", [slice_file], j750, None, [(cyan, 1)])
