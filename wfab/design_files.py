"""Design files: a Python file that defines ``design``, or a JSON document of the node graph.

JSON layout: ``{"wfab_design": 1, "root": <id>, "nodes": [{"id", "op", "static", "params", "children",
"name"}]}``; shared sub-graphs are stored once. Loading rebuilds nodes with the same content key.
"""

from __future__ import annotations

import json
import math
import os
import runpy
import signal
import tempfile
import threading
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from wfab.design.geometry import Shape, root_node
from wfab.design.ir import Node, is_op

from .errors import DesignError, DesignFileError, WfabError

FORMAT_VERSION = 1
MAX_DEPTH = 250  # levels of nesting the recursive passes (bounds, lowering, keys) handle within Python's stack
MAX_NODES = 5000  # a 4000-node union already takes minutes and over a GB to compile on two cores
LOAD_TIMEOUT_ENV = "WFAB_LOAD_TIMEOUT_S"
DEFAULT_LOAD_TIMEOUT_S = 300.0


def _tuples(value):
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def to_json(design: Shape) -> dict:
    """The design graph as a JSON-ready dict."""
    ids: dict[str, int] = {}
    nodes: list[dict] = []
    for node in design.node.walk():
        if node.key in ids:
            continue
        ids[node.key] = len(nodes)
        nodes.append({"id": len(nodes), "op": node.op, "static": node.static, "params": list(node.params),
                      "children": [ids[c.key] for c in node.children], "name": node.name, "site": node.site})
    return {"wfab_design": FORMAT_VERSION, "key": design.key, "root": ids[design.node.key], "nodes": nodes}


def graph_size(design) -> tuple[int, int]:
    """``(levels of nesting, distinct nodes)`` of a design graph (a lone primitive is ``(1, 1)``), without recursion."""
    depth: dict[int, int] = {}
    for node in root_node(design).walk():
        depth[id(node)] = 1 + max((depth[id(child)] for child in node.children), default=0)
    return depth[id(root_node(design))], len(depth)


def check_graph(design, where: str = ""):
    """Return ``design`` if its graph nests at most :data:`MAX_DEPTH` levels and has at most :data:`MAX_NODES`
    nodes (one generated kernel holds the whole graph: compile time and memory grow with it).

    Raises:
        DesignError: The graph is deeper or larger (the message gives both numbers).
    """
    depth, nodes = graph_size(design)
    where = where or root_node(design).label()
    if depth > MAX_DEPTH:
        raise DesignError(f"the design graph is {depth} levels deep; wfab handles at most {MAX_DEPTH}", where,
                          "combine many parts flat (wf.union(*parts)) instead of nesting one operation per part")
    if nodes > MAX_NODES:
        raise DesignError(f"the design graph has {nodes} nodes; one kernel holds at most {MAX_NODES}", where,
                          "turn repeated parts into a mesh (wf.mesh) or a sampled volume (wf.volume), or a lattice")
    return design


def from_json(document: dict, source: str = "<json>") -> Shape:
    """Rebuild a design from :func:`to_json` output.

    Raises:
        DesignFileError: Not a wfab design document, unknown ops, malformed entries or a content key that does
            not match the nodes (a tampered file).
    """
    if not isinstance(document, dict):
        raise DesignFileError(f"not a wfab design document (a JSON {type(document).__name__}, not an object)",
                              where=source, hint="a design file is a JSON object written by wf.save_design")
    if document.get("wfab_design") != FORMAT_VERSION:
        raise DesignFileError(f"not a wfab design document (wfab_design = {document.get('wfab_design')!r})",
                              where=source, hint=f"expected a file written by wfab (format {FORMAT_VERSION})")
    built: dict[int, Node] = {}
    try:
        for entry in document["nodes"]:
            if not isinstance(entry, dict) or not isinstance(entry["op"], str) or not is_op(entry["op"]):
                raise DesignFileError(f"unknown op {entry['op']!r} in node {entry.get('id')!r}", where=source,
                                      hint="the file was written by a newer wfab")
            children = tuple(built[c] for c in entry["children"])
            node = Node(entry["op"], _tuples(entry["static"]), tuple(entry["params"]), children,
                        name=str(entry.get("name", "")), site=str(entry.get("site") or source))
            if not all(math.isfinite(p) for p in node.params):
                raise DesignFileError(f"node {entry['id']!r} ({entry['op']}) holds a non-finite number", where=source,
                                      hint="numbers in a design are finite; the file was edited or corrupted")
            built[entry["id"]] = node
        root = built[document["root"]]
    except DesignFileError:
        raise
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        if isinstance(exc, WfabError):
            raise DesignFileError(f"malformed design document: {exc.what}", where=source,
                                  hint="the file is truncated or was edited by hand") from exc
        raise DesignFileError(f"malformed design document ({type(exc).__name__}: {str(exc)[:200]})", where=source,
                              hint="the file is truncated or was edited by hand") from exc
    check_graph(root, source)
    if "key" in document and document["key"] != root.key:
        raise DesignFileError("design content key does not match its nodes", where=source,
                              hint="the file was edited or corrupted; re-export it from the source design")
    return _check_evaluates(Shape(root), source)


