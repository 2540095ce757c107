"""Reading and writing calibration files, so users can supply their own of the same shape.

Formats (examples: the built-in files in ``wfab/calibration/data/``):

- Table1D as CSV: ``# key: value`` header lines (``name``, ``x_units``, ``y_units``, ``source``
  required; ``interpolation``, ``out_of_range``, ``range`` and any notes optional), then a column
  header row ``x_name,y_name1,...``, then one numeric row per breakpoint.
- Table1D as JSON: ``{"format": "wfab.table1d", "name", "x_name", "x_units", "y_names",
  "y_units", "interpolation", "out_of_range", "provenance": {...}, "points": [[x, y1, ...], ...]}``.
- Table2D as JSON: ``{"format": "wfab.table2d", "name", "x_axis": {axis}, "y_axis": {axis},
  "output_names", "output_units", "provenance", "values": [[[v1, ...] or null, ...], ...]}`` with
  ``values[i][j]`` at ``(x_axis node i, y_axis node j)``, ``null`` marking an invalid node, and an
  axis ``{"name", "units", "start", "stop", "count", "spacing": "linear" | "log10"}``.
- PolynomialFit as JSON: ``{"format": "wfab.polynomial_fit", ...}`` with the fields of the class.

Every problem raises :class:`wfab.errors.DesignFileError` naming the file and line (CSV, JSON
syntax) or the key (JSON content).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from wfab.errors import DesignError, DesignFileError
from wfab.translation.calibration.tables import AxisSpec, PolynomialFit, Table1D, Table2D

REQUIRED_CSV_KEYS = ("name", "x_units", "y_units", "source")


def read_csv_records(path: str | Path) -> tuple[dict[str, str], list[str], list[tuple[int, list[float]]]]:
    """Read a calibration CSV: ``# key: value`` metadata, a header row, numeric rows.

    Args:
        path: The CSV file.

    Returns:
        ``(metadata, column names, [(line number, values), ...])``.

    Raises:
        DesignFileError: Unreadable file, no header, a non-numeric cell or a short/long row.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as error:
        raise DesignFileError(f"cannot read calibration file: {error}", str(path)) from error
    metadata: dict[str, str] = {}
    header: list[str] | None = None
    rows: list[tuple[int, list[float]]] = []
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text:
            continue
        if text.startswith("#"):
            key, _, value = text[1:].partition(":")
            if value:
                metadata[key.strip()] = value.strip()
        elif header is None:
            header = [cell.strip() for cell in text.split(",")]
        else:
            rows.append((number, _parse_row(text, len(header), path, number)))
    if header is None or not rows:
        raise DesignFileError(
            "calibration CSV has no header row or no data rows",
            str(path),
            "add a line 'x_name,y_name' followed by numeric rows",
        )
    return metadata, header, rows


def _parse_row(text: str, columns: int, path: Path, number: int) -> list[float]:
    cells = [cell.strip() for cell in text.split(",")]
    if len(cells) != columns:
        raise DesignFileError(
            f"row has {len(cells)} values, the header names {columns} columns",
            f"{path}:{number}",
            "one value per column, separated by commas",
        )
    try:
        values = [float(cell) for cell in cells]
    except ValueError as error:
        raise DesignFileError(
            f"non-numeric value in row {text!r}",
            f"{path}:{number}",
            "use plain decimal numbers (units go in the '# x_units:' header)",
        ) from error
    if not all(math.isfinite(value) for value in values):
        raise DesignFileError(f"non-finite value in row {text!r}", f"{path}:{number}")
    return values


def _table1d_from_csv(path: Path) -> Table1D:
    metadata, header, rows = read_csv_records(path)
    missing = [key for key in REQUIRED_CSV_KEYS if key not in metadata]
    if missing:
        raise DesignFileError(
            f"missing header line(s) {', '.join('# ' + key + ':' for key in missing)}",
            f"{path}:1",
            "state the table name, units and data source in the header",
        )
    _check_increasing([(number, values[0]) for number, values in rows], path)
    data = np.array([values for _, values in rows])
    provenance = {key: value for key, value in metadata.items() if key not in ("name", "x_units", "y_units")}
    return _build(
        path,
        Table1D,
        name=metadata["name"],
        x=data[:, 0],
        y=data[:, 1] if data.shape[1] == 2 else data[:, 1:],
        x_units=metadata["x_units"],
        y_units=metadata["y_units"],
        interpolation=metadata.get("interpolation", "linear"),
        provenance=provenance,
        x_name=header[0],
        y_names=tuple(header[1:]),
        out_of_range=metadata.get("out_of_range", "clamp"),
    )


def _check_increasing(points: list[tuple[int | str, float]], path: Path) -> None:
    for (_, previous), (location, current) in zip(points, points[1:], strict=False):
        if not current > previous:
            where = f"{path}:{location}" if isinstance(location, int) else f"{path} {location}"
            raise DesignFileError(
                f"x value {current:g} does not increase (previous {previous:g})",
                where,
                "sort rows by x and remove duplicate x values",
            )


