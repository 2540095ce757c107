"""``--resume`` across a power cut: a record is written the way databases write theirs (its slices fsynced and
renamed into place and the folder fsynced, then the record written to a temporary name, fsynced, renamed, its
folder fsynced), seen through strace on a real ``wfab compile``; and a record a crash left truncated or
garbled, a carried state cut short or a zero-filled slice count as not done: the resumed compile computes
those z-ranges again, says which, and ends with the bytes of an uninterrupted compile.
"""

import logging
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_resume import LAYERS, OPTIONS, StopAfter, assert_same_output, graded_bar, records, staging_of

import wfab as wf
from wfab.compilers.cluster.job import ClusterError
from wfab.design_files import save_design
from wfab.errors import CompileCancelled


def interrupted(design, out: Path, ranges: int, **options) -> Path:
    """Ctrl-C a resumable compile once ``ranges`` z-ranges are recorded; the records' folder."""
    with pytest.raises(CompileCancelled):
        wf.compile(design, target="inkjet", out=out, progress=StopAfter(ranges), resume=True, **OPTIONS, **options)
    assert sorted(records(out)) == [32 * index for index in range(ranges)]
    (staging,) = staging_of(out)
    return staging / ".wfab-tasks"


def damage_notices(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if "is damaged" in r.getMessage()]


def test_truncated_and_garbled_records_are_computed_again_to_the_same_bytes(tmp_path, caplog):
    design, out = graded_bar(4.0, 2.0), tmp_path / "out"
    tasks = interrupted(design, out, 4)
    cut = tasks / "task_0000096.npz"  # the last record, cut short as by a power cut mid-write
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size // 2])
    garbled = tasks / "task_0000032.npz"
    data = bytearray(garbled.read_bytes())
    data[len(data) // 2: len(data) // 2 + 16] = b"\xa5" * 16
    garbled.write_bytes(bytes(data))
    slice_of_64 = tasks.parent / "slice_00070.png"  # the right size but zeros: data a disk never wrote
    slice_of_64.write_bytes(bytes(slice_of_64.stat().st_size))
    with caplog.at_level(logging.WARNING, logger="wfab.compile"):
        manifest = wf.compile(design, target="inkjet", out=out, resume=True, **OPTIONS)
    notices = damage_notices(caplog)
    assert len(notices) == 2, notices
    assert "z-range from layer 32" in notices[0] and "task_0000032.npz" in notices[0]
    assert "z-range from layer 96" in notices[1] and "computed again" in notices[1]
    assert manifest.data["timings"]["resumed_tasks"] == 1  # only the range from layer 0 was whole
    wf.compile(design, target="inkjet", out=tmp_path / "reference", **OPTIONS)
    assert_same_output(out, tmp_path / "reference")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "reference"]


def test_a_cut_carried_state_restarts_the_chain_to_the_same_bytes(tmp_path, caplog):
    design, out = graded_bar(4.0, 2.0), tmp_path / "out"
    tasks = interrupted(design, out, 3, dither="error-diffusion")
    assert sorted(p.name for p in tasks.glob("carry_*.npz")) == ["carry_0000064.npz"]  # the others were spent
    carry = tasks / "carry_0000064.npz"
    carry.write_bytes(carry.read_bytes()[:100])
    with caplog.at_level(logging.WARNING, logger="wfab.compile"):
        manifest = wf.compile(design, target="inkjet", out=out, resume=True, dither="error-diffusion", **OPTIONS)
    (notice,) = damage_notices(caplog)
    assert "carried state carry_0000064.npz" in notice
    assert manifest.data["timings"]["resumed_tasks"] == 0  # no state to continue the diffusion from
    wf.compile(design, target="inkjet", out=tmp_path / "reference", dither="error-diffusion", **OPTIONS)
    assert_same_output(out, tmp_path / "reference")


