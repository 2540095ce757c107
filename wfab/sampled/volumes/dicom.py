"""DICOM series and multi-frame files to :class:`VolumeData` (world = DICOM patient LPS millimetres).

Slices (or frames) are ordered by ImagePositionPatient projected on the slice normal
``row_cosines x column_cosines``; the in-plane spacing comes from PixelSpacing and the slice step from
the positions (never SliceThickness, which is the slab width, not the pitch). Values are
``raw * RescaleSlope + RescaleIntercept`` (HU for CT) or ``raw * DoseGridScaling`` (RT dose).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wfab.errors import MissingDependencyError, VolumeReadError, WfabError
from wfab.sampled.volumes.volume_data import VolumeData

_NAMES = {"CT": ("radiodensity", "HU"), "RTDOSE": ("dose", "Gy"), "MR": ("mr_signal", ""),
          "PT": ("activity", "")}
_SPACING_TOLERANCE = 0.01  # relative deviation of one slice step from the mean step


@dataclass
class _Frame:
    """One 2-D image plane with its geometry and value scaling."""

    position: np.ndarray  # ImagePositionPatient of pixel (0, 0), mm
    orientation: np.ndarray  # 6 direction cosines: row (along columns, +i), column (along rows, +j)
    pixel_spacing: np.ndarray  # (between rows, between columns) mm
    slope: float
    intercept: float
    pixels: object  # callable returning the raw 2-D (rows, cols[, samples]) array
    where: str


def _pydicom():
    try:
        import pydicom
    except ImportError as error:  # pragma: no cover - pydicom is a declared dependency
        raise MissingDependencyError("reading DICOM needs pydicom", "wfab.sampled.volumes.dicom",
                                     "pip install pydicom") from error
    return pydicom


def _dicom_files(source) -> tuple[list[Path], bool]:
    """The candidate files and whether they came from a folder (non-DICOM files are then skipped)."""
    if isinstance(source, (str, Path)):
        path = Path(source)
        if path.is_dir():
            files = sorted(p for p in path.iterdir() if p.is_file() and not p.name.startswith("."))
            if not files:
                raise VolumeReadError("folder holds no files", str(path), "point at a DICOM series folder")
            return files, True
        if not path.exists():
            raise VolumeReadError("file not found", str(path), "check the path")
        return [path], False
    files = [Path(p) for p in source]
    if not files:
        raise VolumeReadError("empty list of DICOM files", "read_dicom", "pass a folder or file paths")
    return files, False


def _read_header(path: Path, skip_non_dicom: bool):
    """The dataset (pixels deferred) or None when a folder entry is not an image."""
    pydicom = _pydicom()
    try:
        dataset = pydicom.dcmread(path, defer_size="1 KB")
    except FileNotFoundError as error:
        raise VolumeReadError("file not found", str(path), "check the path") from error
    except Exception as error:  # pydicom raises many types on corrupt input
        if skip_non_dicom:
            return None
        raise VolumeReadError(f"not a readable DICOM file ({error})", str(path),
                              "check the file is DICOM (Part 10) and complete") from error
    if "PixelData" not in dataset or "Rows" not in dataset:
        if skip_non_dicom:
            return None
        raise VolumeReadError("DICOM file holds no image (no PixelData)", str(path),
                              "pass the image files of the series, not DICOMDIR or reports")
    return dataset


def _group_by_series(datasets: list, series_uid: str | None, where: str) -> list:
    series: dict[str, list] = {}
    for dataset in datasets:
        series.setdefault(str(dataset.get("SeriesInstanceUID", "")), []).append(dataset)
    if series_uid is not None:
        if series_uid not in series:
            raise VolumeReadError(f"series {series_uid!r} not found; present: {sorted(series)}", where,
                                  "pass one of the listed series_uid values")
        return series[series_uid]
    if len(series) > 1:
        raise VolumeReadError(f"files mix {len(series)} DICOM series: {sorted(series)}", where,
                              "pass series_uid=... or put each series in its own folder")
    return next(iter(series.values()))


def _floats(dataset, keyword: str, count: int, where: str, default=None) -> np.ndarray:
    value = dataset.get(keyword, default)
    if value is None:
        raise VolumeReadError(f"missing DICOM attribute {keyword}", where,
                              "the file lacks image geometry; it cannot be placed in space")
    array = np.asarray([float(v) for v in (value if np.ndim(value) else [value])], dtype=np.float64)
    if array.size != count or not np.all(np.isfinite(array)):
        raise VolumeReadError(f"DICOM attribute {keyword} should hold {count} numbers, got {value!r}", where)
    return array


def _value_scaling(dataset) -> tuple[float, float]:
    """(slope, intercept) of a plain image or RT dose dataset."""
    if "DoseGridScaling" in dataset:
        return float(dataset.DoseGridScaling), 0.0
    return float(dataset.get("RescaleSlope", 1.0) or 1.0), float(dataset.get("RescaleIntercept", 0.0) or 0.0)


def _pixel_reader(dataset, where: str, frame: int | None = None):
    def read() -> np.ndarray:
        try:
            array = dataset.pixel_array
        except (RuntimeError, NotImplementedError) as error:
            if "missing" in str(error).lower() or "plugin" in str(error).lower():
                raise MissingDependencyError(f"cannot decode compressed DICOM pixels ({error})", where,
                                             "pip install pylibjpeg pylibjpeg-libjpeg "
                                             "pylibjpeg-openjpeg") from error
            raise VolumeReadError(f"cannot decode DICOM pixels ({error})", where) from error
        except Exception as error:
            raise VolumeReadError(f"DICOM pixel data is truncated or corrupt ({error})", where,
                                  "re-export or re-copy the file") from error
        return array if frame is None else array[frame]
    return read


def _single_frame(dataset, path: Path) -> _Frame:
    where = str(path)
    slope, intercept = _value_scaling(dataset)
    return _Frame(_floats(dataset, "ImagePositionPatient", 3, where),
                  _floats(dataset, "ImageOrientationPatient", 6, where),
                  _floats(dataset, "PixelSpacing", 2, where), slope, intercept,
                  _pixel_reader(dataset, where), where)


def _functional_item(groups, sequence: str):
    value = groups.get(sequence) if groups is not None else None
    return value[0] if value is not None and len(value) else None


def _enhanced_frames(dataset, path: Path) -> list[_Frame]:
    """Frames of an enhanced multi-frame image (PerFrame/SharedFunctionalGroupsSequence)."""
    shared = None
    if "SharedFunctionalGroupsSequence" in dataset:
        shared = dataset.SharedFunctionalGroupsSequence[0]
    frames = []
    for index, per_frame in enumerate(dataset.PerFrameFunctionalGroupsSequence):
        where = f"{path} frame {index}"

        def item(sequence: str, per_frame=per_frame):
            found = _functional_item(per_frame, sequence)
            return found if found is not None else _functional_item(shared, sequence)
        position, orientation = item("PlanePositionSequence"), item("PlaneOrientationSequence")
        measures, scaling = item("PixelMeasuresSequence"), item("PixelValueTransformationSequence")
        if position is None or orientation is None or measures is None:
            raise VolumeReadError("multi-frame file lacks plane position, orientation or pixel measures",
                                  where, "the frames cannot be placed in space")
        slope, intercept = _value_scaling(scaling if scaling is not None else dataset)
        frames.append(_Frame(_floats(position, "ImagePositionPatient", 3, where),
                             _floats(orientation, "ImageOrientationPatient", 6, where),
                             _floats(measures, "PixelSpacing", 2, where), slope, intercept,
                             _pixel_reader(dataset, where, index), where))
    return frames


def _offset_vector_frames(dataset, path: Path) -> list[_Frame]:
    """Frames of an RT dose style file (GridFrameOffsetVector along the slice normal)."""
    base = _single_frame(dataset, path)
    offsets = np.asarray([float(v) for v in dataset.GridFrameOffsetVector], dtype=np.float64)
    count = int(dataset.get("NumberOfFrames", 1))
    if offsets.size != count:
        raise VolumeReadError(f"GridFrameOffsetVector has {offsets.size} values for {count} frames",
                              str(path), "the file is inconsistent; re-export it")
    normal = np.cross(base.orientation[:3], base.orientation[3:])
    if offsets[0] != 0.0:  # absolute offsets: z coordinates of each plane (axial grids only)
        offsets = offsets - base.position @ normal
    return [_Frame(base.position + offset * normal, base.orientation, base.pixel_spacing, base.slope,
                   base.intercept, _pixel_reader(dataset, f"{path} frame {index}", index),
                   f"{path} frame {index}")
            for index, offset in enumerate(offsets)]


def _frames_of(dataset, path: Path) -> list[_Frame]:
    if int(dataset.get("NumberOfFrames", 1) or 1) <= 1 and "PerFrameFunctionalGroupsSequence" not in dataset:
        return [_single_frame(dataset, path)]
    if "PerFrameFunctionalGroupsSequence" in dataset:
        return _enhanced_frames(dataset, path)
    if "GridFrameOffsetVector" in dataset:
        return _offset_vector_frames(dataset, path)
    raise VolumeReadError("multi-frame DICOM without per-frame geometry is not supported", str(path),
                          "export the series as one file per slice or as an enhanced multi-frame image")


def _check_same_plane_geometry(frames: list[_Frame]) -> None:
    first = frames[0]
    for frame in frames[1:]:
        if not np.allclose(frame.orientation, first.orientation, atol=1e-4):
            raise VolumeReadError("slices have different ImageOrientationPatient", frame.where,
                                  "the files are not one volume; select one series or stack")
        if not np.allclose(frame.pixel_spacing, first.pixel_spacing, rtol=1e-4):
            raise VolumeReadError("slices have different PixelSpacing", frame.where,
                                  "the files are not one volume; select one series or stack")


def _slice_step(frames: list[_Frame], normal: np.ndarray, where: str) -> np.ndarray:
    """The world vector (mm) from one slice to the next, checked to be uniform."""
    positions = np.array([frame.position for frame in frames])
    if len(frames) == 1:
        return normal  # one slice: no pitch can be measured; 1 mm along the normal
    steps = np.diff(positions, axis=0)
    distances = steps @ normal
    if np.any(distances < 1e-6 * max(1.0, float(np.abs(distances).max()))):
        duplicate = frames[int(np.argmin(distances)) + 1].where
        raise VolumeReadError("two slices share one position", duplicate,
                              "remove duplicate files or select one series (series_uid=...)")
    mean_step = (positions[-1] - positions[0]) / (len(frames) - 1)
    deviation = np.linalg.norm(steps - mean_step, axis=1).max() / np.linalg.norm(mean_step)
    if deviation > _SPACING_TOLERANCE:
        raise VolumeReadError(f"slice spacing is not uniform (deviation {deviation:.1%} of the step; "
                              f"steps {np.round(distances, 4).tolist()} mm)", where,
                              "a slice is missing or the series mixes scans; resample it first")
    return mean_step


def _assemble(frames: list[_Frame], where: str) -> tuple[np.ndarray, np.ndarray]:
    """Sort frames along the normal, check the geometry and stack values; returns (data, affine)."""
    _check_same_plane_geometry(frames)
    row_cosines, column_cosines = frames[0].orientation[:3], frames[0].orientation[3:]
    normal = np.cross(row_cosines, column_cosines)
    if abs(np.linalg.norm(normal) - 1.0) > 1e-3:
        raise VolumeReadError("ImageOrientationPatient rows/columns are not unit orthogonal vectors",
                              frames[0].where, "the header is corrupt")
    frames = sorted(frames, key=lambda frame: float(frame.position @ normal))
    affine = np.eye(4)
    affine[:3, 0] = row_cosines * frames[0].pixel_spacing[1]
    affine[:3, 1] = column_cosines * frames[0].pixel_spacing[0]
    affine[:3, 2] = _slice_step(frames, normal, where)
    affine[:3, 3] = frames[0].position
    planes = []
    for frame in frames:
        raw = np.asarray(frame.pixels())
        planes.append(raw.astype(np.float32) * np.float32(frame.slope) + np.float32(frame.intercept))
        if planes[-1].shape != planes[0].shape:
            raise VolumeReadError(f"slice size {planes[-1].shape} differs from {planes[0].shape}",
                                  frame.where, "the files are not one volume")
    return np.stack(planes), affine


def read_dicom(source: str | Path | Iterable[str | Path], *, series_uid: str | None = None,
               name: str | None = None) -> VolumeData:
    """Read a DICOM series (folder or file list) or one multi-frame file.

    Args:
        source: A folder of slices, one file (single slice or multi-frame), or a list of files.
        series_uid: SeriesInstanceUID to pick when a folder holds several series.
        name: Attribute name; defaults from the modality ("radiodensity" for CT, "dose" for RT dose).

    Returns:
        A :class:`VolumeData` in DICOM patient (LPS) millimetres; values in HU for CT.

    Raises:
        VolumeReadError: Unreadable, truncated or inconsistent files, or several series mixed.
        MissingDependencyError: Compressed pixels whose decoder plugin is not installed.
    """
    files, from_folder = _dicom_files(source)
    where = str(source) if isinstance(source, (str, Path)) else f"{files[0]} (+{len(files) - 1} files)"
    datasets = [(path, _read_header(path, from_folder)) for path in files]
    datasets = [(path, ds) for path, ds in datasets if ds is not None]
    if not datasets:
        raise VolumeReadError("no DICOM images found", where, "point at a folder of .dcm slices")
    paths = {id(ds): path for path, ds in datasets}
    try:  # pydicom parses values lazily: a corrupt header fails here, on first access
        chosen = _group_by_series([ds for _, ds in datasets], series_uid, where)
        frames = [frame for ds in chosen for frame in _frames_of(ds, paths[id(ds)])]
        data, affine = _assemble(frames, where)
    except (ValueError, TypeError, AttributeError, IndexError, KeyError, OverflowError) as error:
        if isinstance(error, WfabError):
            raise
        raise VolumeReadError(f"corrupt DICOM header ({type(error).__name__}: {error})", where,
                              "re-export or re-copy the files") from error
    modality = str(chosen[0].get("Modality", ""))
    default_name, units = _NAMES.get(modality, ("value", ""))
    if modality == "RTDOSE" and str(chosen[0].get("DoseUnits", "GY")).upper() != "GY":
        units = str(chosen[0].DoseUnits).lower()
    metadata = {"modality": modality, "series_uid": str(chosen[0].get("SeriesInstanceUID", "")),
                "files": [str(paths[id(ds)]) for ds in chosen], "frame": "DICOM patient LPS"}
    return VolumeData(data, affine, name=name or default_name, units=units, source=where,
                      background=float(data.min()), metadata=metadata)
