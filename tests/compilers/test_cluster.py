"""Cluster compiles on a LocalCluster of worker processes: byte-identical to the single-process compile.

Every slice file is hashed (PNG bytes: client and workers deflate with the same library) and the manifests
are compared whole, timings aside. One cluster of three workers serves the module; tests that need fewer
workers scale it down and back.
"""

import hashlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

import wfab as wf  # noqa: E402
from wfab.compilers.cluster import local_cluster, parse_cluster, worker_specs  # noqa: E402
from wfab.compilers.cluster.code_identity import WorkerCodeError  # noqa: E402
from wfab.compilers.cluster.records import finished_records  # noqa: E402
from wfab.compilers.shared import png_stack  # noqa: E402
from wfab.compilers.shared.png_stack import pick_compressor  # noqa: E402
from wfab.design_files import save_design  # noqa: E402
from wfab.errors import PlanError, UndefinedAttributeError  # noqa: E402

PITCH = (25.4 / 600, 25.4 / 300, 0.027)
VOXEL = (PITCH[0] * 4, PITCH[1] * 2, PITCH[2] * 2)  # 8 x 3 x 2.16 mm bar: 48 x 18 x 40 voxels, 5 z-ranges
UNSTABLE = ("timings", "samples_per_second", "out")


def graded_bar(height: float = 2.16):
    soft, rigid = wf.fractions(agilus30=1.0, vero=0.0), wf.fractions(agilus30=0.3, vero=0.7)
    return wf.box((8.0, 3.0, height)).with_attribute("volume_fractions",
                                                     wf.linear(soft, rigid, (-4, 0, 0), (4, 0, 0)))


def fingerprint(out: Path) -> tuple[dict, dict]:
    """(manifest without timings, {file: sha256}) of an output folder; the folder holds nothing else."""
    manifest = json.loads((out / "manifest.json").read_text())
    assert sorted(os.listdir(out)) == sorted(manifest["files"])
    for key in UNSTABLE:
        manifest.pop(key)
    hashes = {name: hashlib.sha256((out / name).read_bytes()).hexdigest() for name in manifest["files"]
              if name != "manifest.json"}
    return manifest, hashes


def no_leftovers(parent: Path) -> None:
    assert not [p.name for p in parent.iterdir() if ".partial" in p.name]


@pytest.fixture(scope="module")
def client():
    cluster = local_cluster(3, gpus=0)
    with distributed.Client(cluster) as connected:
        connected.wait_for_workers(3)
        yield connected
    cluster.close()


WORKER_START_S = 300  # a worker process starting (Python, Warp, wfab) on a heavily loaded machine took over 60 s


def with_workers(client, count: int) -> None:
    """Scale to ``count`` workers and wait until they are up; a nanny that failed fails at once, a start that never
    ends fails after ``WORKER_START_S``."""
    client.cluster.scale(count)
    deadline = time.time() + WORKER_START_S
    while len(client.scheduler_info()["workers"]) != count:
        failed = [name for name, nanny in client.cluster.workers.items() if nanny.status.name == "failed"]
        assert not failed, f"the nannies of {failed} failed"
        assert time.time() < deadline, f"{count} workers were not up after {WORKER_START_S} s"
        time.sleep(0.1)


_REFERENCE: dict = {}


def reference(tmp_path_factory, name: str, design, **options):
    """The single-process compile of a case (once per module)."""
    if name not in _REFERENCE:
        out = tmp_path_factory.mktemp("single") / name
        wf.compile(design, target="inkjet", out=out, **options)
        _REFERENCE[name] = fingerprint(out)
    return _REFERENCE[name]


