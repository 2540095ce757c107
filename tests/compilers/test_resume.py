"""Interrupted inkjet compiles and ``--resume``: SIGINT and SIGKILL of ``python -m wfab compile`` at several
points never leave an output that looks complete, and ``--resume`` finishes the job to the same bytes as an
uninterrupted compile (every slice file, and the manifest but its timings).

A kill point is "after at least n z-range records": the test stops the process (SIGSTOP) as soon as it sees
that many, so the process is frozen at an arbitrary place inside a later range, then kills it (SIGKILL) or
interrupts it (SIGINT, then SIGCONT).
"""

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import wfab as wf
from wfab.compilers.cluster.local import local_ranges
from wfab.compilers.cluster.records import finished_records
from wfab.design_files import save_design
from wfab.errors import CompileCancelled, OutputError, PlanError

PITCH = (25.4 / 600, 25.4 / 300, 0.027)
LAYERS = 256  # slab_layers=8 and four slabs a range: 8 z-ranges
OPTIONS = {"voxel": PITCH, "seed": 3, "slab_layers": 8, "device": "cpu"}
SIZES = {"stochastic": (40.0, 15.0), "error-diffusion": (12.0, 8.0)}  # error diffusion is ~10x slower a voxel
UNSTABLE = ("timings", "samples_per_second", "out")


def graded_bar(width: float, depth: float):
    soft, rigid = wf.fractions(agilus30=1.0, vero=0.0), wf.fractions(agilus30=0.3, vero=0.7)
    return wf.box((width, depth, LAYERS * PITCH[2])).with_attribute(
        "volume_fractions", wf.linear(soft, rigid, (-width / 2, 0, 0), (width / 2, 0, 0)))


def assert_same_output(out: Path, expected: Path) -> None:
    """Both folders hold the manifest's files only, with equal bytes; the manifests agree but for timings."""
    manifests = [json.loads((folder / "manifest.json").read_text()) for folder in (out, expected)]
    assert sorted(os.listdir(out)) == sorted(os.listdir(expected)) == sorted(manifests[0]["files"])
    stable = [{key: value for key, value in manifest.items() if key not in UNSTABLE} for manifest in manifests]
    assert stable[0] == stable[1]
    for name in manifests[0]["files"]:
        if name != "manifest.json":
            assert (out / name).read_bytes() == (expected / name).read_bytes(), name


def command(design: Path, out: Path, dither: str, resume: bool) -> list[str]:
    voxel = ",".join(str(v) for v in OPTIONS["voxel"])
    return [sys.executable, "-m", "wfab", "compile", str(design), "--target", "inkjet", "-o", str(out), "--quiet",
            "--dither", dither, "--voxel", voxel, "--seed", "3", "--device", "cpu", "--set", "slab_layers=8",
            *(["--resume"] if resume else [])]


def staging_of(out: Path) -> list[Path]:
    return sorted(out.parent.glob(f".{out.name}.partial-local-*"))


def records(out: Path) -> dict[int, dict]:
    folders = staging_of(out)
    assert len(folders) <= 1, folders
    return finished_records(folders[0], "slice_", 5) if folders else {}


def recorded(out: Path) -> int:
    folders = staging_of(out)
    return len(list((folders[0] / ".wfab-tasks").glob("task_*.npz"))) if folders else 0


def interrupt_after(args: list[str], out: Path, more: int, how: signal.Signals) -> subprocess.CompletedProcess:
    """Run ``args``; once it has recorded ``more`` z-ranges, freeze the process and kill or interrupt it."""
    wanted = recorded(out) + more
    process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while process.poll() is None and time.monotonic() < deadline:
        if recorded(out) >= wanted:
            process.send_signal(signal.SIGSTOP)
            break
        time.sleep(0.005)
    assert process.poll() is None, f"the compile ended before {more} more ranges were recorded"
    process.send_signal(how)
    if how != signal.SIGKILL:
        process.send_signal(signal.SIGCONT)
    stdout, stderr = process.communicate(timeout=300)
    return subprocess.CompletedProcess(args, process.returncode, stdout, stderr)


def nothing_looks_complete(out: Path) -> None:
    assert not out.exists()
    assert all(entry.name.startswith(".") for entry in out.parent.iterdir()), sorted(os.listdir(out.parent))


