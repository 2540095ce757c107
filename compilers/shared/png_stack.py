"""Streaming writer of inkjet slice stacks: one 32-bit RGBA PNG per layer.

Conventions (all writers and readers of wfab slice stacks follow them):

- Input labels per layer are ``np.ndarray (ny, nx) uint8`` indexed ``[iy, ix]``: ``ix`` grows
  along world +x, ``iy`` along world +y. Label 0 is empty (background), label ``m`` is palette
  row ``m`` (material ``m``, 1-based).
- Image column = ``ix`` (world +x to the right). Image row 0 = ``iy = ny - 1``: world +y points up
  in the image, so rows are flipped on writing.
- File ``k`` is layer ``k`` counted from the build plate up (after any leading empty layers were
  dropped, see :class:`SliceStackWriter`), named ``<prefix><k zero-padded>.png``.
- Pixels are exactly the palette colours (no anti-aliasing, never an indexed PNG: the Voxel Print
  utility rejects those).

PNGs are built by hand: a 256-entry label -> RGBA lookup table, the Sub row filter (runs of one
material become zeros), one deflate stream, chunks with CRC. Deflate is the bottleneck, so the
fastest installed compressor is used: ISA-L (``isal``) level 1, else stdlib zlib level 1;
libdeflate (``deflate``) is selectable and packs ~25 % smaller but encodes a slice ~2x
slower; Pillow is ~7x slower than ISA-L (``bench/bench_png_encode.py``). All three release
the GIL while compressing (measured: two threads halve the time per slice), as does numpy's row
preparation, so slices are encoded by a thread pool while the caller computes its next slab.
"""

from __future__ import annotations

import functools
import os
import struct
import sys
import threading
import time
import zlib
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wfab.errors import OutputError, PlanError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_MAX_CHUNK = 1 << 30
_FILTER_SUB = 1


@dataclass(frozen=True)
class Compressor:
    """A zlib-format compressor: ``compress(buffer) -> bytes``."""

    name: str
    level: int
    compress: Callable[[memoryview], bytes]


def available_compressors() -> dict[str, Compressor]:
    """Installed compressors by name (``isal``, ``deflate``, ``zlib``), fastest first."""
    found: dict[str, Compressor] = {}
    try:
        from isal import isal_zlib
        found["isal"] = Compressor("isal", 1, lambda data: isal_zlib.compress(data, 1))
    except ImportError:
        pass
    found["zlib"] = Compressor("zlib", 1, lambda data: zlib.compress(data, 1))
    try:
        import deflate
        found["deflate"] = Compressor("deflate", 1, lambda data: deflate.zlib_compress(data, 1))
    except ImportError:
        pass
    return found


def pick_compressor(name: str | None = None) -> Compressor:
    """The named compressor, or the fastest installed one for ``None``.

    Raises:
        PlanError: The named compressor is unknown or not installed.
    """
    found = available_compressors()
    if name is None:
        return next(iter(found.values()))
    if name not in found:
        raise PlanError(f"PNG compressor {name!r} is not available", "compressor",
                        f"installed: {', '.join(found)}; `pip install isal` or `deflate` adds more")
    return found[name]


def palette_lut(palette_rgba: np.ndarray) -> np.ndarray:
    """A 256-entry uint32 label -> RGBA lookup table (byte order R, G, B, A in memory)."""
    palette = np.ascontiguousarray(palette_rgba, dtype=np.uint8)
    if palette.ndim != 2 or palette.shape[1] != 4 or not 1 <= palette.shape[0] <= 256:
        raise PlanError(f"palette has shape {palette.shape}, expected (n_materials + 1, 4) uint8",
                        "palette_rgba", "row 0 is the background, row m material m; at most 255 materials")
    lut = np.zeros(256, dtype=np.uint32)
    lut[: palette.shape[0]] = palette.view(np.uint32).ravel()
    return lut