def check_every_dither(client, tmp_path, tmp_path_factory, workers: int) -> None:
    """Stochastic, blue noise and error diffusion on ``workers`` workers equal the single-process compiles."""
    with_workers(client, workers)
    for dither in ("stochastic", "blue-noise", "error-diffusion"):
        expected = reference(tmp_path_factory, dither, graded_bar(), dither=dither, voxel=VOXEL, seed=3)
        seen: list[tuple[str, float]] = []
        out = tmp_path / dither
        manifest = wf.compile(graded_bar(), target="inkjet", out=out, dither=dither, voxel=VOXEL, seed=3,
                              client=client, progress=lambda stage, fraction, seen=seen: seen.append((stage, fraction)))
        assert fingerprint(out) == expected, dither
        assert manifest.data["timings"]["cluster_tasks"] == 5
        assert ("sample+allocate", 1.0) in seen and seen[-1] == ("encode", 1.0)
    no_leftovers(tmp_path)


# Tests run in file order: three workers first, then two, then one (scaling down is cheap, up is not).
def test_three_workers_equal_single_process(client, tmp_path, tmp_path_factory):
    check_every_dither(client, tmp_path, tmp_path_factory, 3)


def sparse_pair():
    """Two spheres with empty layers below, between and (padded to 60 slices) above them: 45 layers, 6 z-ranges."""
    design = wf.union(wf.sphere(1.0), wf.sphere(0.8).translate((0, 0, 3.0))).with_attribute(
        "volume_fractions", wf.fractions(vero=0.6, agilus30=0.4))
    return design, {"voxel": (PITCH[0] * 8, PITCH[1] * 4, PITCH[2] * 4), "keep_empty": False, "min_slices": 60}


def test_dropped_empty_layers_and_padding_match(client, tmp_path, tmp_path_factory):
    design, options = sparse_pair()
    expected = reference(tmp_path_factory, "sparse", design, **options)
    with_workers(client, 3)
    wf.compile(design, target="inkjet", out=tmp_path / "out", client=client, **options)
    manifest, hashes = fingerprint(tmp_path / "out")
    assert (manifest, hashes) == expected
    assert manifest["first_layer"] > 0 and manifest["slices"] == 60
    assert manifest["png_compressor"] == pick_compressor().name  # slice bytes depend on it: the manifest says it


def _load_png_stack_from(path: str | None) -> None:
    """On a worker: encode slices with the module at ``path`` (another version of the client's), or (None) with
    the worker's own again."""
    import importlib.util

    from wfab.compilers import shared

    name = "wfab.compilers.shared.png_stack"
    own = getattr(shared, "_png_stack_own", sys.modules[name])
    shared._png_stack_own = own
    module = own
    if path is not None:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    sys.modules[name] = shared.png_stack = module


def test_workers_running_other_code_are_refused_not_silently_different(client, tmp_path, tmp_path_factory):
    """Workers whose slice encoder differs from the client's (another install, or wfab's files edited while the
    processes ran) would write other bytes under an equal manifest: the job refuses them, naming the module."""
    design, options = sparse_pair()
    expected = reference(tmp_path_factory, "sparse", design, **options)
    with_workers(client, 3)
    source = Path(png_stack.__file__).read_text()
    edited = source.replace("isal_zlib.compress(data, 1)", "isal_zlib.compress(data, 0)").replace(
        "zlib.compress(data, 1)", "zlib.compress(data, 0)")  # the same pixels, other bytes (44 of 61 files)
    assert edited != source
    (tmp_path / "png_stack.py").write_text(edited)
    client.run(_load_png_stack_from, str(tmp_path / "png_stack.py"))
    try:
        with pytest.raises(WorkerCodeError, match=r"wfab\.compilers\.shared\.png_stack differ"):
            wf.compile(design, target="inkjet", out=tmp_path / "out", client=client, **options)
    finally:
        client.run(_load_png_stack_from, None)
    assert not (tmp_path / "out").exists()
    no_leftovers(tmp_path)
    wf.compile(design, target="inkjet", out=tmp_path / "again", client=client, **options)  # their own code back
    assert fingerprint(tmp_path / "again") == expected


