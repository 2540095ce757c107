"""FE files through meshio: an Abaqus/CalculiX deck (``model.inp``), XDMF + HDF5 and VTU with cell fields.

The deck holds the mesh (meshio's Abaqus writer: ``*NODE``, ``*ELEMENT``, ``*ELSET``, ``*NSET``), then one
``*MATERIAL`` (``*ELASTIC``, ``*DENSITY``) and ``*SOLID SECTION`` per element set: per modulus bin or per element.
Units are consistent for mm: N, MPa, tonne/mm^3. With a load case, ``*BOUNDARY`` and a ``*STEP`` with ``*STATIC``,
``*CLOAD`` (consistent nodal forces of a uniform traction) and ``*NODE PRINT`` of the loaded face's displacements.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wfab.compilers.fea.mesh import HexMesh
from wfab.errors import MissingDependencyError
from wfab.translation.calibration.mechanics import G_PER_CM3_TO_TONNE_PER_MM3

FACE_SETS = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")


def require_meshio():
    """meshio, or a MissingDependencyError naming the extra."""
    try:
        import meshio
    except ImportError as error:
        raise MissingDependencyError("the fea target writes its files through meshio", "meshio",
                                     "pip install 'wfab[fea]' (meshio, h5py)") from error
    return meshio


@dataclass
class MaterialSets:
    """Element sets with one material each: ``members`` element indices, and (E, nu, rho) per set."""

    members: list[np.ndarray]
    modulus: np.ndarray
    poisson_ratio: np.ndarray
    density: np.ndarray
    assignment: np.ndarray  # (E,) the set of each element


def material_sets(modulus: np.ndarray, poisson: np.ndarray, density: np.ndarray, mode: str, bins: int) -> MaterialSets:
    """Group elements into materials: one per element, or per log-spaced modulus bin (bin means)."""
    if mode == "per-element":
        assignment = np.arange(len(modulus))
    else:
        logs = np.log(np.maximum(modulus, 1e-12))
        span = logs.max() - logs.min()
        assignment = np.zeros(len(modulus), np.int64) if span < 1e-12 else \
            np.minimum(((logs - logs.min()) / span * bins).astype(np.int64), bins - 1)
        assignment = np.unique(assignment, return_inverse=True)[1]
    count = int(assignment.max()) + 1
    members = [np.flatnonzero(assignment == s) for s in range(count)] if mode != "per-element" else \
        [np.array([e]) for e in range(len(modulus))]
    mean = lambda values: np.array([values[m].mean() for m in members])  # noqa: E731
    return MaterialSets(members, mean(modulus), mean(poisson), mean(density), assignment)


@dataclass
class LoadCase:
    """Held (node, dof) pairs, the loaded nodes with their forces (N), and the face names for the report."""

    held: list[tuple[int, int]]
    loaded_nodes: np.ndarray
    forces: np.ndarray
    fixed: str
    loaded: str


def meshio_mesh(mesh: HexMesh, cell_fields: dict[str, np.ndarray], sets: MaterialSets | None = None):
    """The meshio mesh with cell fields and, with ``sets``, box-face node sets ``N<FACE>`` and material element sets
    ``EM<n>``."""
    point_sets, cell_sets = {}, {}
    if sets is not None:
        point_sets = {f"N{face.upper()}": mesh.face_nodes(face) for face in FACE_SETS}
        cell_sets = {f"EM{s + 1}": [members] for s, members in enumerate(sets.members)}
    return require_meshio().Mesh(mesh.points, [("hexahedron", mesh.cells)], point_sets=point_sets,
                                 cell_sets=cell_sets, cell_data={n: [np.asarray(v)] for n, v in cell_fields.items()})


def write_inp(path: Path, mesh, sets: MaterialSets, element_type: str, load: LoadCase | None) -> None:
    """The CalculiX/Abaqus deck: meshio's mesh, then materials, sections and the load case."""
    meshio = require_meshio()
    plain = meshio.Mesh(mesh.points, mesh.cells, point_sets=mesh.point_sets, cell_sets=mesh.cell_sets)
    meshio.abaqus.write(path, plain, float_fmt=".10e")  # CalculiX reads at most 20 characters a field
    text = path.read_text().replace("*ELEMENT, TYPE=C3D8RH", f"*ELEMENT, TYPE={element_type}", 1)
    blocks = [text.rstrip("\n"), *_materials(sets)]
    if load is not None:
        blocks.extend(_load_case(load))
    path.write_text("\n".join(blocks) + "\n")


def _materials(sets: MaterialSets) -> list[str]:
    lines = []
    for s in range(len(sets.members)):
        lines += [f"*MATERIAL, NAME=M{s + 1}", "*ELASTIC", f"{sets.modulus[s]:.9e}, {sets.poisson_ratio[s]:.6f}",
                  "*DENSITY", f"{sets.density[s] * G_PER_CM3_TO_TONNE_PER_MM3:.9e}",
                  f"*SOLID SECTION, ELSET=EM{s + 1}, MATERIAL=M{s + 1}"]
    return lines


def _load_case(load: LoadCase) -> list[str]:
    lines = ["*BOUNDARY", *(f"{node + 1}, {dof}, {dof}, 0.0" for node, dof in load.held)]
    lines += ["*STEP", "*STATIC", "*CLOAD"]
    for node, force in zip(load.loaded_nodes, load.forces, strict=True):
        lines += [f"{node + 1}, {dof + 1}, {force[dof]:.9e}" for dof in range(3) if force[dof] != 0.0]
    lines += [f"*NODE PRINT, NSET=N{load.loaded.upper()}", "U", "*NODE FILE", "U", "*EL FILE", "S, E", "*END STEP"]
    return lines


def write_cell_files(folder: Path, mesh, formats: list[str]) -> list[str]:
    """``model.xdmf`` + ``model.h5`` and/or ``model.vtu``; returns the names written."""
    meshio, written = require_meshio(), []
    if "xdmf" in formats:
        meshio.xdmf.write(folder / "model.xdmf", mesh, data_format="HDF", compression="gzip")
        written += ["model.xdmf", "model.h5"]
    if "vtu" in formats:
        meshio.vtu.write(folder / "model.vtu", mesh, binary=True, compression="zlib")
        written.append("model.vtu")
    return written