def filtered_rows(labels: np.ndarray, lut: np.ndarray) -> np.ndarray:
    """PNG scanlines of a layer: flipped rows, RGBA by lookup, each row Sub-filtered.

    The lookup goes two pixels at a time (a 65536-entry table of pixel pairs: half the gathers).

    Returns:
        ``(ny, 1 + 4 nx) uint8``; column 0 is the filter type byte.
    """
    height, width = labels.shape
    if sys.byteorder == "little":
        pairs = np.empty((height, width + (width & 1)), np.uint8)
        pairs[:, :width] = labels[::-1]
        pairs[:, width:] = 0
        raw = _pair_lut(lut.tobytes())[pairs.view(np.uint16)].view(np.uint8).reshape(height, -1)[:, :4 * width]
    else:
        raw = lut[labels[::-1]].view(np.uint8).reshape(height, 4 * width)
    rows = np.empty((height, 4 * width + 1), dtype=np.uint8)
    rows[:, 0] = _FILTER_SUB
    rows[:, 1:5] = raw[:, :4]
    np.subtract(raw[:, 4:], raw[:, :-4], out=rows[:, 5:])
    return rows


@functools.lru_cache(maxsize=8)
def _pair_lut(lut_bytes: bytes) -> np.ndarray:
    """Label pair (first + 256 * second, as read through a little-endian uint16 view) -> two RGBA pixels."""
    lut = np.frombuffer(lut_bytes, np.uint32).astype(np.uint64)
    index = np.arange(65536)
    return lut[index & 255] | (lut[index >> 8] << np.uint64(32))


def png_from_stream(width: int, height: int, zlib_stream: bytes) -> bytes:
    """Wrap a zlib stream of RGBA 8-bit scanlines into a PNG file."""
    header = struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)
    parts = [PNG_SIGNATURE, _chunk(b"IHDR", header)]
    view = memoryview(zlib_stream)
    parts += [_chunk(b"IDAT", view[start:start + _MAX_CHUNK]) for start in range(0, len(view), _MAX_CHUNK)]
    parts.append(_chunk(b"IEND", b""))
    return b"".join(parts)


def _chunk(tag: bytes, data: bytes | memoryview) -> bytes:
    crc = zlib.crc32(data, zlib.crc32(tag))
    return b"".join((struct.pack(">I", len(data)), tag, data, struct.pack(">I", crc)))


def encode_slice(labels: np.ndarray, lut: np.ndarray, compressor: Compressor) -> bytes:
    """One layer of labels ``(ny, nx) uint8`` as RGBA PNG bytes (conventions in the module docstring)."""
    height, width = labels.shape
    rows = filtered_rows(labels, lut)
    return png_from_stream(width, height, compressor.compress(memoryview(rows).cast("B")))


def _encode_and_write(layer: np.ndarray | None, lut: np.ndarray, n_labels: int, compressor: Compressor,
                      path: Path, layer_index: int, rows: np.ndarray | None = None,
                      counts: np.ndarray | None = None) -> tuple[np.ndarray, float, float]:
    """Worker job: check labels, count them, encode and write one slice; returns label counts, the encode's
    CPU seconds (this thread's) and the write's wall seconds.

    ``rows`` are the layer's PNG scanlines when already prepared elsewhere (the inkjet kernel filters
    them on the device); they must equal :func:`filtered_rows` of the labels. ``counts`` are the layer's
    label counts when the caller knows them; then ``layer`` may be ``None`` (the labels stayed on the device).
    """
    started = time.thread_time()  # this thread's CPU seconds: a wall clock would count the cores' other threads
    if counts is None:
        top = int(layer.max())
        if top >= n_labels:
            raise PlanError(f"label {top} has no palette entry (palette has {n_labels - 1} materials)",
                            f"layer {layer_index}", "labels must be 0 (empty) or 1..n_materials")
        counts = np.zeros(n_labels, np.int64)  # count_nonzero per label: ~15x faster than bincount on uint8
        for label in range(1, n_labels):
            counts[label] = np.count_nonzero(layer == label)
        counts[0] = layer.size - counts[1:].sum()
    if rows is None:
        data = encode_slice(layer, lut, compressor)
    else:
        data = png_from_stream((rows.shape[1] - 1) // 4, rows.shape[0],
                               compressor.compress(memoryview(rows).cast("B")))
    encode_seconds, written = time.thread_time() - started, time.perf_counter()
    _write_file(path, data)
    return counts, encode_seconds, time.perf_counter() - written