class FlipAByteBeforeAssembly:
    """Progress that, when the slices start to be assembled, changes one byte of the slice of ``layer``."""

    def __init__(self, out: Path, layer: int):
        self.out, self.layer = out, layer

    def __call__(self, stage: str, fraction: float) -> None:
        if stage == "encode" and fraction == 0.0:
            (staging,) = staging_of(self.out)
            path = staging / f"slice_{self.layer:05d}.png"
            data = bytearray(path.read_bytes())
            data[len(data) // 2] ^= 0x01
            path.write_bytes(bytes(data))


def test_a_slice_changed_after_its_record_is_caught_and_its_range_computed_again(tmp_path):
    design, out = graded_bar(4.0, 2.0), tmp_path / "out"
    with pytest.raises(ClusterError, match="slice of layer 70 changed after its z-range was recorded") as caught:
        wf.compile(design, target="inkjet", out=out, progress=FlipAByteBeforeAssembly(out, 70), resume=True,
                   **OPTIONS)
    assert "--resume" in caught.value.hint
    assert not out.exists() and sorted(records(out)) == [k0 for k0 in range(0, LAYERS, 32) if k0 != 64]
    manifest = wf.compile(design, target="inkjet", out=out, resume=True, **OPTIONS)
    assert manifest.data["timings"]["resumed_tasks"] == 7
    wf.compile(design, target="inkjet", out=tmp_path / "reference", **OPTIONS)
    assert_same_output(out, tmp_path / "reference")


_CALL = re.compile(r"^(\d+)\s+(\w+)\((.*)")
_RESUMED = re.compile(r"^(\d+)\s+<\.\.\. (\w+) resumed>(.*)")


def traced_calls(trace: Path) -> list[tuple[str, list[str]]]:
    """(syscall, paths) of each fsync and rename in the order they returned (``strace -f -y`` output)."""
    pending: dict[str, str] = {}
    calls = []
    for line in trace.read_text().splitlines():
        match = _CALL.match(line)
        if match and match.group(2) in ("fsync", "rename", "renameat", "renameat2"):
            pid, name, rest = match.groups()
            if rest.endswith("<unfinished ...>"):
                pending[pid] = f"{name}({rest}"
                continue
            text = f"{name}({rest}"
        elif (resumed := _RESUMED.match(line)) and resumed.group(1) in pending:
            text = pending.pop(resumed.group(1)) + resumed.group(3)
        else:
            continue
        if not re.search(r"\) += 0", text):
            continue
        calls.append((text.split("(", 1)[0], re.findall(r'<(/[^<>]*)>|"(/[^"]*)"', text)))
    return [(name, [a or b for a, b in paths]) for name, paths in calls]


def strace_works() -> bool:
    if shutil.which("strace") is None:
        return False
    return subprocess.run(["strace", "-f", "-e", "trace=none", "true"], capture_output=True).returncode == 0


@pytest.mark.skipif(not strace_works(), reason="strace is not installed or may not trace here (apt-get install strace)")
def test_records_are_fsynced_renamed_and_their_folder_fsynced(tmp_path):
    path, out = save_design(graded_bar(4.0, 2.0), tmp_path / "bar.json"), tmp_path / "out"
    voxel = ",".join(str(v) for v in OPTIONS["voxel"])
    trace = tmp_path / "trace.txt"
    command = ["strace", "-f", "-y", "-qq", "-o", str(trace), "-e", "trace=fsync,rename,renameat,renameat2",
               sys.executable, "-m", "wfab", "compile", str(path), "--target", "inkjet", "-o", str(out), "--quiet",
               "--voxel", voxel, "--seed", "3", "--device", "cpu", "--set", "slab_layers=8", "--resume"]
    finished = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr[-2000:]
    calls = traced_calls(trace)
    synced: set[str] = set()
    slices_moved, records_seen = [], []
    for index, (name, paths) in enumerate(calls):
        if name == "fsync":
            synced.add(paths[0])
            continue
        source, target = paths[-2:]
        if Path(target).parent.name == ".wfab-tasks" and re.fullmatch(r"task_\d+\.npz", Path(target).name):
            assert source in synced, f"{source} renamed to {target} before it was fsynced"
            staging = str(Path(target).parent.parent)
            assert staging in synced and slices_moved, "the record came before its slices were durable"
            assert all(moved_at < last_sync(calls, staging, index) for moved_at in slices_moved)
            after = [p for n, p in calls[index + 1:] if n == "fsync"]
            assert [str(Path(target).parent)] in after, f"the folder of {target} was never fsynced after the rename"
            records_seen.append(Path(target).name)
            slices_moved = []
        elif re.fullmatch(r"slice_\d+\.png", Path(target).name) and ".partial-local-" in target \
                and Path(target).parent.name.startswith(".out.partial-local-"):
            assert source in synced, f"slice {source} moved into the job's folder before it was fsynced"
            slices_moved.append(index)
    assert records_seen == [f"task_{k0:07d}.npz" for k0 in range(0, LAYERS, 32)]
    assert (out / "manifest.json").is_file()


def last_sync(calls: list[tuple[str, list[str]]], folder: str, before: int) -> int:
    """Index of the last fsync of ``folder`` before call ``before``."""
    return max(index for index, (name, paths) in enumerate(calls[:before]) if name == "fsync" and paths == [folder])
