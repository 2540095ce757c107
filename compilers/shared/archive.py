"""Zip archives of stored (uncompressed) members, written atomically.

Members are copied in the order given, each with a fixed timestamp (1980-01-01) and mode 0644, so the
same inputs give a byte-identical archive. The archive is built in a hidden temporary sibling
(``.<name>.partial-<random>``) and renamed over ``path`` only when complete: a failed or interrupted
write leaves nothing that looks like an archive. Members larger than 4 GiB use zip64.
"""

from __future__ import annotations

import os
import secrets
import shutil
import zipfile
from collections.abc import Iterable
from pathlib import Path, PurePosixPath

from wfab.errors import OutputError, PlanError

FIXED_DATE = (1980, 1, 1, 0, 0, 0)
MEMBER_MODE = 0o644
_COPY_CHUNK = 1 << 20

Member = tuple[str, "bytes | str | os.PathLike[str]"]


def write_stored_zip(path: str | Path, members: Iterable[Member], label: str = "archive") -> Path:
    """Write a zip of stored members to ``path`` (via a temporary sibling renamed at the end).

    Args:
        path: The archive to write; an existing file there is replaced only once the new one is complete.
        members: ``(name, content)`` pairs in archive order; content is ``bytes`` or the path of a file to copy.
        label: What the archive is, for error messages (e.g. ``"GCVF archive"``).

    Returns:
        ``path``.

    Raises:
        PlanError: A member name repeats, is empty, absolute or climbs out of the archive (``..``).
        OutputError: The archive or a member's source file cannot be read or written.
    """
    path = Path(path)
    members = list(members)
    _check_names([name for name, _ in members])
    partial = path.with_name(f".{path.name}.partial-{secrets.token_hex(4)}")
    try:
        with open(partial, "xb") as stream, zipfile.ZipFile(stream, "w", zipfile.ZIP_STORED,
                                                            allowZip64=True) as archive:
            for name, content in members:
                _add_member(archive, name, content)
        os.replace(partial, path)
    except OSError as error:
        partial.unlink(missing_ok=True)
        where = error.filename or str(path)
        raise OutputError(f"cannot write {label}: {error.strerror or error}", str(where),
                          "check the folder is writable, the disk has space and the members exist") from error
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    return path


def _check_names(names: list[str]) -> None:
    seen: set[str] = set()
    for name in names:
        pure = PurePosixPath(name)
        if not name or pure.is_absolute() or ".." in pure.parts or "\\" in name:
            raise PlanError(f"archive member name {name!r} is empty, absolute or leaves the archive",
                            "write_stored_zip", "use relative names such as 'slice_0.png'")
        if name in seen:
            raise PlanError(f"archive member name {name!r} repeats", "write_stored_zip",
                            "give each member a unique name")
        seen.add(name)


def _member_info(name: str, size: int) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=FIXED_DATE)
    info.compress_type = zipfile.ZIP_STORED
    info.external_attr = (0o100000 | MEMBER_MODE) << 16
    info.file_size = size
    return info


def _add_member(archive: zipfile.ZipFile, name: str, content) -> None:
    if isinstance(content, bytes | bytearray | memoryview):
        archive.writestr(_member_info(name, len(content)), bytes(content))
        return
    source = Path(content)
    with open(source, "rb") as src:
        size = os.fstat(src.fileno()).st_size
        with archive.open(_member_info(name, size), "w", force_zip64=size >= zipfile.ZIP64_LIMIT) as dst:
            shutil.copyfileobj(src, dst, _COPY_CHUNK)