def _hold_back_ranges(latest: int, layers: int) -> None:
    """On a worker: the z-range from layer ``latest`` writes its slices only once every other range's are in place."""
    from wfab.compilers.cluster import task

    original = getattr(task, "_write_range_unheld", task.write_range)
    task._write_range_unheld = original

    def held(job, plan, slabs, k0, workers):
        others = [Path(job.staging) / task.slice_name(job.options.prefix, layer) for layer in range(layers)
                  if not latest <= layer < latest + 8]
        deadline = time.time() + 120
        while k0 == latest and not all(path.exists() for path in others) and time.time() < deadline:
            time.sleep(0.01)
        return original(job, plan, slabs, k0, workers)
    task.write_range = held


def _release_ranges() -> None:
    from wfab.compilers.cluster import task

    task.write_range = getattr(task, "_write_range_unheld", task.write_range)


@pytest.mark.parametrize("last", ["bottom", "top"])
def test_z_ranges_finishing_in_any_order_give_the_same_bytes(client, tmp_path, tmp_path_factory, last):
    """The range holding the first filled layer (bottom) or the top ones finishes last: the drop of empty
    layers, the renumbering and the padding do not depend on which worker finished when."""
    design, options = sparse_pair()
    expected = reference(tmp_path_factory, "sparse", design, **options)
    with_workers(client, 3)
    starts = list(range(0, 45, 8))
    latest = starts[0] if last == "bottom" else starts[-1]
    client.run(_hold_back_ranges, latest, 45)
    try:
        wf.compile(design, target="inkjet", out=tmp_path / "out", client=client, **options)
    finally:
        client.run(_release_ranges)
    assert fingerprint(tmp_path / "out") == expected
    first = expected[0]["first_layer"]  # a slice's time is when its range wrote it (moves keep it)
    written = {k0: (tmp_path / "out" / f"slice_{max(k0, first) - first:05d}.png").stat().st_mtime_ns for k0 in starts}
    assert written[latest] == max(written.values())  # (file times are coarse: a tie is allowed)


def _kill_a_busy_worker(client, stop: threading.Event) -> list[tuple[str, str]]:
    """Kill (SIGKILL) the first worker seen running a wfab task; [(its address, its name)]."""
    while not stop.is_set():
        busy = [address for address, keys in client.processing().items() if any("wfab-" in str(k) for k in keys)]
        if busy:
            name = client.scheduler_info()["workers"][busy[0]]["name"]
            pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
            os.kill(pid, signal.SIGKILL)
            return [(busy[0], name)]
        time.sleep(0.005)
    return []


def _replaced(client, address: str, name: str) -> str:
    """The new address of worker ``name`` once a new process has replaced the one killed at ``address``: its nanny
    restarts it, or, where that restart outlasted Dask's lost-worker timeout (15 s; seen under load) and the
    cluster closed the nanny, the cluster starts a new one of the same name. Fails after ``WORKER_START_S``."""
    deadline = time.time() + WORKER_START_S
    while True:
        by_name = {info["name"]: known for known, info in client.scheduler_info()["workers"].items()}
        if by_name.get(name, address) != address:
            return by_name[name]
        if name not in client.cluster.workers:  # the cluster gave up on the nanny: a new one, same name and spec
            client.cluster.scale(len(client.cluster.worker_spec))
        assert time.time() < deadline, f"no new process replaced worker {name} within {WORKER_START_S} s"
        time.sleep(0.1)


def test_worker_killed_mid_job_gives_the_same_output(client, tmp_path, tmp_path_factory):
    design = graded_bar(height=3.0)  # 56 layers: 7 chained z-ranges
    expected = reference(tmp_path_factory, "tall-ed", design, dither="error-diffusion", voxel=VOXEL)
    with_workers(client, 3)
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=lambda: killed.extend(_kill_a_busy_worker(client, stop)))
    killer.start()
    try:
        wf.compile(design, target="inkjet", out=tmp_path / "out", dither="error-diffusion", voxel=VOXEL, client=client)
    finally:
        stop.set()
        killer.join()
    assert killed, "no worker was seen running a task"
    assert fingerprint(tmp_path / "out") == expected
    (address, name), = killed
    assert _replaced(client, address, name) != address  # it really died, and a new process took its place
    with_workers(client, 3)


