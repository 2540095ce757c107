"""Fuzzing the JSON design loader and the volume / mesh readers (hypothesis, bounded and derandomised).

Whatever the bytes, a loader either returns its result or raises a typed :class:`~wfab.errors.WfabError`;
any other exception is a crash. Inputs are valid files mutated (truncated, bytes overwritten, fields replaced
by arbitrary JSON) plus arbitrary bytes under each suffix. ``WFAB_FUZZ_EXAMPLES`` raises the example count.
"""

from __future__ import annotations

import copy
import io
import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import wfab as wf
from wfab.design_files import from_json, to_json
from wfab.errors import WfabError
from wfab.sampled.volumes import read_mesh, read_volume

EXAMPLES = int(os.environ.get("WFAB_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

VALID_DESIGN = to_json(wf.union(
    wf.box((3, 2, 1)).with_attribute("volume_fractions", wf.fractions(agilus30=0.5, vero=0.5)),
    wf.sphere(1.5).translate((1, 0, 0)).with_attribute("shore_hardness", wf.linear(60, 80, (-1, 0, 0), (1, 0, 0))),
    k=0.5))

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=True) | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4),
    max_leaves=12)


def loads_or_typed_error(document) -> None:
    """Load; a design that loads must also describe and evaluate itself without an untyped crash."""
    from wfab.analysis.reference import evaluate
    from wfab.cli.explain import info

    try:
        design = from_json(document, "fuzz.json")
    except WfabError:
        return
    assert isinstance(design, wf.Shape)
    for use in (lambda: info(design), lambda: evaluate(design, np.zeros((4, 3)))):
        try:
            use()
        except WfabError:
            pass


@FUZZ
@given(st.data())
def test_json_loader_mutated_fields(data):
    document = copy.deepcopy(VALID_DESIGN)
    document = json.loads(json.dumps(document))  # tuples -> lists, as a file holds them
    for _ in range(data.draw(st.integers(1, 3))):
        node = data.draw(st.sampled_from(document["nodes"]))
        field_name = data.draw(st.sampled_from(["op", "static", "params", "children", "id", "name", "site"]))
        node[field_name] = data.draw(json_values)
    if data.draw(st.booleans()):
        document.pop("key", None)  # without the content key, the mutation is not caught by the key check
    loads_or_typed_error(document)


@FUZZ
@given(json_values)
def test_json_loader_arbitrary_documents(document):
    loads_or_typed_error(document)


@FUZZ
@given(st.data())
def test_json_loader_structural_edits(data):
    document = json.loads(json.dumps(VALID_DESIGN))
    nodes = document["nodes"]
    edit = data.draw(st.sampled_from(["drop", "duplicate", "reorder", "root"]))
    index = data.draw(st.integers(0, len(nodes) - 1))
    if edit == "drop":
        nodes.pop(index)
    elif edit == "duplicate":
        nodes.append(copy.deepcopy(nodes[index]))
    elif edit == "reorder":
        nodes.reverse()
    else:
        document["root"] = data.draw(json_values)
    document.pop("key", None)
    loads_or_typed_error(document)


# --- volume and mesh readers ------------------------------------------------------------------------

def _sample_files() -> dict[str, bytes]:
    import nibabel
    import trimesh
    import warp

    buffer = io.BytesIO()
    np.save(buffer, np.arange(60, dtype=np.float32).reshape(3, 4, 5))
    box = trimesh.creation.box(extents=(3, 2, 1))
    nifti = nibabel.Nifti1Image(np.arange(60, dtype=np.float32).reshape(3, 4, 5), np.eye(4)).to_bytes()
    rocks = (Path(warp.__file__).parent / "examples" / "assets" / "rocks.nvdb").read_bytes()
    files = {".npy": buffer.getvalue(), ".nii": nifti, ".nvdb": rocks[:65536],
             ".stl": box.export(file_type="stl"), ".obj": box.export(file_type="obj").encode(),
             ".ply": box.export(file_type="ply")}
    try:
        from pydicom.data import get_testdata_file

        files[".dcm"] = Path(get_testdata_file("MR_small.dcm")).read_bytes()
    except ImportError:
        pass
    return files


SAMPLES = _sample_files()
MESH_SUFFIXES = {".stl", ".obj", ".ply"}


def read_or_typed_error(path: Path) -> None:
    reader = read_mesh if path.suffix in MESH_SUFFIXES else read_volume
    try:
        reader(path)
    except WfabError:
        pass


@st.composite
def mutated(draw) -> tuple[str, bytes]:
    suffix = draw(st.sampled_from(sorted(SAMPLES)))
    data = bytearray(SAMPLES[suffix])
    kind = draw(st.sampled_from(["truncate", "overwrite", "both", "random"]))
    if kind == "random":
        return suffix, draw(st.binary(max_size=2048))
    if kind in ("overwrite", "both"):
        for _ in range(draw(st.integers(1, 8))):
            start = draw(st.integers(0, len(data) - 1))
            patch = draw(st.binary(min_size=1, max_size=16))
            data[start:start + len(patch)] = patch
    if kind in ("truncate", "both"):
        data = data[: draw(st.integers(0, len(data)))]
    return suffix, bytes(data)


@FUZZ
@given(mutated())
def test_readers_raise_only_typed_errors(tmp_path_factory, case):
    suffix, data = case
    path = tmp_path_factory.mktemp("fuzz") / f"input{suffix}"
    path.write_bytes(data)
    read_or_typed_error(path)


@pytest.mark.parametrize("suffix", sorted(SAMPLES))
def test_unmutated_samples_read(tmp_path, suffix):
    """The fuzz seeds themselves are valid, so the mutations start from files the readers accept."""
    path = tmp_path / f"input{suffix}"
    path.write_bytes(SAMPLES[suffix] if suffix != ".nvdb" else
                     (Path(__import__("warp").__file__).parent / "examples" / "assets" / "rocks.nvdb").read_bytes())
    (read_mesh if suffix in MESH_SUFFIXES else read_volume)(path)