def _build(path: Path, cls: type, **fields: Any) -> Any:
    try:
        return cls(**fields)
    except (DesignError, TypeError, ValueError) as error:
        raise DesignFileError(f"invalid calibration data: {error}", str(path)) from error


def _read_json(path: Path, expected_format: str) -> dict:
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as error:
        raise DesignFileError(
            f"invalid JSON: {error.msg}",
            f"{path}:{error.lineno}",
            "check commas, quotes and brackets near that line",
        ) from error
    except (OSError, UnicodeDecodeError) as error:
        raise DesignFileError(f"cannot read calibration file: {error}", str(path)) from error
    if not isinstance(document, dict) or document.get("format") != expected_format:
        raise DesignFileError(
            f"not a {expected_format} file (format key is "
            f"{document.get('format') if isinstance(document, dict) else None!r})",
            str(path),
            f'set "format": "{expected_format}"',
        )
    return document


def _key(document: dict, key: str, path: Path, kind: type | tuple = object) -> Any:
    if key not in document:
        raise DesignFileError(f"missing key {key!r}", str(path), f'add "{key}" (see the built-in files)')
    value = document[key]
    if not isinstance(value, kind):
        raise DesignFileError(f"key {key!r} has the wrong type ({type(value).__name__})", f"{path} [{key}]")
    return value


def _table1d_from_json(path: Path) -> Table1D:
    document = _read_json(path, "wfab.table1d")
    points = _key(document, "points", path, list)
    y_names = tuple(_key(document, "y_names", path, list))
    for index, point in enumerate(points):
        if (
            not isinstance(point, list)
            or len(point) != 1 + len(y_names)
            or not all(isinstance(value, (int, float)) and math.isfinite(value) for value in point)
        ):
            raise DesignFileError(
                f"point must be [x, {', '.join(y_names)}] with finite numbers, got {point!r}",
                f"{path} [points[{index}]]",
            )
    _check_increasing([(f"[points[{index}]]", point[0]) for index, point in enumerate(points)], path)
    data = np.array(points, dtype=np.float64).reshape(len(points), 1 + len(y_names))
    return _build(
        path,
        Table1D,
        name=_key(document, "name", path, str),
        x=data[:, 0],
        y=data[:, 1] if len(y_names) == 1 else data[:, 1:],
        x_units=_key(document, "x_units", path, str),
        y_units=_key(document, "y_units", path, str),
        interpolation=document.get("interpolation", "linear"),
        provenance=_key(document, "provenance", path, dict),
        x_name=_key(document, "x_name", path, str),
        y_names=y_names,
        out_of_range=document.get("out_of_range", "clamp"),
    )


def load_table1d(path: str | Path) -> Table1D:
    """Load a :class:`Table1D` from a ``.csv`` or ``.json`` calibration file.

    Raises:
        DesignFileError: Naming the file and the bad line or key.
    """
    path = Path(path)
    return _table1d_from_json(path) if path.suffix.lower() == ".json" else _table1d_from_csv(path)


def table1d_to_json(table: Table1D) -> dict:
    """The JSON document of a :class:`Table1D` (inverse of :func:`load_table1d` on ``.json``)."""
    columns = table.y.reshape(table.x.size, -1)
    return {
        "format": "wfab.table1d",
        "name": table.name,
        "x_name": table.x_name,
        "x_units": table.x_units,
        "y_names": list(table.y_names),
        "y_units": table.y_units,
        "interpolation": table.interpolation,
        "out_of_range": table.out_of_range,
        "provenance": dict(table.provenance),
        "points": [[float(x), *map(float, row)] for x, row in zip(table.x, columns, strict=True)],
    }