def test_a_local_cluster_waits_for_a_slow_worker_restart():
    """``--cluster local`` keeps a dead worker's nanny for 300 s, not Dask's 15 s (a restart under load took
    longer, and the cluster then closed the nanny and ran on with one worker fewer); the setting is its own."""
    import dask

    from wfab.compilers.cluster import cluster_client

    setting = "distributed.deploy.lost-worker-timeout"
    before = dask.config.get(setting)
    with cluster_client("local:1") as connected:
        assert dask.config.get(setting) == "300s" != before
        assert len(connected.scheduler_info()["workers"]) == 1
    assert dask.config.get(setting) == before


def test_two_workers_equal_single_process(client, tmp_path, tmp_path_factory):
    check_every_dither(client, tmp_path, tmp_path_factory, 2)


def test_colour_top_view_is_carried_between_z_ranges(client, tmp_path, tmp_path_factory):
    design = wf.sphere(1.2).with_attribute("color_rgba", wf.vec4(0.5 + 0.1 * wf.X, 0.3, 0.8 - 0.1 * wf.X, 1.0))
    expected = reference(tmp_path_factory, "colour", design, voxel=VOXEL)
    with_workers(client, 2)
    wf.compile(design, target="inkjet", out=tmp_path / "out", voxel=VOXEL, client=client)
    manifest, hashes = fingerprint(tmp_path / "out")
    assert (manifest, hashes) == expected and manifest["color_fidelity"]["pixels"] > 0


def test_sampled_data_reaches_each_worker_once(client, tmp_path, tmp_path_factory):
    import trimesh
    import warp

    from wfab.sampled.sources import mesh, volume

    torus = Path(warp.__file__).parent / "tests" / "assets" / "torus.nvdb"
    ring = volume(str(torus)).threshold(0.0, inside="below").with_attribute(
        "volume_fractions", wf.fractions(vero=0.7, agilus30=0.3))
    capsule = mesh(trimesh.creation.capsule(height=1.0, radius=0.5, count=[12, 12])).translate((1.0, 2.0, 3.0))
    design = wf.union(ring, capsule.with_attribute("volume_fractions", wf.fractions(vero=0.2, agilus30=0.8)))
    options = {"voxel": (PITCH[0] * 2, PITCH[1], PITCH[2] * 2), "min_slices": 0}
    expected = reference(tmp_path_factory, "sampled", design, **options)
    with_workers(client, 2)
    assert not client.cluster.scheduler.extensions["amm"].running  # it would drop and re-send replicas
    before = client.run(_unpacked)
    wf.compile(design, target="inkjet", out=tmp_path / "out", client=client, **options)
    assert fingerprint(tmp_path / "out") == expected
    from wfab.compilers.cluster.data import sampled_keys

    keys = sampled_keys(design)
    assert len(keys) == 3  # the NanoVDB grid, its level set densified by threshold, the mesh
    grown = {address: {key: count - before.get(address, {}).get(key, 0) for key, count in counts.items()}
             for address, counts in client.run(_unpacked).items()}
    assert all(grown[address].get(key, 0) <= 1 for address in grown for key in keys), grown
    assert all(sum(grown[address].get(key, 0) for address in grown) >= 1 for key in keys), grown


def _unpacked() -> dict:
    from wfab.compilers.cluster.data import UNPACKED

    return dict(UNPACKED)


