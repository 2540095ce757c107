"""The corpus of malformed and hostile inputs (``tests/corpus/``), driven through the ``wfab`` command line.

Every case must end in its typed error: exit status 1, one line on stderr naming the error class and a
fragment of the message, no exception escaping the CLI, and nothing left at (or beside) the output path.
Start-up dominates, so the in-process cases run in one subprocess (``tests/corpus/run_cases.py`` calls
``wfab.cli.commands.main`` per case); a few run as real ``python -m wfab`` processes (exit status, stderr noise,
load timeout, read-only and full file systems in a private mount namespace).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "tests" / "corpus"
DESIGNS = CORPUS / "designs"
sys.path.insert(0, str(CORPUS))

from make_files import MAKERS, make_all  # noqa: E402


@dataclass(frozen=True)
class Case:
    """One corpus input: ``argv`` (``{out}`` and ``{file}`` filled in), the error class and a message fragment."""

    id: str
    argv: tuple[str, ...]
    error: str
    fragment: str
    env: dict = field(default_factory=dict)


def info(design: str, error: str, fragment: str, **env) -> Case:
    return Case(design, ("info", str(DESIGNS / f"{design}.py")), error, fragment, env)


def compile_case(case_id: str, design: Path, error: str, fragment: str, *extra: str, **env) -> Case:
    argv = ("compile", str(design), "--target", "inkjet", "-o", "{out}", "--device", "cpu", "--quiet", *extra)
    return Case(case_id, argv if "--voxel" in extra else (*argv, "--coarse"), error, fragment, env)


DESIGN_CASES = [
    info("syntax_error", "DesignFileError", "syntax error"),
    info("raises", "DesignFileError", "the design file raised KeyError"),
    info("wrong_type", "DesignFileError", "does not define `design` as a wfab shape"),
    info("no_design", "DesignFileError", "does not define `design`"),
    info("nan_param", "DesignError", "sphere radius must be a positive number"),
    info("inf_param", "DesignError", "must be three finite numbers"),
    info("zero_size", "DesignError", "box size must be a positive number"),
    info("inside_out", "DesignError", "box size must be a positive number"),
    info("deep_chain", "DesignError", "levels deep; wfab handles at most"),
    info("loops_forever", "DesignFileError", "did not finish loading within 1 s", WFAB_LOAD_TIMEOUT_S="1"),
    compile_case("nan_field", DESIGNS / "nan_field.py", "DesignError", "is not finite"),
    compile_case("unbounded", DESIGNS / "unbounded.py", "UnboundedGeometryError", "the design is unbounded"),
    info("wide_union", "DesignError", "the design graph has 200001 nodes; one kernel holds at most 5000"),
    compile_case("voxel_tiny", DESIGNS / "good_bar.py", "PlanError", "does not fit the J750 grid",
                 "--voxel", "1e-9,1e-9,1e-9"),
    compile_case("voxel_huge", DESIGNS / "good_bar.py", "PlanError", "does not fit the J750 build volume",
                 "--voxel", "1e9,1e9,1e9"),
    compile_case("voxel_negative", DESIGNS / "good_bar.py", "PlanError", "does not fit the J750 grid",
                 "--voxel", "-1,1,1"),
    compile_case("voxel_nan", DESIGNS / "good_bar.py", "PlanError", "voxel size nan mm along x is not a finite",
                 "--voxel", "nan,1,1"),
    compile_case("voxel_inf", DESIGNS / "good_bar.py", "PlanError", "voxel size inf mm along x is not a finite",
                 "--voxel", "inf,1,1"),
    Case("missing_design", ("info", str(DESIGNS / "no_such_file.py")), "DesignFileError", "does not exist"),
]

JSON_CASES = [
    ("unknown_op", "DesignFileError", "unknown op 'hypersphere'"),
    ("op_not_string", "DesignFileError", "unknown op ['box']"),
    ("wrong_param_types", "DesignFileError", "could not convert string to float"),
    ("wrong_children_type", "DesignFileError", "malformed design document"),
    ("tampered_key", "DesignFileError", "content key does not match"),
    ("tampered_params", "DesignFileError", "content key does not match"),
    ("cyclic", "DesignFileError", "malformed design document"),
    ("no_root", "DesignFileError", "malformed design document"),
    ("future_version", "DesignFileError", "wfab_design = 99"),
    ("nan_params", "DesignFileError", "holds a non-finite number"),
    ("truncated", "DesignFileError", "invalid JSON"),
    ("array_document", "DesignFileError", "a JSON list, not an object"),
    ("not_utf8", "DesignFileError", "not UTF-8 text"),
    ("wrong_arity", "DesignFileError", "the design's nodes do not fit their ops"),
]

FILE_CASES = {  # corpus file -> (design helper reading $WFAB_CORPUS_FILE, error, fragment)
    "dicom_truncated": ("volume_from_env", "VolumeReadError", "DICOM pixel data is truncated or corrupt"),
    "dicom_garbage": ("volume_from_env", "VolumeReadError", "not a readable DICOM file"),
    "dicom_is_png": ("volume_from_env", "VolumeReadError", "not a readable DICOM file"),
    "dicom_bad_number": ("volume_from_env", "VolumeReadError", "corrupt DICOM header (ValueError"),
    "nifti_truncated": ("volume_from_env", "VolumeReadError", "not a readable NIfTI image"),
    "nifti_scrambled": ("volume_from_env", "VolumeReadError", "not a readable NIfTI image"),
    "nifti_gz_garbage": ("volume_from_env", "VolumeReadError", "not a readable NIfTI image"),
    "nvdb_truncated": ("volume_from_env", "VolumeReadError", "NanoVDB file is truncated"),
    "nvdb_scrambled": ("volume_from_env", "VolumeReadError", "NanoVDB file is truncated"),
    "nvdb_is_stl": ("volume_from_env", "VolumeReadError", "not a NanoVDB file"),
    "vdb_garbage": ("volume_from_env", "", ""),  # VolumeReadError, or MissingDependencyError without vdb_tool
    "npy_truncated": ("volume_from_env", "VolumeReadError", "not a readable .npy array"),
    "npy_pickled": ("volume_from_env", "VolumeReadError", "not a readable .npy array"),
    "tiff_stack_truncated": ("stack_from_env", "VolumeReadError", "slice_1.tif"),
    "png_stack_scrambled": ("stack_from_env", "VolumeReadError", "slice_2.png"),
    "stl_truncated": ("mesh_from_env", "VolumeReadError", "holds no triangles"),
    "stl_garbage": ("mesh_from_env", "VolumeReadError", "holds no triangles"),
    "obj_out_of_range": ("mesh_from_env", "VolumeReadError", "cannot read mesh"),
    "obj_garbage": ("mesh_from_env", "VolumeReadError", "holds no triangles"),
    "ply_truncated": ("mesh_from_env", "VolumeReadError", "cannot read mesh"),
    "ply_nan_vertex": ("mesh_from_env", "VolumeReadError", "non-finite vertices"),
    "threemf_not_zip": ("mesh_from_env", "VolumeReadError", "cannot read mesh"),
    "threemf_broken_model": ("mesh_from_env", "VolumeReadError", "cannot read mesh"),
    "png_truncated": ("image_from_env", "VolumeReadError", "truncated or corrupt"),
    "png_is_stl": ("image_from_env", "VolumeReadError", "cannot open image"),
}


def all_cases() -> list[Case]:
    cases = list(DESIGN_CASES)
    cases += [compile_case(f"json_{name}", CORPUS / "json" / f"{name}.json", error, fragment)
              for name, error, fragment in JSON_CASES]
    cases += [Case(f"file_{name}", ("info", str(DESIGNS / f"{helper}.py")), error, fragment,
                   {"WFAB_CORPUS_FILE": "{file}"}) for name, (helper, error, fragment) in FILE_CASES.items()]
    return cases


CASES = all_cases()


def prepared(case: Case, files: dict[str, Path], out_root: Path) -> dict:
    name = case.id.removeprefix("file_")
    argv = [arg.replace("{out}", str(out_root / case.id)) for arg in case.argv]
    env = {key: value.replace("{file}", str(files.get(name, ""))) for key, value in case.env.items()}
    return {"id": case.id, "argv": argv, "env": env}


def run_driver(cases: list[dict], folder: Path, prefix: tuple[str, ...] = ()) -> dict[str, dict]:
    (folder / "cases.json").write_text(json.dumps(cases))
    command = [*prefix, sys.executable, str(CORPUS / "run_cases.py"), str(folder / "cases.json")]
    result = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return {record["id"]: record for record in map(json.loads, result.stdout.splitlines())}


@pytest.fixture(scope="module")
def corpus_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("corpus")
    files = make_all(folder / "files")
    assert set(files) == set(FILE_CASES) == set(MAKERS)
    out_root = folder / "out"
    out_root.mkdir()
    return run_driver([prepared(case, files, out_root) for case in CASES], folder), out_root


def assert_typed_failure(record: dict, error: str, fragment: str) -> None:
    assert not record["crash"], record["crash"]
    assert record["rc"] == 1, record
    lines = record["stderr"].strip().splitlines()
    assert len(lines) == 1, record["stderr"]
    assert lines[0].startswith(f"wfab: error: {error}" if error else "wfab: error: "), lines[0]
    assert fragment in lines[0], lines[0]


def assert_nothing_left(out_root: Path, name: str) -> None:
    assert not (out_root / name).exists()
    assert not [p.name for p in out_root.iterdir() if p.name.startswith(f".{name}.")]


@pytest.mark.parametrize("case", CASES, ids=[case.id for case in CASES])
def test_corpus_case(corpus_run, case):
    results, out_root = corpus_run
    assert_typed_failure(results[case.id], case.error, case.fragment)
    if case.argv[0] == "compile":
        assert_nothing_left(out_root, case.id)


def test_vdb_error_is_typed_either_way(corpus_run):
    line = corpus_run[0]["file_vdb_garbage"]["stderr"]
    tool = shutil.which("vdb_tool")
    assert ("VolumeReadError: vdb_tool cannot read" if tool else "MissingDependencyError") in line


def wfab_process(*args: str, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "wfab", *args], capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, **(env or {})}, timeout=timeout)


def test_real_process_exit_status_and_one_line(tmp_path):
    result = wfab_process("info", str(DESIGNS / "loops_forever.py"), env={"WFAB_LOAD_TIMEOUT_S": "1"}, timeout=60)
    assert result.returncode == 1 and result.stdout == ""
    assert result.stderr.strip().splitlines() == [result.stderr.strip()]
    assert "DesignFileError: the design file did not finish loading within 1 s" in result.stderr


# --- output folders: read-only, full, vanished -----------------------------------------------------

def can_mount() -> bool:
    if not shutil.which("unshare") or os.geteuid() != 0:
        return False
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
                           capture_output=True, timeout=30)
    return probe.returncode == 0


@pytest.mark.skipif(not can_mount(), reason="needs root and mount namespaces (unshare -m)")
def test_read_only_and_full_file_systems(tmp_path):
    """A read-only tmpfs and a nearly full one (planning passes, slice writes hit ENOSPC), in a private
    mount namespace so nothing outlives the test."""
    read_only, full = tmp_path / "ro", tmp_path / "full"
    read_only.mkdir()
    full.mkdir()
    good = DESIGNS / "good_bar.py"
    cases = [{"id": "read_only", "argv": ["compile", str(good), "--target", "inkjet", "-o", str(read_only / "job"),
                                          "--coarse", "--device", "cpu", "--quiet"]},
             {"id": "full", "argv": ["compile", str(good), "--target", "inkjet", "-o", str(full / "job"),
                                     "--coarse", "--device", "cpu", "--quiet"]}]
    mounts = (f"mount -t tmpfs -o ro,size=64k tmpfs {read_only} && mount -t tmpfs -o size=64k tmpfs {full} && "
              f"fallocate -l 28k {full}/ballast && exec \"$@\"")
    results = run_driver(cases, tmp_path, prefix=("unshare", "-m", "sh", "-c", mounts, "sh"))
    assert_typed_failure(results["read_only"], "OutputError", "the location is not writable (Read-only file system)")
    assert_typed_failure(results["full"], "OutputError", "No space left on device")
    assert not list(read_only.iterdir()) and not list(full.iterdir())  # the mounts were private


def test_output_folder_vanishing_mid_compile(tmp_path):
    import wfab as wf
    from wfab.errors import OutputError

    parent = tmp_path / "jobs"
    parent.mkdir()
    design = wf.box((3, 2, 1)).with_attribute("volume_fractions", wf.fractions(vero=1.0))

    def delete_everything(stage: str, fraction: float) -> None:
        shutil.rmtree(parent, ignore_errors=True)

    with pytest.raises(OutputError):
        wf.compile(design, "inkjet", parent / "job", device="cpu", coarse=True, progress=delete_everything)
    assert not parent.exists()


# --- the newcomer's CLI reports (issue 9: items 4, 6, 7, 13) ----------------------------------------

def test_cli_usability(corpus_run, tmp_path):
    good = str(DESIGNS / "good_bar.py")
    cases = [{"id": "negative", "argv": ["sample", good, "--at", "-60,0,0", "--at", "0,-0.5,0"]},
             {"id": "help", "argv": ["compile", "--target", "inkjet", "--help"]},
             {"id": "bad_vector", "argv": ["sample", good, "--at", "1,2"]}]
    results = run_driver(cases, tmp_path)
    negative = results["negative"]
    assert negative["rc"] == 0 and not negative["crash"], negative
    assert "at (-60.0, 0.0, 0.0): sdf = " in negative["stdout"] and "(outside)" in negative["stdout"]
    assert "at (0.0, -0.5, 0.0): sdf = -0.5 mm (inside)" in negative["stdout"]
    assert results["help"]["rc"] == 0
    text = " ".join(results["help"]["stdout"].split())
    for fragment in ("design file: a .py file", "fabrication target", "--seed SEED Seed of the", "--force"):
        assert fragment in text
    assert results["bad_vector"]["rc"] == 2 and "expected 3 comma-separated" in results["bad_vector"]["stderr"]


def test_no_stderr_noise_and_cuda_without_gpu():
    import warp as wp

    from wfab.kernels.device import init_warp

    init_warp()
    quiet = wfab_process("sample", str(DESIGNS / "good_bar.py"), "--at", "0,0,0")
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr
    if wp.is_cuda_available():
        pytest.skip("a CUDA device is present")
    cuda = wfab_process("sample", str(DESIGNS / "good_bar.py"), "--at", "0,0,0", "--device", "cuda")
    assert cuda.returncode == 1 and len(cuda.stderr.strip().splitlines()) == 1
    assert "PlanError: device 'cuda' was asked for but no CUDA device is available" in cuda.stderr
    assert "Hint: use --device cpu" in cuda.stderr


def test_native_library_messages_do_not_add_lines(tmp_path):
    """libpng prints its own error to fd 2 before OpenImageIO reports it; the user sees one line."""
    png = MAKERS["png_truncated"](tmp_path)
    result = wfab_process("info", str(DESIGNS / "image_from_env.py"), env={"WFAB_CORPUS_FILE": str(png)})
    assert result.returncode == 1
    assert result.stderr.count("\n") == 1 and "VolumeReadError: image is truncated or corrupt" in result.stderr
