"""The ``.gcvf`` archive read back with an independent parser (zipfile + ElementTree + Pillow).

Checks the ``<GCVF>`` layout the public Voxel Print tools read: slice names from ``ImageFilePrefix`` with
contiguous indices from ``StartIndex``, counts, the background entry, resolution matching the printer mode
and the PNGs, and previews marked not printable.
"""

from __future__ import annotations

import io
import json
import os
import xml.etree.ElementTree as ET
import zipfile
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import wfab as wf
from wfab.compilers.shared.archive import write_stored_zip
from wfab.errors import OutputError, PlanError

TAGS = ["Version", "Resolution", "SliceDimensions", "SliceRange", "BitDepth", "MaxNumberOfColors",
        "DataSemantics", "CreationMode", "ImageFilePrefix", "MaterialList"]


def read_gcvf(path: Path) -> tuple[ET.Element, dict[str, bytes], list[zipfile.ZipInfo]]:
    with zipfile.ZipFile(path) as archive:
        infos = archive.infolist()
        members = {info.filename: archive.read(info) for info in infos}
    return ET.fromstring(members["ConfigFile.xml"]), members, infos


def rgba_of(text: str) -> tuple[int, ...]:
    parts = text.split(" ")
    assert len(parts) == 4
    return tuple(int(part) for part in parts)


def archived_slices(root: ET.Element, members: dict[str, bytes]) -> list[np.ndarray]:
    """The slices the viewer would load: ImageFilePrefix + index for each index of SliceRange."""
    prefix = root.findtext("ImageFilePrefix")
    start = int(root.findtext("SliceRange/StartIndex"))
    count = int(root.findtext("SliceRange/NumberOfSlices"))
    names = [f"{prefix}{index}.png" for index in range(start, start + count)]
    assert sorted(names + ["ConfigFile.xml"]) == sorted(members)
    images = []
    for name in names:
        image = Image.open(io.BytesIO(members[name]))
        assert image.mode == "RGBA"
        assert image.size == (int(root.findtext("SliceDimensions/SliceWidth")),
                              int(root.findtext("SliceDimensions/SliceHeight")))
        images.append(np.asarray(image))
    return images


def colour_counts(images: list[np.ndarray]) -> Counter:
    counts: Counter = Counter()
    for pixels in images:
        colours, numbers = np.unique(pixels.reshape(-1, 4), axis=0, return_counts=True)
        counts.update({tuple(int(v) for v in colour): int(n) for colour, n in zip(colours, numbers, strict=True)})
    return counts


def check_archive(out: Path, thickness_nm: int, dpi: tuple[int, int], creation_mode: str) -> dict:
    """Every property the issue lists, against the folder of PNGs and the manifest."""
    manifest = json.loads((out / "manifest.json").read_text())
    root, members, infos = read_gcvf(out / "print.gcvf")
    assert root.tag == "GCVF" and [child.tag for child in root] == TAGS
    assert all(info.compress_type == zipfile.ZIP_STORED for info in infos)
    assert root.findtext("Version") == "2" and root.findtext("BitDepth") == "4"
    assert root.findtext("DataSemantics") == "Materials" and root.findtext("CreationMode") == creation_mode
    assert (int(root.findtext("Resolution/XDpi")), int(root.findtext("Resolution/YDpi"))) == dpi
    assert int(root.findtext("Resolution/SliceThicknessNanoMeter")) == thickness_nm
    assert root.findtext("MaxNumberOfColors") == "6" and root.findtext("SliceRange/StartIndex") == "0"
    images = archived_slices(root, members)
    folder = sorted(out.glob("slice_*.png"))
    assert len(images) == len(folder) == manifest["slices"] >= 30
    prefix = root.findtext("ImageFilePrefix")
    assert all(members[f"{prefix}{k}.png"] == path.read_bytes() for k, path in enumerate(folder))
    nx, ny, _ = manifest["grid"]["shape_xyz"]
    assert images[0].shape[:2] == (ny, nx)
    background = rgba_of(root.findtext("MaterialList/BackGroundMaterialRGBA"))
    assert colour_counts(images[-1:]) == Counter({background: nx * ny})  # a padding slice is all background
    listed = {entry.findtext("Name"): (rgba_of(entry.findtext("RGBA")), int(entry.findtext("VoxelCount")))
              for entry in root.iter("Material")}
    counts = colour_counts(images)
    assert {rgba: count for rgba, count in listed.values()} == {c: n for c, n in counts.items() if c != background}
    assert all(count > 0 for _, count in listed.values())
    used = {m["name"]: (tuple(m["rgba"]), m["voxels"]) for m in manifest["materials"] if m["voxels"]}
    assert listed == used
    return manifest