def test_resume_after_the_client_died(client, tmp_path, tmp_path_factory):
    design = graded_bar(height=3.0)
    expected = reference(tmp_path_factory, "tall-ed", design, dither="error-diffusion", voxel=VOXEL)
    with_workers(client, 2)
    path = save_design(design, tmp_path / "bar.json")
    out = tmp_path / "out"
    voxel = ",".join(str(v) for v in VOXEL)
    command = [sys.executable, "-m", "wfab", "compile", str(path), "--target", "inkjet", "-o", str(out), "--quiet",
               "--cluster", client.scheduler.address, "--dither", "error-diffusion", "--voxel", voxel]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    staging = _wait_for_records(tmp_path, process, 2)
    process.kill()
    process.wait()
    time.sleep(0.5)
    done = finished_records(staging, "slice_", 5)
    stamps = {k0: (staging / f"slice_{k0:05d}.png").stat().st_mtime_ns for k0 in done}
    assert not out.exists() and done
    carries = sorted(path.name for path in (staging / ".wfab-tasks").glob("carry_*.npz"))
    assert len(carries) <= 2 and f"carry_{max(done):07d}.npz" in carries  # spent carried states are removed
    wf.compile(design, target="inkjet", out=out, dither="error-diffusion", voxel=VOXEL, client=client, resume=True)
    assert fingerprint(out) == expected
    assert {k0: (out / f"slice_{k0:05d}.png").stat().st_mtime_ns for k0 in done} == stamps  # not recomputed
    no_leftovers(tmp_path)


def _wait_for_records(parent: Path, process, count: int) -> Path:
    deadline = time.time() + 90
    while time.time() < deadline and process.poll() is None:
        for staging in parent.glob(".out.partial-cluster-*"):
            if len(list((staging / ".wfab-tasks").glob("task_*.npz"))) >= count:
                return staging
        time.sleep(0.02)
    pytest.fail("the cluster compile finished or failed before two tasks were recorded")


def test_one_worker_equals_single_process(client, tmp_path, tmp_path_factory):
    check_every_dither(client, tmp_path, tmp_path_factory, 1)


def test_an_error_on_a_worker_reaches_the_caller_and_leaves_nothing(client, tmp_path):
    from wfab.sampled.sources import volume

    hardness = volume(np.full((4, 4, 4), 70.0, np.float32), attribute="shore_hardness", spacing=0.5,
                      origin=(-1, -1, -0.5))
    design = wf.box((4.0, 3.0, 1.0)).with_attribute("shore_hardness", hardness.field())  # undefined off the data
    with pytest.raises(UndefinedAttributeError, match="volume_fractions"):
        wf.compile(design, target="inkjet", out=tmp_path / "out", voxel=VOXEL, client=client)
    assert not (tmp_path / "out").exists()
    no_leftovers(tmp_path)


def test_a_failed_jobs_folder_goes_although_a_running_task_makes_its_work_folder(tmp_path, monkeypatch):
    """After an error the client removes the job's folder while tasks still running elsewhere may make their work
    folders in it. A task that makes one after the removal listed ``.wfab-tasks`` (forced here, just before that
    folder is removed) left the job's folder behind in a shuffled run; the removal passes again until it is gone."""
    from wfab.compilers.cluster.job import remove_job_folder
    from wfab.compilers.cluster.records import records_folder

    staging = tmp_path / ".out.partial-cluster-0123"
    records_folder(staging).mkdir(parents=True)
    rmdir, made = os.rmdir, []

    def rmdir_after_a_task_made_its_folder(path, *args, **kwargs):
        if str(path).endswith(".wfab-tasks") and not made:
            made.append(records_folder(staging) / "work-0000000-0a1b2c3d")
            made[0].mkdir()  # as a task makes it: never its parents
            (made[0] / "slice_00000.png").write_bytes(b"x")
        return rmdir(path, *args, **kwargs)

    monkeypatch.setattr(os, "rmdir", rmdir_after_a_task_made_its_folder)
    remove_job_folder(staging)
    assert made and not staging.exists()


def test_cluster_values_and_unsupported_targets_are_clear_errors(tmp_path):
    assert parse_cluster("local") == ("local", None) and parse_cluster("local:3") == ("local", 3)
    assert parse_cluster("tcp://10.0.0.1:8786") == ("remote", None)
    for bad in ("local:0", "localhost", "10.0.0.1:8786"):
        with pytest.raises(PlanError, match="--cluster"):
            parse_cluster(bad)
    with pytest.raises(PlanError, match="resume applies to inkjet compiles"):  # in-process resume: test_resume.py
        wf.compile(graded_bar(), target="raster", out=tmp_path / "a", voxel=VOXEL, resume=True)