def _check_evaluates(design: Shape, source: str) -> Shape:
    """Dry-run the bounds and the numpy reference at one point: nodes whose arguments do not fit their op
    (a hand-edited file without its content key) fail here, named, instead of deep inside a compile.
    Typed errors (an unbounded body, undefined attributes) are left to the consumer."""
    from wfab.analysis.reference import evaluate

    for check in (design.bounds, lambda: evaluate(design, [[0.0, 0.0, 0.0]])):
        try:
            check()
        except WfabError:
            pass
        except Exception as exc:
            raise _malformed(exc, source) from exc
    return design


def _malformed(exc: Exception, source: str) -> DesignFileError:
    return DesignFileError(f"the design's nodes do not fit their ops ({type(exc).__name__}: {str(exc)[:160]})",
                           where=source, hint="the file was edited by hand; re-export it from the source design")


def save_design(design: Shape, path: str | Path) -> Path:
    """Write a design as JSON (atomically: temporary sibling, then rename)."""
    path = Path(path)
    text = json.dumps(to_json(design), indent=1)
    handle, temp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".partial")
    with os.fdopen(handle, "w") as stream:
        stream.write(text)
    os.replace(temp, path)
    return path


_WORKFLOWS: dict[str, str | None] = {}


def design_workflow(path: str | Path) -> str | None:
    """The ``workflow = "..."`` a loaded ``.py`` design file names (its material system), if any."""
    workflow = _WORKFLOWS.get(str(Path(path).resolve()))
    return str(workflow) if workflow else None


MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off", ".3mf", ".glb", ".gltf")
VOLUME_SUFFIXES = (".nii", ".nii.gz", ".nvdb", ".vdb", ".npy", ".dcm")
DESIGN_KINDS = ("a .py file defining `design`, a .json design, a mesh (" + ", ".join(MESH_SUFFIXES) + ") or a volume ("
                + ", ".join(VOLUME_SUFFIXES) + ")")


def load_design(path: str | Path) -> Shape:
    """Load a design by what the file is: a ``.py`` file (defining ``design``), a ``.json`` document, a mesh
    (``wf.mesh``) or a volume (``wf.volume``); any other file is refused without being run."""
    path = Path(path)
    if not path.is_file():
        raise DesignFileError(f"design file {str(path)!r} does not exist", where=str(path),
                              hint=f"give the path of {DESIGN_KINDS}")
    name = path.name.lower()
    if name.endswith(".json"):
        return from_json(_read_json(path), str(path))
    if name.endswith(MESH_SUFFIXES):
        from wfab.sampled.sources import mesh

        return mesh(path)
    if name.endswith(VOLUME_SUFFIXES):
        from wfab.sampled.sources import volume

        return volume(path)
    if not name.endswith(".py"):
        raise DesignFileError(f"{path.name!r} is not a design file (not .py, .json, a mesh or a volume)",
                              where=str(path), hint=f"give {DESIGN_KINDS}")
    return _run_design_file(path)


def _run_design_file(path: Path) -> Shape:
    try:
        with _load_timeout(path):
            namespace = runpy.run_path(str(path), run_name="wfab_design")
    except WfabError:
        raise
    except RecursionError as exc:
        raise DesignFileError("the design file recursed too deeply while building the design", where=str(path),
                              hint="combine many parts flat (wf.union(*parts)) instead of nesting") from exc
    except SyntaxError as exc:
        raise DesignFileError(f"syntax error: {exc.msg}", where=f"{path}:{exc.lineno}") from exc
    except Exception as exc:
        frame = next((f for f in reversed(traceback.extract_tb(exc.__traceback__)) if f.filename == str(path)), None)
        where = f"{path}:{frame.lineno}" if frame else str(path)
        raise DesignFileError(f"the design file raised {type(exc).__name__}: {exc}", where=where) from exc
    design = namespace.get("design")
    _WORKFLOWS[str(path.resolve())] = namespace.get("workflow")
    if not isinstance(design, Shape):
        raise DesignFileError("the design file does not define `design` as a wfab shape", where=str(path),
                              hint="end the file with `design = <your shape>`")
    return check_graph(design, str(path))


def _read_json(path: Path):
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise DesignFileError("the JSON design file is not UTF-8 text", where=str(path),
                              hint="the file is corrupt or not a design") from exc
    except json.JSONDecodeError as exc:
        raise DesignFileError(f"invalid JSON ({exc.msg} at line {exc.lineno})", where=str(path)) from exc
    except RecursionError as exc:
        raise DesignFileError("the JSON design nests too deeply to read", where=str(path),
                              hint="the file is corrupt or not a design") from exc
    except OSError as exc:
        raise DesignFileError(f"cannot read the design file: {exc.strerror or exc}", where=str(path)) from exc


@contextmanager
def _load_timeout(path: Path) -> Iterator[None]:
    """Stop a design file that runs longer than ``$WFAB_LOAD_TIMEOUT_S`` seconds (default 300; 0 disables).

    Uses SIGALRM, so it applies in the main thread on POSIX only; elsewhere the file runs unbounded.
    """
    try:
        seconds = float(os.environ.get(LOAD_TIMEOUT_ENV, DEFAULT_LOAD_TIMEOUT_S))
    except ValueError:
        seconds = DEFAULT_LOAD_TIMEOUT_S
    usable = seconds > 0 and hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    if not usable:
        yield
        return

    def expire(signum, frame):
        raise DesignFileError(f"the design file did not finish loading within {seconds:g} s", where=str(path),
                              hint=f"look for an endless loop; set {LOAD_TIMEOUT_ENV} for designs that need longer")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
