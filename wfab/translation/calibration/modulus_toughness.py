"""J750 modulus + toughness -> (soft Agilus30, rigid Vero, liquid) volume fractions (Smith et al. 2024).

The forward model (``data/j750_modulus_toughness_forward.json``) gives ``log10 E`` and
``log10 toughness`` as polynomials in the soft and rigid fractions ``(s, r)``, over the band
``s, r >= 0``, ``liquid = 1 - s - r``, ``0 <= liquid <= 0.30``. The inverse is shipped as a regular
:class:`~wfab.translation.calibration.tables.Table2D` (``data/j750_modulus_toughness_table.json``):

- axis 0 (``i``): modulus E, 128 nodes log10-spaced over 0.1-3162 MPa (interpolation linear in
  ``log10 E``); axis 1 (``j``): toughness, 128 nodes linear over 0-6.5 MJ/m3; axis 2: ``(soft,
  rigid, liquid)``.
- ``valid[i, j]`` is True where the node is reachable. A query is defined only when all four
  corners of its cell are valid (see :meth:`Table2D.evaluate`); bilinear blending of valid
  corners keeps ``soft + rigid + liquid = 1`` and ``liquid <= 0.30``.

:func:`build_modulus_toughness_table` regenerates the table deterministically: dense sampling of
the feasible band, nearest-sample seeds, a vectorised projected Newton solve, then scipy
``least_squares`` (bounded) for the nodes Newton leaves unconverged near the band's edge.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from wfab.errors import DesignError, DesignFileError, OutOfRangeError
from wfab.translation.calibration.model_info import ModelInfo, apply_range_policy, describe_location, parameters_hash
from wfab.translation.calibration.table_files import load_table2d, save_table2d, table2d_to_json
from wfab.translation.calibration.tables import AxisSpec, PolynomialSurface, Table2D

DATA_DIR = Path(__file__).parent / "data"
FORWARD_FILE = DATA_DIR / "j750_modulus_toughness_forward.json"
TABLE_FILE = DATA_DIR / "j750_modulus_toughness_table.json"
MODEL_NAME = "j750_modulus_toughness"
MODEL_VERSION = 1
OUTPUTS = ("soft_fraction", "rigid_fraction", "liquid_fraction")
SOLVED_TOLERANCE = 1e-10  # max |log10 residual| for a node to count as reachable
TABLE_DECIMALS = 10
REFINE_BELOW = 2e-3  # nodes Newton leaves this close get a bounded least-squares solve


@dataclass(frozen=True)
class MixtureForwardModel:
    """Forward model ``(s, r) -> (E, toughness)`` with its feasible band and table grid.

    Attributes:
        modulus: Surface giving ``log10 E[MPa]`` over ``(s, r)``.
        toughness: Surface giving ``log10 toughness[MJ/m3]`` over ``(s, r)``.
        liquid_max: Largest allowed liquid fraction ``1 - s - r``.
        modulus_axis: Table axis for E.
        toughness_axis: Table axis for toughness.
        provenance: Source, units, range.
    """

    modulus: PolynomialSurface
    toughness: PolynomialSurface
    liquid_max: float
    modulus_axis: AxisSpec
    toughness_axis: AxisSpec
    provenance: dict


def load_forward_model(path: str | Path | None = None) -> MixtureForwardModel:
    """Load the forward model JSON (built-in by default).

    Raises:
        DesignFileError: Naming the file and the bad key.
    """
    path = Path(FORWARD_FILE if path is None else path)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
        surfaces = {item["output_name"]: _surface(item) for item in document["surfaces"]}
        axes = {name: AxisSpec(name=name, **spec) for name, spec in document["table_grid"].items()}
        return MixtureForwardModel(
            surfaces["modulus"],
            surfaces["toughness"],
            float(document["liquid_max"]),
            axes["modulus"],
            axes["toughness"],
            dict(document["provenance"]),
        )
    except json.JSONDecodeError as error:
        raise DesignFileError(f"invalid JSON: {error.msg}", f"{path}:{error.lineno}") from error
    except (OSError, KeyError, TypeError, ValueError, DesignError) as error:
        raise DesignFileError(
            f"bad mixture forward model: {error!r}",
            str(path),
            "needs surfaces 'modulus' and 'toughness', liquid_max, table_grid, provenance",
        ) from error


def _surface(item: dict) -> PolynomialSurface:
    return PolynomialSurface(
        name=item["output_name"],
        exponents=tuple(tuple(map(int, pair)) for pair in item["exponents"]),
        coefficients=tuple(map(float, item["coefficients"])),
        output_name=item["output_name"],
        output_units=item["output_units"],
        log10_output=bool(item.get("log10_output", True)),
    )


@lru_cache(maxsize=1)
def _builtin_forward() -> MixtureForwardModel:
    return load_forward_model()


def forward_modulus_toughness(
    soft: np.ndarray, rigid: np.ndarray, model: MixtureForwardModel | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Float64 forward model: fractions -> ``(E MPa, toughness MJ/m3)`` (no band check)."""
    model = model or _builtin_forward()
    return model.modulus.evaluate(soft, rigid), model.toughness.evaluate(soft, rigid)