def save_table1d(table: Table1D, path: str | Path) -> None:
    """Write a :class:`Table1D` as JSON (``.json``) or CSV (any other suffix)."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps(table1d_to_json(table), indent=1) + "\n", encoding="utf-8")
        return
    meta = {
        "name": table.name,
        "x_units": table.x_units,
        "y_units": table.y_units,
        "interpolation": table.interpolation,
        "out_of_range": table.out_of_range,
        **table.provenance,
    }
    lines = [f"# {key}: {value}" for key, value in meta.items()]
    lines.append(",".join((table.x_name, *table.y_names)))
    columns = table.y.reshape(table.x.size, -1)
    lines += [
        ",".join(repr(float(value)) for value in (x, *row)) for x, row in zip(table.x, columns, strict=True)
    ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _axis_from_json(document: dict, key: str, path: Path) -> AxisSpec:
    axis = _key(document, key, path, dict)
    try:
        return AxisSpec(
            name=str(axis["name"]),
            units=str(axis["units"]),
            start=float(axis["start"]),
            stop=float(axis["stop"]),
            count=int(axis["count"]),
            spacing=str(axis.get("spacing", "linear")),
        )
    except (KeyError, TypeError, ValueError, DesignError) as error:
        raise DesignFileError(
            f"bad axis {key}: {error}",
            f"{path} [{key}]",
            "an axis needs name, units, start, stop, count and spacing",
        ) from error


def load_table2d(path: str | Path) -> Table2D:
    """Load a :class:`Table2D` JSON file (``null`` entries are invalid nodes).

    Raises:
        DesignFileError: Naming the file and the bad key or node ``values[i][j]``.
    """
    path = Path(path)
    document = _read_json(path, "wfab.table2d")
    x_axis, y_axis = _axis_from_json(document, "x_axis", path), _axis_from_json(document, "y_axis", path)
    names = tuple(_key(document, "output_names", path, list))
    rows = _key(document, "values", path, list)
    values = np.full((x_axis.count, y_axis.count, len(names)), np.nan)
    if len(rows) != x_axis.count:
        raise DesignFileError(
            f"values has {len(rows)} rows, x_axis count is {x_axis.count}", f"{path} [values]"
        )
    for i, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != y_axis.count:
            raise DesignFileError(f"values[{i}] must list {y_axis.count} nodes", f"{path} [values[{i}]]")
        for j, node in enumerate(row):
            if node is not None:
                values[i, j] = _node_values(node, len(names), path, i, j)
    return _build(
        path,
        Table2D,
        name=_key(document, "name", path, str),
        x_axis=x_axis,
        y_axis=y_axis,
        values=values,
        valid=~np.isnan(values[..., 0]),
        output_names=names,
        output_units=_key(document, "output_units", path, str),
        provenance=_key(document, "provenance", path, dict),
    )


def _node_values(node: Any, count: int, path: Path, i: int, j: int) -> list[float]:
    if (
        not isinstance(node, list)
        or len(node) != count
        or not all(isinstance(value, (int, float)) and math.isfinite(value) for value in node)
    ):
        raise DesignFileError(
            f"node must be null or {count} finite numbers, got {node!r}", f"{path} [values[{i}][{j}]]"
        )
    return node


def table2d_to_json(table: Table2D, decimals: int | None = None) -> dict:
    """The JSON document of a :class:`Table2D`, values rounded to ``decimals`` when given."""

    def node(i: int, j: int) -> list[float] | None:
        if not table.valid[i, j]:
            return None
        row = table.values[i, j]
        return [float(round(value, decimals)) if decimals is not None else float(value) for value in row]

    def axis(spec: AxisSpec) -> dict:
        return {
            "name": spec.name,
            "units": spec.units,
            "start": spec.start,
            "stop": spec.stop,
            "count": spec.count,
            "spacing": spec.spacing,
        }

    return {
        "format": "wfab.table2d",
        "name": table.name,
        "x_axis": axis(table.x_axis),
        "y_axis": axis(table.y_axis),
        "output_names": list(table.output_names),
        "output_units": table.output_units,
        "provenance": dict(table.provenance),
        "values": [[node(i, j) for j in range(table.y_axis.count)] for i in range(table.x_axis.count)],
    }


def save_table2d(table: Table2D, path: str | Path, decimals: int | None = None) -> None:
    """Write a :class:`Table2D` JSON file, one ``x_axis`` row per line."""
    document = table2d_to_json(table, decimals)
    rows = document.pop("values")
    head = json.dumps(document, indent=1)[:-2]
    body = ",\n".join("  " + json.dumps(row, separators=(",", ":")) for row in rows)
    Path(path).write_text(f'{head},\n "values": [\n{body}\n ]\n}}\n', encoding="utf-8")


def load_polynomial_fit(path: str | Path) -> PolynomialFit:
    """Load a :class:`PolynomialFit` JSON file.

    Raises:
        DesignFileError: Naming the file and the missing or bad key.
    """
    path = Path(path)
    document = _read_json(path, "wfab.polynomial_fit")
    numbers = {
        key: _numbers(document, key, path) for key in ("input_range", "base", "coefficients", "output_clamp")
    }
    return _build(
        path,
        PolynomialFit,
        name=_key(document, "name", path, str),
        input_name=_key(document, "input_name", path, str),
        input_units=_key(document, "input_units", path, str),
        output_name=_key(document, "output_name", path, str),
        output_units=_key(document, "output_units", path, str),
        provenance=_key(document, "provenance", path, dict),
        **numbers,
    )


def _numbers(document: dict, key: str, path: Path) -> tuple[float, ...]:
    values = _key(document, key, path, list)
    if not values or not all(isinstance(value, (int, float)) and math.isfinite(value) for value in values):
        raise DesignFileError(
            f"key {key!r} must be a list of finite numbers, got {values!r}", f"{path} [{key}]"
        )
    return tuple(float(value) for value in values)


def polynomial_fit_to_json(fit: PolynomialFit) -> dict:
    """The JSON document of a :class:`PolynomialFit`."""
    return {
        "format": "wfab.polynomial_fit",
        "name": fit.name,
        "input_name": fit.input_name,
        "input_units": fit.input_units,
        "input_range": list(fit.input_range),
        "base": list(fit.base),
        "coefficients": list(fit.coefficients),
        "output_name": fit.output_name,
        "output_units": fit.output_units,
        "output_clamp": list(fit.output_clamp),
        "provenance": dict(fit.provenance),
    }
