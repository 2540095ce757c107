"""Client and workers of a cluster compile must run the same wfab code, or the slices differ in silence.

A compile's bytes depend on code the client runs (planning, the padding slices, the archive) and code each
worker runs (the kernel's lowering, allocation, PNG encoding). Two processes running different versions of
one of those modules give another stack with the same manifest numbers when the difference is in how
slices are encoded (a filter or compressor setting), so nothing but the slice hashes shows it. That
happens with a worker on another wfab install, and on one machine when wfab's files are edited while
processes run: a process keeps the code it imported, a worker started (or restarted by its nanny) later
imports the edited files, and an editable install or a checkout imports each module when first used.

So each process notes, for every wfab module it has loaded, the SHA-256 of the module's source file the
first time it looks (:func:`loaded_sources`; the client when it makes a cluster job, a worker when a task has
loaded the plan, kernel and encoder), which is the code it runs unless the file changed since it was
imported. The client sends its notes with the job; a worker compares the modules both have loaded before it
writes anything and refuses with :class:`WorkerCodeError` naming the modules that differ. Modules only one
side loaded, and files edited but not loaded, never count.
"""

from __future__ import annotations

import hashlib
import sys
import threading
from pathlib import Path

from wfab.errors import WfabError

PACKAGE = "wfab"
DIGEST_CHARS = 20  # of the hex SHA-256 (the notes travel with every task)
_SEEN: dict[str, tuple[str, str]] = {}  # module name -> (its source file, that file's SHA-256 when first looked at)
_LOCK = threading.Lock()


class WorkerCodeError(WfabError, RuntimeError):
    """A worker runs other wfab code than the client of its cluster compile."""


def _source_hash(path: str) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:DIGEST_CHARS]
    except OSError:
        return None


def loaded_sources() -> dict[str, str]:
    """``{module name: SHA-256 of its source}`` for every wfab module loaded in this process, each hashed the
    first time this process looked (later calls add newly loaded modules and re-read a module only when it
    was loaded again from another file)."""
    with _LOCK:
        for name, module in list(sys.modules.items()):
            path = str(getattr(module, "__file__", None) or "")
            if not path.endswith(".py") or not (name == PACKAGE or name.startswith(PACKAGE + ".")):
                continue
            if name not in _SEEN or _SEEN[name][0] != path:
                digest = _source_hash(path)
                if digest is not None:
                    _SEEN[name] = (path, digest)
        return {name: digest for name, (_, digest) in _SEEN.items()}


def differing_modules(client: dict[str, str], worker: dict[str, str]) -> list[str]:
    """Modules both processes have loaded whose sources differ, sorted."""
    return sorted(name for name in client.keys() & worker.keys() if client[name] != worker[name])


def check_same_code(client: dict[str, str], where: str) -> None:
    """Compare this worker's loaded modules with the client's notes.

    Raises:
        WorkerCodeError: A module both have loaded has another source here.
    """
    differ = differing_modules(client, loaded_sources())
    if differ:
        shown = ", ".join(differ[:4]) + (f" and {len(differ) - 4} more" if len(differ) > 4 else "")
        raise WorkerCodeError(f"the worker runs other wfab code than the client ({shown} differ), so its slices "
                              "would differ from the client's", where,
                              "install the same wfab on the client and every worker, and restart any process "
                              "started before wfab's files were edited")