@pytest.mark.parametrize("dither", sorted(SIZES))
def test_killed_and_interrupted_compiles_resume_to_the_same_bytes(dither, tmp_path):
    design = graded_bar(*SIZES[dither])
    expected_out = tmp_path / "reference" / "out"
    wf.compile(design, target="inkjet", out=expected_out, dither=dither, **OPTIONS)
    path = save_design(design, tmp_path / "bar.json")
    out = tmp_path / "job" / "out"
    out.parent.mkdir()
    total = 0
    for step, (more, how, resume) in enumerate([(1, signal.SIGKILL, False), (2, signal.SIGINT, True),
                                                (1, signal.SIGKILL, True)]):
        result = interrupt_after(command(path, out, dither, resume), out, more, how)
        total += more
        if how == signal.SIGINT:
            assert result.returncode == 130 and "--resume" in result.stderr, result.stderr[-2000:]
        else:
            assert result.returncode == -signal.SIGKILL
        nothing_looks_complete(out)
        assert len(records(out)) >= total, step
    kept = records(out)
    finished = subprocess.run(command(path, out, dither, resume=True), capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr[-2000:]
    assert_same_output(out, expected_out)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["timings"]["resumed_tasks"] == len(kept) < manifest["timings"]["local_tasks"] == 8
    assert sorted(os.listdir(out.parent)) == ["out"]  # the records went with the finished job


class StopAfter:
    """A progress callback that presses Ctrl-C inside the z-range after the first ``ranges`` (those are recorded)."""

    def __init__(self, ranges: int):
        self.layers = ranges * 32

    def __call__(self, stage: str, fraction: float) -> None:
        if stage == "sample+allocate" and fraction * LAYERS > self.layers + 0.5:
            raise KeyboardInterrupt


def test_a_cancelled_plain_compile_leaves_nothing_and_a_resumable_one_its_records(tmp_path):
    design, out = graded_bar(4.0, 2.0), tmp_path / "out"
    with pytest.raises(CompileCancelled):
        wf.compile(design, target="inkjet", out=out, progress=StopAfter(2), **OPTIONS)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(CompileCancelled, match="kept"):
        wf.compile(design, target="inkjet", out=out, progress=StopAfter(2), resume=True, **OPTIONS)
    nothing_looks_complete(out)
    assert sorted(records(out)) == [0, 32]


def test_a_plain_compile_removes_a_stale_job_and_says_so(tmp_path, caplog):
    design, out = graded_bar(4.0, 2.0), tmp_path / "out"
    with pytest.raises(CompileCancelled):
        wf.compile(design, target="inkjet", out=out, progress=StopAfter(3), resume=True, **OPTIONS)
    assert len(records(out)) == 3
    with caplog.at_level(logging.WARNING, logger="wfab.compile"):
        manifest = wf.compile(design, target="inkjet", out=out, **OPTIONS)
    assert [r.getMessage() for r in caplog.records if "interrupted compile of the same job" in r.getMessage()]
    assert manifest.data["timings"]["resumed_tasks"] == 0
    assert sorted(os.listdir(tmp_path)) == ["out"]


def test_a_live_compile_of_the_same_job_is_never_taken_for_stale(tmp_path):
    design = graded_bar(*SIZES["error-diffusion"])
    path, out = save_design(design, tmp_path / "bar.json"), tmp_path / "job" / "out"
    out.parent.mkdir()
    process = subprocess.Popen(command(path, out, "error-diffusion", resume=True), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while process.poll() is None and recorded(out) < 1 and time.monotonic() < deadline:
            time.sleep(0.005)
        process.send_signal(signal.SIGSTOP)  # alive, holding its folder
        assert process.poll() is None and recorded(out) >= 1
        for resume in (False, True):
            with pytest.raises(OutputError, match="another compile of the same job"):
                wf.compile(design, target="inkjet", out=out, dither="error-diffusion", resume=resume, **OPTIONS)
        assert len(records(out)) >= 1  # its work is untouched
    finally:
        process.kill()
        process.wait()
    manifest = wf.compile(design, target="inkjet", out=out, dither="error-diffusion", resume=True, **OPTIONS)
    assert manifest.data["timings"]["resumed_tasks"] >= 1


def test_a_stop_while_the_output_is_assembled_loses_no_range(tmp_path, monkeypatch):
    from wfab.compilers.inkjet import compiler

    design, out = graded_bar(4.0, 2.0), tmp_path / "out"

    def ctrl_c(*args, **kwargs):
        raise KeyboardInterrupt

    with monkeypatch.context() as patched:  # Ctrl-C while the archive is written: the slices are in place by then
        patched.setattr(compiler, "write_gcvf", ctrl_c)
        with pytest.raises(CompileCancelled):
            wf.compile(design, target="inkjet", out=out, resume=True, **OPTIONS)
    nothing_looks_complete(out)
    manifest = wf.compile(design, target="inkjet", out=out, resume=True, **OPTIONS)
    assert manifest.data["timings"]["resumed_tasks"] == manifest.data["timings"]["local_tasks"] == 8
    wf.compile(design, target="inkjet", out=tmp_path / "reference", **OPTIONS)
    assert_same_output(out, tmp_path / "reference")


def test_ranges_are_whole_slabs_and_resume_needs_inkjet(tmp_path):
    from wfab.compilers.base import get_compiler

    compiler = get_compiler("inkjet")
    options = compiler.make_options(**OPTIONS)
    plan = compiler.plan(compiler.resolve(graded_bar(4.0, 2.0), options), options, out=tmp_path / "out")
    assert local_ranges(plan) == [(k0, k0 + 32) for k0 in range(0, LAYERS, 32)]
    with pytest.raises(PlanError, match="--resume"):
        wf.compile(graded_bar(4.0, 2.0), target="raster", out=tmp_path / "raster", resume=True)