def test_raster_target_on_a_cluster_is_refused(client, tmp_path):
    with pytest.raises(PlanError, match="cluster compiles support the inkjet target"):
        wf.compile(graded_bar(), target="raster", out=tmp_path / "r", client=client)


def test_cli_bad_cluster_prints_one_line_and_exits_1(tmp_path, capsys):
    from wfab.cli import main

    path = save_design(graded_bar(), tmp_path / "bar.json")
    code = main(["compile", str(path), "--target", "inkjet", "-o", str(tmp_path / "o"), "--cluster", "nowhere"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and "neither local[:N] nor a scheduler address" in err[0]


def test_one_worker_per_gpu_sees_only_its_card():
    specs = worker_specs(None, gpus=4, cores=64)
    assert len(specs) == 4
    envs = [spec["options"]["env"] for spec in specs.values()]
    assert [env["CUDA_VISIBLE_DEVICES"] for env in envs] == ["0", "1", "2", "3"]
    assert {env["WFAB_CLUSTER_THREADS"] for env in envs} == {"16"}
    cpu = worker_specs(3, gpus=0, cores=2)
    assert len(cpu) == 3 and all("CUDA_VISIBLE_DEVICES" not in s["options"]["env"] for s in cpu.values())
    assert np.all([s["options"]["nthreads"] == 1 for s in cpu.values()])


def test_z_range_fidelity_sums_merge_bit_for_bit():
    from wfab.compilers.shared.fidelity import FidelityAccumulator
    from wfab.kernels.schedule import split_layers

    rng = np.random.default_rng(7)
    shape, names = (21, 10, 12), ("vero", "agilus30")
    requested = rng.dirichlet((1, 1), size=shape).astype(np.float32)
    inside = rng.random(shape) < 0.8
    labels = np.where(inside, 1 + (rng.random(shape) < requested[..., 1]), 0).astype(np.uint8)
    whole = FidelityAccumulator(names, shape)
    for z0 in range(0, 21, 5):
        whole.add(labels[z0:z0 + 5], requested[z0:z0 + 5], inside[z0:z0 + 5])
    ranges = split_layers(21, 3, 8)
    assert ranges == [(0, 8), (8, 16), (16, 21)]
    partials = []
    for k0, k1 in reversed(ranges):  # any order: merged sums are replayed in z order
        part = FidelityAccumulator(names, shape)
        part.start_at(k0)
        for z0 in range(k0, k1, 3):
            z1 = min(z0 + 3, k1)
            part.add(labels[z0:z1], requested[z0:z1], inside[z0:z1])
        partials.append(part.partial(k0, k1))
    assert FidelityAccumulator.merged(names, shape, partials).report() == whole.report()
    with pytest.raises(PlanError, match="multiple of 8"):
        FidelityAccumulator(names, shape).start_at(4)
    with pytest.raises(PlanError, match="expected 8"):
        FidelityAccumulator.merged(names, shape, partials[:1] + partials[2:])


def test_z_ranges_cover_the_grid_on_window_edges():
    from wfab.kernels.schedule import SlabPlan, split_layers

    for layers in (1, 7, 8, 9, 100, 14286):
        for parts in (1, 3, 256):
            ranges = split_layers(layers, parts, 8)
            assert ranges[0][0] == 0 and ranges[-1][1] == layers and len(ranges) <= parts
            assert all(a[1] == b[0] for a, b in zip(ranges, ranges[1:], strict=False))
            assert all(k0 % 8 == 0 and k1 > k0 for k0, k1 in ranges)
    assert SlabPlan(37, 16).window(8, 37, multiple=8).starts == [8, 24]
    with pytest.raises(PlanError, match="multiple of 8"):
        SlabPlan(37, 16).window(4, 37, multiple=8)