def test_fractions_design_archive(tmp_path):
    design = wf.box((1.5, 1.0, 0.3)).with_attribute(
        "volume_fractions", wf.linear(wf.fractions(agilus30=1.0, vero=0.0), wf.fractions(agilus30=0.0, vero=1.0),
                                      (-0.75, 0, 0), (0.75, 0, 0)))
    wf.compile(design, "inkjet", tmp_path / "bar", device="cpu", seed=3)
    manifest = check_archive(tmp_path / "bar", 27000, (600, 300), "MODEL_ONLY")
    assert manifest["printable"] is True and len([m for m in manifest["materials"] if m["voxels"]]) == 2


def test_high_quality_mode_thickness(tmp_path):
    design = wf.box((0.5, 0.5, 0.1)).with_attribute("volume_fractions", wf.fractions(vero=1.0))
    wf.compile(design, "inkjet", tmp_path / "hq", device="cpu", mode="high-quality", fidelity=False)
    root, _, _ = read_gcvf(tmp_path / "hq" / "print.gcvf")
    assert root.findtext("Resolution/SliceThicknessNanoMeter") == "14000"


def test_colour_design_archive(tmp_path):
    design = wf.box((1.0, 1.0, 0.2)).with_attribute("color_rgba", wf.vec4(0.2, 0.5, 0.8, 1.0))
    wf.compile(design, "inkjet", tmp_path / "blue", device="cpu", seed=1)
    manifest = check_archive(tmp_path / "blue", 27000, (600, 300), "MODEL_ONLY")
    assert manifest["color"] is True
    root, _, _ = read_gcvf(tmp_path / "blue" / "print.gcvf")
    names = {entry.findtext("Name") for entry in root.iter("Material")}
    assert "VeroCyan" in names and len(names) >= 2 and names <= {m["name"] for m in manifest["materials"]}


def test_coarse_preview_is_marked_not_printable(tmp_path):
    design = wf.box((6.0, 3.0, 1.0)).with_attribute("volume_fractions", wf.fractions(agilus30=0.5, vero=0.5))
    for name in ("a", "b"):
        wf.compile(design, "inkjet", tmp_path / name, device="cpu", coarse=True, seed=9, fidelity=False)
    voxel = json.loads((tmp_path / "a" / "manifest.json").read_text())["grid"]["voxel_mm"]
    dpi = (round(25.4 / voxel[0]), round(25.4 / voxel[1]))
    manifest = check_archive(tmp_path / "a", round(voxel[2] * 1e6), dpi, "PREVIEW_NOT_PRINTABLE")
    assert manifest["printable"] is False and dpi == (75, 75)
    text = zipfile.ZipFile(tmp_path / "a" / "print.gcvf").read("ConfigFile.xml").decode()
    assert "NOT PRINTABLE" in text
    assert (tmp_path / "a" / "print.gcvf").read_bytes() == (tmp_path / "b" / "print.gcvf").read_bytes()


# --- the generic stored-zip writer ---------------------------------------------------------------

def test_stored_zip_members_in_order_and_mode(tmp_path):
    source = tmp_path / "big.bin"
    source.write_bytes(os.urandom(3 << 20))
    path = write_stored_zip(tmp_path / "a.zip", [("x.txt", b"hello"), ("d/big.bin", source)])
    with zipfile.ZipFile(path) as archive:
        assert archive.namelist() == ["x.txt", "d/big.bin"] and archive.testzip() is None
        assert archive.read("d/big.bin") == source.read_bytes()
        assert all(info.date_time == (1980, 1, 1, 0, 0, 0) for info in archive.infolist())
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.zip", "big.bin"]


def test_stored_zip_failure_keeps_previous_archive(tmp_path):
    target = tmp_path / "a.zip"
    target.write_bytes(b"previous")
    with pytest.raises(OutputError, match="cannot write archive") as caught:
        write_stored_zip(target, [("x.txt", b"x"), ("y.png", tmp_path / "missing.png")])
    assert caught.value.where == str(tmp_path / "missing.png")
    assert target.read_bytes() == b"previous" and [p.name for p in tmp_path.iterdir()] == ["a.zip"]


@pytest.mark.parametrize("name", ["", "/etc/passwd", "../up.txt", "a/../../b", "a\\b"])
def test_stored_zip_rejects_unsafe_names(tmp_path, name):
    with pytest.raises(PlanError, match="empty, absolute or leaves the archive"):
        write_stored_zip(tmp_path / "a.zip", [(name, b"x")])
    assert list(tmp_path.iterdir()) == []


def test_stored_zip_rejects_repeated_names(tmp_path):
    with pytest.raises(PlanError, match="'a.txt' repeats"):
        write_stored_zip(tmp_path / "a.zip", [("a.txt", b"x"), ("a.txt", b"y")])
