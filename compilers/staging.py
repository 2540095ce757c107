"""Staged output: compilers write into a hidden sibling folder that becomes the output when complete.

``with staged_output(out) as work: ...`` yields ``<parent>/.<name>.partial-<random>``; when the block
ends normally the folder is renamed to ``out``. On any exception, including Ctrl-C, the partial folder is
deleted, so nothing at ``out`` ever looks complete; a Ctrl-C is re-raised as
:class:`~wfab.errors.CompileCancelled` (still a ``KeyboardInterrupt``).

Nothing the user did not ask to delete is deleted (:func:`check_output_target`, checked before any work and
again just before the rename):

- a symbolic link at ``out`` is an error, and so is an existing file unless it is a single-file wfab output
  (an archive carrying ``wfab_manifest.json``, e.g. a slicer project), which ``force`` replaces;
- an existing empty folder is replaced;
- an existing folder that is not a previous wfab output (no ``manifest.json`` of ours, or any file, at any
  depth, that the manifest does not list) is an error;
- a previous wfab output is replaced only with ``force`` (``wfab compile --force``, ``wf.compile(...,
  force=True)``); it is moved aside and deleted only once the new output is in place.

``out``'s parent folder is created when missing, but not its grandparent (a mistyped path never creates
folders near the root), and the place is probed for writability before any work. Created folders follow
the umask, like files (not ``tempfile``'s 0700), so slices can be copied by other users.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path

from wfab.errors import CompileCancelled, OutputError

MANIFEST_NAME = "manifest.json"
_REPLACE_ALLOWED: ContextVar[frozenset[str]] = ContextVar("wfab_replace_allowed", default=frozenset())


@contextmanager
def replacing_allowed(out: str | Path) -> Iterator[None]:
    """Within the block, :func:`staged_output` of ``out`` may replace a previous wfab output (``--force``)."""
    token = _REPLACE_ALLOWED.set(_REPLACE_ALLOWED.get() | {str(Path(out).absolute())})
    try:
        yield
    finally:
        _REPLACE_ALLOWED.reset(token)


def check_output_target(out: str | Path, force: bool = False) -> Path:
    """Check that writing ``out`` loses nothing the user did not ask to lose, and that it can be written.

    Args:
        out: The output folder.
        force: Allow replacing a previous wfab output.

    Returns:
        ``out`` as an absolute path.

    Raises:
        OutputError: ``out`` is a file, a link, a foreign folder, a previous output without ``force``, or
            its place cannot be written (missing grandparent, read-only, not a folder).
    """
    out = Path(out).absolute()
    if out.is_symlink():
        raise OutputError("the output path is a symbolic link; wfab will not replace it", str(out),
                          "choose another output path")
    if out.is_dir():
        _check_replaceable_folder(out, force)
    elif out.exists():
        _check_replaceable_file(out, force)
    else:
        _check_parent(out)
    return out


def _check_replaceable_folder(out: Path, force: bool) -> None:
    try:
        present = {p.relative_to(out).as_posix() for p in out.rglob("*") if not p.is_dir()}
    except OSError as error:
        raise OutputError(f"cannot read the existing output folder: {error.strerror or error}", str(out),
                          "choose another output folder") from error
    if not present and not any(out.iterdir()):
        return
    listed = _manifest_files(out / MANIFEST_NAME)
    if listed is None:
        raise OutputError("the output folder exists and is not a wfab output (no manifest.json of ours); "
                          "wfab will not replace it", str(out), "choose a new or empty folder")
    extra = sorted(present - listed)
    if extra:
        raise OutputError(f"the output folder holds files a wfab compile did not write ({', '.join(extra[:3])}); "
                          "wfab will not replace it", str(out), "move those files away or choose another folder")
    _require_force(out, force)


def _check_replaceable_file(out: Path, force: bool) -> None:
    if not _is_wfab_file(out):
        raise OutputError("the output path is an existing file that wfab did not write; wfab will not replace it",
                          str(out), "choose another output path, or remove the file yourself")
    _require_force(out, force)


def _require_force(out: Path, force: bool) -> None:
    if not force:
        raise OutputError("the output path holds a previous wfab output; replacing it needs --force",
                          str(out), "pass --force (wf.compile(..., force=True)) or choose another path")
    _probe_writable(out.parent)


def replace_allowed(out: str | Path) -> bool:
    """Whether the running compile may replace a previous wfab output at ``out`` (``--force``)."""
    return str(Path(out).absolute()) in _REPLACE_ALLOWED.get()


def _is_wfab_file(path: Path) -> bool:
    """A single-file output of ours: an archive carrying a wfab manifest (e.g. a slicer project), or G-code
    whose header says wfab generated it."""
    try:
        with path.open("rb") as handle:
            if b"generated by wfab" in handle.read(1024):
                return True
    except OSError:
        return False
    try:
        with zipfile.ZipFile(path) as archive:
            return any(name.rsplit("/", 1)[-1] == f"wfab_{MANIFEST_NAME}" for name in archive.namelist())
    except (OSError, zipfile.BadZipFile, ValueError):
        return False


def _manifest_files(path: Path) -> set[str] | None:
    """The files a wfab manifest lists, or ``None`` when ``path`` is not one."""
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(record, dict) or not isinstance(record.get("target"), str):
        return None
    files = record.get("files")
    if not isinstance(files, list) or MANIFEST_NAME not in files or not all(isinstance(f, str) for f in files):
        return None
    return set(files)


def _check_parent(out: Path) -> None:
    parent = out.parent
    if not parent.exists() and not parent.parent.is_dir():
        missing = parent.parent
        raise OutputError("the output folder's grandparent does not exist; wfab creates only the parent",
                          str(missing), f"create {missing} first, or check the path for a typo")
    if parent.exists() and not parent.is_dir():
        raise OutputError("cannot write into the output folder: its parent exists and is not a folder", str(parent),
                          "choose another path")
    _probe_writable(parent if parent.exists() else parent.parent)


def _probe_writable(folder: Path) -> None:
    """Create and remove a hidden folder in ``folder``: the one reliable test (root, read-only mounts, /proc)."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".wfab-probe-", dir=folder))
    except OSError as error:
        raise OutputError(f"cannot write into the output folder: the location is not writable "
                          f"({error.strerror or error})", str(folder),
                          "choose a folder you can write to, or fix its rights") from error