def _write_file(path: Path, data: bytes) -> None:
    try:
        path.write_bytes(data)
    except OSError as error:
        raise OutputError(f"cannot write slice: {error.strerror}", str(path),
                          "check the folder exists, is writable and the disk has space") from error


class _Readers:
    """Calls ``release`` once every job reading a slab's rows has finished and no more will be submitted."""

    def __init__(self, release: Callable[[], None] | None):
        self._release, self._open, self._lock = release, 1, threading.Lock()

    def watch(self, job: Future) -> None:
        with self._lock:
            self._open += 1
        job.add_done_callback(lambda _job: self._close())

    def done_submitting(self) -> None:
        self._close()

    def _close(self) -> None:
        with self._lock:
            self._open -= 1
            finished = self._open == 0
        if finished and self._release is not None:
            self._release()


class SliceStackWriter:
    """Encode layers to numbered RGBA PNGs in parallel threads while the caller computes.

    Empty layers: with ``keep_empty=True`` every layer given is written. With ``keep_empty=False``
    empty layers below the first and above the last non-empty layer are dropped (``first_layer``
    tells which input layer became file 0); empty layers between non-empty ones are always
    written, since dropping them would move everything above them down. Afterwards empty
    layers are added at the top until there are ``min_slices`` files.

    Memory is bounded: at most ``2 * workers`` layers are queued or in flight; ``write_slab``
    waits for the oldest when the queue is full. Used as a context manager, an exception inside
    the block cancels the queued layers and waits for the running ones (files already written
    stay; put the folder under :func:`wfab.compilers.staging.staged_output` to discard them).

    Args:
        directory: Existing folder the slices go to.
        prefix: File name prefix, e.g. ``"slice_"`` gives ``slice_00000.png``.
        palette_rgba: ``(n_materials + 1, 4) uint8``, row 0 the background.
        workers: Encoding threads; ``os.cpu_count()`` when ``None``.
        min_slices: Fewest files written (padded with empty layers at the top).
        keep_empty: Keep leading and trailing empty layers.
        digits: Zero-padded width of the slice number.
        compressor: Compressor name (``isal``, ``deflate``, ``zlib``); fastest when ``None``.

    Attributes:
        voxel_counts: ``(n_materials + 1,) int64`` pixels of each label over all files written
            (index 0: background pixels).
        first_layer: Index of the input layer written as file 0.
    """

    def __init__(self, directory: str | Path, prefix: str, palette_rgba: np.ndarray,
                 workers: int | None = None, min_slices: int = 30, keep_empty: bool = True,
                 digits: int = 5, compressor: str | None = None):
        self.directory = Path(directory)
        if not self.directory.is_dir():
            raise OutputError("slice folder does not exist", str(self.directory), "create it first")
        if os.sep in prefix or "/" in prefix:
            raise PlanError(f"slice prefix {prefix!r} contains a path separator", "prefix",
                            "give a plain file name prefix such as 'slice_'")
        self.prefix, self.digits, self.min_slices, self.keep_empty = prefix, digits, min_slices, keep_empty
        self._lut = palette_lut(palette_rgba)
        self._n_labels = int(np.asarray(palette_rgba).shape[0])
        self._compressor = pick_compressor(compressor)
        self._workers = workers or os.cpu_count() or 1
        self._pool = ThreadPoolExecutor(self._workers, thread_name_prefix="wfab-png")
        self._pending: deque[Future] = deque()
        self._paths: list[Path] = []
        self._shape: tuple[int, int] | None = None
        self._empty_png: bytes | None = None
        self._deferred_empty = 0
        self._layers_seen = 0
        self._closed = False
        self.first_layer = 0
        self.voxel_counts = np.zeros(self._n_labels, dtype=np.int64)
        self.encode_seconds = 0.0  # summed over worker threads
        self.write_seconds = 0.0

    def write_slab(self, labels_slab: np.ndarray | None, rows_slab: np.ndarray | None = None, owned: bool = False,
                   counts: np.ndarray | None = None) -> None:
        """Queue the layers of a ``(nz, ny, nx) uint8`` slab, bottom layer first.

        Args:
            labels_slab: The labels. The writer copies each layer it keeps, so the caller may reuse its array,
                unless ``owned`` is true: the caller hands the array over (never writes it again) and the writer
                keeps views of it (a copy of every layer costs a pass over memory on the calling thread).
                ``None`` when the labels stayed where they were made (on the GPU): then ``rows_slab`` and
                ``counts`` are required.
            rows_slab: Optional ``(nz, ny, 1 + 4 nx) uint8`` PNG scanlines of the same layers, prepared
                elsewhere (e.g. on the GPU), so the workers only deflate. The writer keeps references; when
                the rows have a ``release()`` method (a staging slot), it is called once no worker reads them
                any more (also when the writer is cancelled).
            counts: Optional ``(nz, n_materials + 1) int64`` pixels of each label per layer, when the caller
                already has them (the inkjet kernel's fidelity sums): the workers then do not count.
        """
        nz = self._check_slab(labels_slab, rows_slab, counts)
        readers = _Readers(getattr(rows_slab, "release", None))
        try:
            for index in range(nz):
                self._layers_seen += 1
                layer = None if labels_slab is None else labels_slab[index]
                layer_counts = None if counts is None else counts[index]
                if self.keep_empty or (layer.any() if layer_counts is None else layer_counts[1:].any()):
                    self._flush_deferred_empty()
                    rows = None if rows_slab is None else rows_slab[index]
                    if layer is not None and not owned:
                        layer = layer.copy()
                    self._submit_layer(layer, self._layers_seen - 1, rows, readers, layer_counts)
                elif self._paths:
                    self._deferred_empty += 1
                else:
                    self.first_layer = self._layers_seen
        finally:
            readers.done_submitting()

    def _check_slab(self, labels_slab, rows_slab, counts) -> int:
        """The slab's layer count, after checking labels, rows and counts agree (and with earlier slabs)."""
        if self._closed:
            raise PlanError("slice writer is already closed", str(self.directory), "open a new writer")
        if labels_slab is not None:
            shape = self._checked_slab(labels_slab).shape
        elif rows_slab is None or counts is None:
            raise PlanError("a slab without labels needs its scanlines and label counts", "write_slab",
                            "pass rows_slab and counts, or the labels")
        else:
            rows_shape = np.shape(rows_slab)
            if len(rows_shape) != 3 or (rows_shape[2] - 1) % 4:
                raise PlanError(f"scanlines have shape {rows_shape}, expected (nz, ny, 1 + 4 nx)", "write_slab",
                                "rows are (nz, ny, 1 + 4 nx) uint8")
            shape = self._checked_shape((rows_shape[0], rows_shape[1], (rows_shape[2] - 1) // 4))
        if rows_slab is not None and np.shape(rows_slab) != (shape[0], shape[1], 4 * shape[2] + 1):
            raise PlanError(f"scanlines {np.shape(rows_slab)} do not match labels {shape}", "write_slab",
                            "rows are (nz, ny, 1 + 4 nx) uint8")
        if counts is not None:
            counts = np.asarray(counts)
            if counts.shape != (shape[0], self._n_labels) or (counts.sum(axis=1) != shape[1] * shape[2]).any():
                raise PlanError(f"label counts of shape {counts.shape} do not add up to the slab's layers {shape}",
                                "write_slab", "counts are (nz, n_materials + 1): each layer's pixels per label")
        return shape[0]

    def _checked_slab(self, labels_slab: np.ndarray) -> np.ndarray:
        slab = np.asarray(labels_slab)
        if slab.ndim != 3 or slab.dtype != np.uint8:
            raise PlanError(f"labels slab has shape {slab.shape} and dtype {slab.dtype}, "
                            "expected (nz, ny, nx) uint8", "write_slab",
                            "pass uint8 labels indexed [iz, iy, ix]")
        self._checked_shape(slab.shape)
        return slab

    def _checked_shape(self, shape: tuple[int, int, int]) -> tuple[int, int, int]:
        if self._shape is None:
            self._shape = tuple(shape[1:])
        elif tuple(shape[1:]) != self._shape:
            raise PlanError(f"slab layers are {tuple(shape[1:])} but earlier ones were {self._shape}",
                            "write_slab", "every layer of a stack has the same (ny, nx)")
        return tuple(shape)

    def _next_path(self) -> Path:
        index = len(self._paths)
        if index >= 10 ** self.digits:
            raise PlanError(f"more than {10 ** self.digits} slices do not fit {self.digits} digits",
                            str(self.directory), "pass a larger `digits`")
        path = self.directory / f"{self.prefix}{index:0{self.digits}d}.png"
        self._paths.append(path)
        return path

    def _submit_layer(self, layer: np.ndarray | None, layer_index: int, rows: np.ndarray | None = None,
                      readers: _Readers | None = None, counts: np.ndarray | None = None) -> None:
        self._wait_for_room()
        job = self._pool.submit(_encode_and_write, layer, self._lut, self._n_labels, self._compressor,
                                self._next_path(), layer_index, rows, counts)
        if readers is not None and rows is not None:
            readers.watch(job)
        self._pending.append(job)

    def _submit_empty(self) -> None:
        if self._empty_png is None:
            self._empty_png = encode_slice(np.zeros(self._shape, np.uint8), self._lut, self._compressor)
        self._wait_for_room()
        self._pending.append(self._pool.submit(_write_file, self._next_path(), self._empty_png))
        self.voxel_counts[0] += self._shape[0] * self._shape[1]

    def _wait_for_room(self) -> None:
        while len(self._pending) >= 2 * self._workers:
            self._collect(self._pending.popleft())

    def _collect(self, job: Future) -> None:
        result = job.result()
        if result is not None:
            counts, encode_seconds, write_seconds = result
            self.voxel_counts += counts
            self.encode_seconds += encode_seconds
            self.write_seconds += write_seconds

    def _flush_deferred_empty(self) -> None:
        for _ in range(self._deferred_empty):
            self._submit_empty()
        self._deferred_empty = 0

    def close(self) -> list[Path]:
        """Pad to ``min_slices``, wait for every slice and return the files in layer order."""
        if self._closed:
            return list(self._paths)
        if self._shape is None:
            self.cancel()
            raise PlanError("no layers were written", str(self.directory),
                            "call write_slab at least once before close")
        try:
            while len(self._paths) < self.min_slices:
                self._submit_empty()
            while self._pending:
                self._collect(self._pending.popleft())
        except BaseException:
            self.cancel()
            raise
        self._closed = True
        self._pool.shutdown(wait=True)
        return list(self._paths)

    def cancel(self) -> None:
        """Drop queued layers, wait for running ones and stop the threads."""
        self._closed = True
        for job in self._pending:
            job.cancel()
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._pending.clear()

    def __enter__(self) -> SliceStackWriter:
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is None:
            self.close()
        else:
            self.cancel()
