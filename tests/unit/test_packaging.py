"""A regular wheel installs in a fresh virtual environment and imports all four packages.

The fresh venv sees the *current* environment's dependencies (warp, numpy, ...) through a ``.pth`` file
that lists this interpreter's site-packages folders, so the test passes whether the dependencies live in a
venv, a user site or the system, without ``--system-site-packages`` of the base interpreter. The wheel is
installed with ``--no-deps`` from a local file, so nothing is downloaded. A ``.pth`` line only adds a path:
the editable install's finder in the current environment is not activated, so ``wfab`` comes from the wheel.
"""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def current_site_folders() -> list[str]:
    """This interpreter's package folders (venv, user and system site-packages / dist-packages)."""
    return [entry for entry in sys.path if entry.endswith(("site-packages", "dist-packages")) and Path(entry).is_dir()]


def fresh_venv(folder: Path) -> Path:
    """A venv without system site packages that sees the current environment's packages; returns its python."""
    subprocess.run([sys.executable, "-m", "venv", str(folder)], check=True)
    python = folder / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (Path(site) / "_wfab_test_parent_env.pth").write_text("\n".join(current_site_folders()) + "\n")
    return python


@pytest.mark.slow
def test_wheel_installs_and_imports(tmp_path):
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w",
                            str(tmp_path / "dist"), str(ROOT)], capture_output=True, text=True)
    assert built.returncode == 0, built.stderr[-2000:]
    wheel = next((tmp_path / "dist").glob("wfab-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "wfab/kernels/sdf_library.py" in names and "wfab/compilers/base.py" in names
    assert not any(n.startswith(("kernels/", "compilers/", "viewer/")) for n in names)
    for data in ("compilers/shared/data/materials.json", "compilers/inkjet/data/printer_j750.json",
                 "compilers/mex/data/generic_marlin.json", "compilers/slicer/data/profile_mk3s.ini"):
        assert f"wfab/{data}" in names, data
    venv = tmp_path / "venv"
    python = fresh_venv(venv)
    installed = subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)],
                               capture_output=True, text=True)
    assert installed.returncode == 0, installed.stderr[-2000:]
    probe = ("import wfab, wfab.kernels, wfab.compilers, wfab.viewer, wfab.kernels.sdf_library, warp;"
             "print(wfab.__file__); print(wfab.kernels.__file__)")
    result = subprocess.run([str(python), "-c", probe], capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert all(str(venv) in line for line in result.stdout.split()), result.stdout
    console = subprocess.run([str(venv / "bin" / "wfab"), "--help"], capture_output=True, text=True, cwd=tmp_path)
    assert console.returncode == 0 and "compile" in console.stdout
    targets = subprocess.run([str(venv / "bin" / "wfab"), "targets"], capture_output=True, text=True, cwd=tmp_path)
    assert targets.returncode == 0, targets.stderr
    for name in ("inkjet", "raster", "mex", "prusaslicer", "orcaslicer"):
        assert f"{name}:" in targets.stdout, targets.stdout