def _fractions(liquid: np.ndarray, soft_share: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Band parameterisation: ``s = (1 - l) w``, ``r = (1 - l)(1 - w)`` with ``l, w`` in boxes."""
    return (1.0 - liquid) * soft_share, (1.0 - liquid) * (1.0 - soft_share)


def _residual_and_jacobian(
    model: MixtureForwardModel, liquid: np.ndarray, share: np.ndarray, target: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Residual ``(n, 2)`` in log10 units and Jacobian ``(n, 2, 2)`` w.r.t. ``(l, w)``."""
    soft, rigid = _fractions(liquid, share)
    residual = (
        np.stack([model.modulus.exponent(soft, rigid), model.toughness.exponent(soft, rigid)], -1) - target
    )
    chain = np.array([[-share, 1.0 - liquid], [share - 1.0, liquid - 1.0]])  # d(s, r) / d(l, w)
    rows = [np.stack(surface.gradient(soft, rigid), -1) for surface in (model.modulus, model.toughness)]
    jacobian = np.stack([np.einsum("nk,kmn->nm", row, chain) for row in rows], axis=1)
    return residual, jacobian


def _seed(model: MixtureForwardModel, target: np.ndarray, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Nearest dense sample of the band (in log10 E, log10 T) for each target."""
    liquid, share = np.meshgrid(
        np.linspace(0.0, model.liquid_max, samples // 4 + 1),
        np.linspace(0.0, 1.0, samples + 1),
        indexing="ij",
    )
    soft, rigid = _fractions(liquid.ravel(), share.ravel())
    image = np.stack([model.modulus.exponent(soft, rigid), model.toughness.exponent(soft, rigid)], -1)
    from scipy.spatial import cKDTree  # imported here: table builds only, keeps `import wfab` fast

    _, nearest = cKDTree(image).query(target)
    return liquid.ravel()[nearest], share.ravel()[nearest]


def _newton(
    model: MixtureForwardModel,
    target: np.ndarray,
    liquid: np.ndarray,
    share: np.ndarray,
    iterations: int = 40,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised projected Newton; returns ``(l, w, max |residual|)``."""
    for _ in range(iterations):
        residual, jacobian = _residual_and_jacobian(model, liquid, share, target)
        step = np.linalg.solve(jacobian, -residual[..., None])[..., 0]
        liquid = np.clip(liquid + step[:, 0], 0.0, model.liquid_max)
        share = np.clip(share + step[:, 1], 0.0, 1.0)
    residual, _ = _residual_and_jacobian(model, liquid, share, target)
    return liquid, share, np.abs(residual).max(axis=1)


def _refine(
    model: MixtureForwardModel, target: np.ndarray, liquid: float, share: float
) -> tuple[float, float, float]:
    """Bounded least squares from one seed; returns ``(l, w, max |residual|)``."""

    def residual(x: np.ndarray) -> np.ndarray:
        return _residual_and_jacobian(model, x[:1], x[1:], target[None])[0][0]

    def jacobian(x: np.ndarray) -> np.ndarray:
        return _residual_and_jacobian(model, x[:1], x[1:], target[None])[1][0]

    from scipy.optimize import least_squares  # imported here: table builds only

    result = least_squares(
        residual,
        [liquid, share],
        jac=jacobian,
        bounds=([0.0, 0.0], [model.liquid_max, 1.0]),
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        method="trf",
    )
    return float(result.x[0]), float(result.x[1]), float(np.abs(result.fun).max())


def solve_fractions(
    modulus: np.ndarray, toughness: np.ndarray, model: MixtureForwardModel | None = None, samples: int = 400
) -> tuple[np.ndarray, np.ndarray]:
    """Invert the forward model exactly at each ``(E, toughness)``.

    Args:
        modulus: Target E in MPa (1-D).
        toughness: Target toughness in MJ/m3 (1-D, same length).
        model: Forward model (default: built-in).
        samples: Dense sampling density of the band (soft-share direction).

    Returns:
        ``(fractions (n, 3) of soft, rigid, liquid, reachable (n,))``; NaN where unreachable.
    """
    model = model or _builtin_forward()
    modulus, toughness = np.broadcast_arrays(
        np.asarray(modulus, float).ravel(), np.asarray(toughness, float).ravel()
    )
    positive = (modulus > 0) & (toughness > 0)
    target = np.log10(np.stack([np.where(positive, modulus, 1.0), np.where(positive, toughness, 1.0)], -1))
    liquid, share = _seed(model, target, samples)
    liquid, share, error = _newton(model, target, liquid, share)
    for index in np.flatnonzero(positive & (error > SOLVED_TOLERANCE) & (error < REFINE_BELOW)):
        liquid[index], share[index], error[index] = _refine(model, target[index], liquid[index], share[index])
    reachable = positive & (error <= SOLVED_TOLERANCE)
    soft, rigid = _fractions(liquid, share)
    fractions = np.stack([soft, rigid, 1.0 - soft - rigid], -1)
    return np.where(reachable[:, None], fractions, np.nan), reachable


def build_modulus_toughness_table(model: MixtureForwardModel | None = None) -> Table2D:
    """Solve every node of the table grid (deterministic; ~1 s). Values rounded as shipped."""
    model = model or _builtin_forward()
    grid_e, grid_t = np.meshgrid(model.modulus_axis.nodes(), model.toughness_axis.nodes(), indexing="ij")
    fractions, reachable = solve_fractions(grid_e.ravel(), grid_t.ravel(), model)
    shape = grid_e.shape
    provenance = dict(
        model.provenance,
        generated_by="wfab.translation.calibration.modulus_toughness.build_modulus_toughness_table",
        reachable_fraction=round(float(reachable.mean()), 4),
        interpolation="bilinear in (log10 E, toughness); defined only where all 4 cell corners are valid",
    )
    return Table2D(
        name=MODEL_NAME,
        x_axis=model.modulus_axis,
        y_axis=model.toughness_axis,
        values=np.round(fractions.reshape(shape + (3,)), TABLE_DECIMALS),
        valid=reachable.reshape(shape),
        output_names=OUTPUTS,
        output_units="volume fraction (0-1)",
        provenance=provenance,
    )


def write_modulus_toughness_table(path: str | Path = TABLE_FILE) -> Table2D:
    """Rebuild the table and write it (how the shipped data file is made)."""
    table = build_modulus_toughness_table()
    save_table2d(table, path, decimals=TABLE_DECIMALS)
    return table


@lru_cache(maxsize=1)
def _builtin_table() -> Table2D:
    return load_table2d(TABLE_FILE)


def load_modulus_toughness_table(path: str | Path | None = None) -> Table2D:
    """The shipped inverse table, or a user's table file of the same shape."""
    return _builtin_table() if path is None else load_table2d(path)


def modulus_toughness_model_info(table: Table2D | None = None) -> ModelInfo:
    """Identity of the inverse-table model."""
    table = table or _builtin_table()
    ranges = ((table.x_axis.start, table.x_axis.stop), (table.y_axis.start, table.y_axis.stop))
    return ModelInfo(
        MODEL_NAME,
        MODEL_VERSION,
        parameters_hash(table2d_to_json(table)),
        ("modulus", "toughness"),
        (table.x_axis.units, table.y_axis.units),
        ranges,
        OUTPUTS,
        ("1", "1", "1"),
    )


@dataclass(frozen=True)
class NearestReachable:
    """Nearest points where the table is defined (normalised log10 E / toughness distance).

    Attributes:
        modulus: E in MPa of the nearest defined point.
        toughness: Toughness in MJ/m3 of that point.
        fractions: ``(..., 3)`` soft, rigid, liquid there.
        distance: Distance in normalised axis units (each axis spans 0-1 over the table).
    """

    modulus: np.ndarray
    toughness: np.ndarray
    fractions: np.ndarray
    distance: np.ndarray


def nearest_reachable(
    modulus: np.ndarray, toughness: np.ndarray, table: Table2D | None = None, chunk: int = 1024
) -> NearestReachable:
    """Nearest point of the defined region (union of fully valid cells) to each request.

    Distance is measured in normalised axis coordinates: ``u = fractional index / (nx - 1)`` on the
    log10 E axis and ``v = fractional index / (ny - 1)`` on the toughness axis. The returned point
    is nudged 1e-9 of a cell inside its cell so evaluating it is defined.
    """
    table = table or _builtin_table()
    nx, ny = table.valid.shape
    u = np.asarray(table.x_axis.fractional_index(modulus), float)
    v = np.asarray(table.y_axis.fractional_index(toughness), float)
    u, v = np.broadcast_arrays(
        np.nan_to_num(u, neginf=-1e9, posinf=1e9), np.nan_to_num(v, neginf=-1e9, posinf=1e9)
    )
    cells = np.argwhere(table.cell_valid()).astype(float)
    scale = np.array([nx - 1.0, ny - 1.0])
    flat = np.stack([u.ravel(), v.ravel()], -1)
    best = np.empty_like(flat)
    for start in range(0, len(flat), chunk):
        query = flat[start : start + chunk, None, :]
        snapped = np.clip(query, cells + 1e-9, cells + 1.0 - 1e-9)
        distance = np.linalg.norm((snapped - query) / scale, axis=-1)
        best[start : start + chunk] = snapped[np.arange(len(query)), distance.argmin(axis=1)]
    low_e, high_e = np.log10(table.x_axis.start), np.log10(table.x_axis.stop)
    near_e = 10.0 ** (low_e + best[:, 0] / (nx - 1) * (high_e - low_e))
    near_t = table.y_axis.start + best[:, 1] / (ny - 1) * (table.y_axis.stop - table.y_axis.start)
    fractions, _ = table.evaluate(near_e, near_t)
    distance = np.linalg.norm((best - flat) / scale, axis=-1)
    shape = u.shape
    return NearestReachable(
        near_e.reshape(shape), near_t.reshape(shape), fractions.reshape(shape + (3,)), distance.reshape(shape)
    )


def modulus_toughness_to_fractions(
    modulus: np.ndarray,
    toughness: np.ndarray,
    policy: str = "error",
    *,
    table: Table2D | None = None,
    where: str | None = None,
    points: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Float64 reference of the inverse model (bilinear on the table, edge rule of Table2D).

    Args:
        modulus: Target E in MPa.
        toughness: Target toughness in MJ/m3 (same shape).
        policy: ``"error"``: raise on a request off the table or unreachable, naming the sample and
            the nearest reachable value; ``"clamp"``: replace such requests by the nearest
            reachable point; ``"undefined"``: mark them undefined (NaN fractions).
        table: Inverse table (default: shipped).
        where: Caller's label for messages.
        points: Optional ``(n, 3)`` sample positions in mm for messages.

    Returns:
        ``(fractions (..., 3) soft/rigid/liquid, defined)``.

    Raises:
        OutOfRangeError: ``policy="error"`` and a request cannot be realised.
    """
    table = table or _builtin_table()
    info = modulus_toughness_model_info(table)
    modulus, toughness = np.broadcast_arrays(np.asarray(modulus, float), np.asarray(toughness, float))
    for values, axis in ((modulus, table.x_axis), (toughness, table.y_axis)):
        apply_range_policy(
            values,
            axis.start,
            axis.stop,
            "error" if policy == "error" else "undefined",
            quantity=axis.name,
            units=axis.units,
            model=info.cache_id,
            where=where,
            points=points,
        )
    fractions, defined = table.evaluate(modulus, toughness)
    if np.all(defined) or policy == "undefined":
        return fractions, defined
    if policy == "error":
        _raise_unreachable(modulus, toughness, defined, table, info, where, points)
    missing = ~defined
    nearest = nearest_reachable(modulus[missing], toughness[missing], table)
    fractions[missing] = nearest.fractions
    return fractions, np.ones_like(defined)


def _raise_unreachable(
    modulus: np.ndarray,
    toughness: np.ndarray,
    defined: np.ndarray,
    table: Table2D,
    info: ModelInfo,
    where: str | None,
    points: np.ndarray | None,
) -> None:
    index = int(np.flatnonzero(~defined.ravel())[0])
    e_value, t_value = modulus.ravel()[index], toughness.ravel()[index]
    nearest = nearest_reachable(e_value, t_value, table)
    raise OutOfRangeError(
        f"modulus {e_value:g} MPa with toughness {t_value:g} MJ/m3 is not reachable by the J750 mixture",
        f"{info.cache_id}, {describe_location(index, where, points)}",
        f"nearest reachable: modulus {float(nearest.modulus):.4g} MPa, "
        f"toughness {float(nearest.toughness):.4g} MJ/m3; "
        "or choose policy 'clamp' (use the nearest) or 'undefined'",
    )
