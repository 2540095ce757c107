"""The 3MF core both slicer layouts share: the package parts and one object whose mesh concatenates its parts.

3MF (3D Manufacturing Format, core specification 1.x) is a zip holding ``[Content_Types].xml``,
``_rels/.rels`` and the model ``3D/3dmodel.model``. Vendors add their settings under ``Metadata/``.
Archives are deflated with fixed member timestamps (same input, same bytes) and written to a hidden
``<name>.partial-XXXX`` sibling that replaces the output only when complete. Coordinates are mm.
"""

from __future__ import annotations

import os
import secrets
import zipfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from wfab.errors import CompileCancelled, OutputError

CORE_NS = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
MODEL_TYPE = "http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"
FIXED_DATE = (1980, 1, 1, 0, 0, 0)

CONTENT_TYPES = """<?xml version="1.0" encoding="UTF-8"?>
<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">
 <Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>
 <Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>
 <Default Extension="png" ContentType="image/png"/>
</Types>
"""

RELS = f"""<?xml version="1.0" encoding="UTF-8"?>
<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">
 <Relationship Target="/3D/3dmodel.model" Id="rel-1" Type="{MODEL_TYPE}"/>
</Relationships>
"""

Member = tuple[str, "bytes | str"]


def vertex_lines(vertices: np.ndarray) -> str:
    """``<vertex x y z/>`` lines (mm, 6 significant digits), formatted in one C-level operation."""
    rows = np.asarray(vertices, np.float64)
    return ('    <vertex x="%.6g" y="%.6g" z="%.6g"/>\n' * len(rows)) % tuple(rows.ravel().tolist())


def triangle_lines(faces: np.ndarray) -> str:
    """``<triangle v1 v2 v3/>`` lines."""
    rows = np.asarray(faces, np.int64)
    return ('    <triangle v1="%d" v2="%d" v3="%d"/>\n' * len(rows)) % tuple(rows.ravel().tolist())


def concatenate(parts: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int]]]:
    """One vertex and face list from ``(vertices, faces)`` parts, and each part's inclusive triangle range."""
    vertices, faces, ranges = [], [], []
    vertex_base = face_base = 0
    for part_vertices, part_faces in parts:
        vertices.append(part_vertices)
        faces.append(part_faces + vertex_base)
        ranges.append((face_base, face_base + len(part_faces) - 1))
        vertex_base += len(part_vertices)
        face_base += len(part_faces)
    return np.concatenate(vertices), np.concatenate(faces), ranges


def mesh_object_xml(object_id: int, vertices: np.ndarray, faces: np.ndarray) -> str:
    """One ``<object type="model">`` holding a mesh (vertices in mm, faces counter-clockwise from outside)."""
    return (f'  <object id="{object_id}" type="model">\n   <mesh>\n    <vertices>\n{vertex_lines(vertices)}'
            f"    </vertices>\n    <triangles>\n{triangle_lines(faces)}    </triangles>\n   </mesh>\n  </object>\n")


def model_document(resources_xml: str, build_xml: str, metadata: dict[str, str], namespaces: dict[str, str],
                   required_extensions: str = "") -> str:
    """A 3MF model part: metadata, resources and build.

    Args:
        resources_xml: The ``<object>`` elements.
        build_xml: The ``<item>`` elements.
        metadata: ``<metadata name=...>`` entries.
        namespaces: Extra ``xmlns:prefix`` declarations.
        required_extensions: Value of ``requiredextensions`` (e.g. ``p`` for the production extension).
    """
    ns = "".join(f" xmlns:{prefix}={quoteattr(uri)}" for prefix, uri in namespaces.items())
    if required_extensions:
        ns += f" requiredextensions={quoteattr(required_extensions)}"
    meta = "".join(f" <metadata name={quoteattr(k)}>{_text(v)}</metadata>\n" for k, v in metadata.items())
    head = f'<model unit="millimeter" xml:lang="en-US" xmlns="{CORE_NS}"{ns}>'
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n{head}\n'
            f"{meta} <resources>\n{resources_xml} </resources>\n <build>\n{build_xml} </build>\n</model>\n")


def build_item(object_id: int, transform: Sequence[float]) -> str:
    """A printable ``<item>`` placing ``object_id`` by a 3MF transform (12 numbers, see :func:`translation`)."""
    matrix = " ".join(f"{value:.6g}" for value in transform)
    return f'  <item objectid="{object_id}" transform="{matrix}" printable="1"/>\n'


def model_xml(vertices: np.ndarray, faces: np.ndarray, transform: Sequence[float], metadata: dict[str, str],
              namespaces: dict[str, str]) -> str:
    """A model of one mesh object (id 1) placed by one build item."""
    return model_document(mesh_object_xml(1, vertices, faces), build_item(1, transform), metadata, namespaces)


def _text(value: str) -> str:
    return str(value).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def translation(offset: Sequence[float]) -> list[float]:
    """A 3MF transform that only translates by ``offset`` mm: ``m00 m01 m02 m10 m11 m12 m20 m21 m22 tx ty tz``."""
    return [1, 0, 0, 0, 1, 0, 0, 0, 1, *(float(v) for v in offset)]


def write_package(path: Path, members: Iterable[Member]) -> Path:
    """Write a deflated 3MF package (fixed timestamps) to ``path`` through a temporary sibling.

    Raises:
        OutputError: The file cannot be written (the partial file is removed).
        CompileCancelled: Interrupted with Ctrl-C (the partial file is removed).
    """
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial-{secrets.token_hex(4)}")
    try:
        with open(partial, "xb") as stream, zipfile.ZipFile(stream, "w", zipfile.ZIP_DEFLATED,
                                                            allowZip64=True) as archive:
            for name, content in members:
                info = zipfile.ZipInfo(name, FIXED_DATE)
                info.compress_type, info.external_attr = zipfile.ZIP_DEFLATED, 0o644 << 16
                archive.writestr(info, content.encode() if isinstance(content, str) else content, compresslevel=1)
        os.replace(partial, path)
    except OSError as error:
        partial.unlink(missing_ok=True)
        raise OutputError(f"cannot write the project: {error.strerror or error}", str(error.filename or path),
                          "check the folder is writable and the disk has space") from error
    except KeyboardInterrupt as interrupt:
        partial.unlink(missing_ok=True)
        raise CompileCancelled("compile cancelled; no output was written", str(path),
                               "run it again to produce the output") from interrupt
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    return path