def current_umask() -> int:
    """The process umask (read without changing it where /proc allows)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextmanager
def staged_output(out: str | Path, force: bool | None = None, inside: Path | None = None) -> Iterator[Path]:
    """Work in a temporary sibling of ``out`` and rename it to ``out`` at the end.

    Args:
        out: The output folder.
        force: Allow replacing a previous wfab output; ``None`` allows it only inside
            :func:`replacing_allowed` for ``out`` (how ``wf.compile(..., force=True)`` passes it on).
        inside: Make the working folder in this existing folder (the caller's own, on ``out``'s file system)
            instead of beside ``out``, so one a killed process leaves behind goes with the caller's; ``out``'s
            parent is then never created (a parent that vanished mid-compile is an error, not made again).

    Raises:
        OutputError: ``out`` may not be replaced (see :func:`check_output_target`), its place cannot be
            written, or the final rename fails.
        CompileCancelled: The block was interrupted with Ctrl-C (the partial output is removed).
    """
    if force is None:
        force = replace_allowed(out)
    out = check_output_target(out, force)
    partial = _make_partial(out, inside)
    try:
        yield partial
    except KeyboardInterrupt as interrupt:
        shutil.rmtree(partial, ignore_errors=True)
        if isinstance(interrupt, CompileCancelled):
            raise
        raise CompileCancelled("compile cancelled; no output was written", str(out),
                               "run it again to produce the output") from interrupt
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    _replace(partial, out, force)


def _make_partial(out: Path, inside: Path | None = None) -> Path:
    try:
        if inside is None:
            out.parent.mkdir(exist_ok=True)
        partial = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=inside or out.parent))
        partial.chmod(0o777 & ~current_umask())
        return partial
    except OSError as error:
        raise OutputError(f"cannot write into the output folder: {error.strerror or error}",
                          str(out.parent), "choose a folder you can write to, or fix its rights") from error


def _replace(partial: Path, out: Path, force: bool) -> None:
    old = None
    try:
        check_output_target(out, force)  # again: something may have appeared at ``out`` while we worked
        if out.exists():
            old = out.with_name(f".{out.name}.old-{secrets.token_hex(4)}")
            os.rename(out, old)
        os.rename(partial, out)
    except BaseException as error:
        if old is not None and not out.exists():
            os.rename(old, out)
            old = None
        shutil.rmtree(partial, ignore_errors=True)
        if isinstance(error, OSError) and not isinstance(error, OutputError):
            raise OutputError(f"cannot move the finished output into place: {error.strerror or error}",
                              str(out), "remove or rename what is there, then run again") from error
        raise
    finally:
        if old is not None:
            _remove(old)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)
