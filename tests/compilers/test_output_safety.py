"""Output folders: nothing the user did not ask to delete is deleted; umask honoured; bad places named."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import wfab as wf
from wfab.compilers.staging import check_output_target, staged_output
from wfab.errors import OutputError

ROOT = Path(__file__).resolve().parents[2]


def small_design():
    return wf.box((3.0, 2.0, 1.0)).with_attribute("volume_fractions", wf.fractions(agilus30=0.5, vero=0.5))


def compile_small(out: Path, **options):
    return wf.compile(small_design(), "inkjet", out, device="cpu", coarse=True, fidelity=False, gcvf=False, **options)


def tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_existing_file_is_never_replaced(tmp_path):
    target = tmp_path / "notes.txt"
    target.write_text("precious")
    for force in (False, True):
        with pytest.raises(OutputError, match="an existing file that wfab did not write") as caught:
            compile_small(target, seed=1, force=force)
    assert caught.value.where == str(target) and target.read_text() == "precious"
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_single_file_output_of_ours_needs_force(tmp_path):
    project = tmp_path / "part.3mf"
    with zipfile.ZipFile(project, "w") as archive:
        archive.writestr("Metadata/wfab_manifest.json", "{}")
    with pytest.raises(OutputError, match="replacing it needs --force"):
        check_output_target(project)
    assert check_output_target(project, force=True) == project
    link = tmp_path / "link"
    link.symlink_to(project)
    with pytest.raises(OutputError, match="symbolic link"):
        check_output_target(link, force=True)


def test_nested_outputs_are_checked_file_by_file(tmp_path):
    out = tmp_path / "job"
    (out / "layers").mkdir(parents=True)
    (out / "layers" / "a.tif").write_bytes(b"a")
    (out / "manifest.json").write_text(json.dumps({"target": "raster", "files": ["layers/a.tif", "manifest.json"]}))
    assert check_output_target(out, force=True) == out
    (out / "layers" / "mine.txt").write_text("keep")
    with pytest.raises(OutputError, match=r"did not write \(layers/mine.txt\)"):
        check_output_target(out, force=True)


def test_foreign_folder_is_never_replaced(tmp_path):
    target = tmp_path / "photos"
    target.mkdir()
    (target / "cat.jpg").write_bytes(b"meow")
    for force in (False, True):
        with pytest.raises(OutputError, match="not a wfab output"):
            compile_small(target, force=force)
    assert tree(target) == {"cat.jpg": b"meow"}


def test_previous_output_needs_force(tmp_path):
    out = tmp_path / "job"
    compile_small(out, seed=1)
    before = tree(out)
    with pytest.raises(OutputError, match="replacing it needs --force"):
        compile_small(out, seed=2)
    assert tree(out) == before
    compile_small(out, seed=2, force=True)
    assert json.loads((out / "manifest.json").read_text())["seed"] == 2
    assert [p.name for p in tmp_path.iterdir()] == ["job"]


def test_previous_output_with_a_user_file_is_kept_even_with_force(tmp_path):
    out = tmp_path / "job"
    compile_small(out)
    (out / "my_notes.txt").write_text("keep me")
    with pytest.raises(OutputError, match=r"did not write \(my_notes.txt\)"):
        compile_small(out, force=True)
    assert (out / "my_notes.txt").read_text() == "keep me"


def test_empty_folder_is_used(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    with staged_output(out) as work:
        (work / "a.txt").write_text("a")
    assert tree(out) == {"a.txt": b"a"}


def test_folders_and_files_follow_the_umask(tmp_path):
    previous = os.umask(0o002)
    try:
        out = tmp_path / "shared" / "job"
        compile_small(out)
    finally:
        os.umask(previous)
    assert stat.S_IMODE(out.stat().st_mode) == 0o775 and stat.S_IMODE(out.parent.stat().st_mode) == 0o775
    assert {stat.S_IMODE(p.stat().st_mode) for p in out.iterdir()} == {0o664}


def test_missing_grandparent_is_named_and_nothing_created(tmp_path):
    target = tmp_path / "nonexistent" / "a" / "b"
    with pytest.raises(OutputError, match="grandparent does not exist") as caught:
        check_output_target(target)
    assert caught.value.where == str(tmp_path / "nonexistent")
    assert list(tmp_path.iterdir()) == []
    check_output_target(tmp_path / "new" / "job")  # a missing parent alone is created at the end
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs /proc")
def test_unwritable_place_says_so():
    with pytest.raises(OutputError, match="not writable") as caught:
        check_output_target("/proc/wfab-out")
    assert caught.value.where == "/proc"


def test_read_only_folder(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        if os.access(locked, os.W_OK) and os.geteuid() == 0:
            pytest.skip("root can write into read-only folders here")
        with pytest.raises(OutputError, match="not writable"):
            check_output_target(locked / "job")
    finally:
        locked.chmod(0o755)


def test_cli_force_flag(tmp_path):
    design = tmp_path / "d.py"
    design.write_text("import wfab as wf\ndesign = wf.box((3, 2, 1)).with_attribute('volume_fractions', "
                      "wf.fractions(vero=1.0))\n")
    out = tmp_path / "out"
    command = [sys.executable, "-m", "wfab", "compile", str(design), "--target", "inkjet", "-o", str(out),
               "--coarse", "--device", "cpu", "--quiet", "--set", "gcvf=false", "--set", "fidelity=false"]
    first = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert first.returncode == 0, first.stderr
    again = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert again.returncode == 1 and "--force" in again.stderr and len(again.stderr.strip().splitlines()) == 1
    forced = subprocess.run(command + ["--force"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert forced.returncode == 0, forced.stderr
