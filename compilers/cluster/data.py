"""Sampled data (volumes, NanoVDB grids, meshes) for cluster workers, by content hash.

A design names its sampled data by content hash (``wfab.sampled.op``); the data themselves live in the
process that loaded them. For a cluster compile the client packs each datum once (:func:`pack_design_data`),
scatters it to the cluster once per job, and every task receives the scattered future: Dask moves a datum
to a worker the first time a task there needs it and keeps it in that worker's memory for the others, so
the client never re-sends data per task. On the worker :func:`install` registers it under its hash (a
datum already known to the worker process, from an earlier job, is kept). ``UNPACKED`` counts how often a
datum was unpacked in this process (once per worker; read it with ``client.run``).
"""

from __future__ import annotations

import threading
from collections import Counter
from dataclasses import dataclass, replace

import numpy as np

from wfab.design.geometry import root_node
from wfab.errors import DesignError, PlanError
from wfab.sampled.op import content_hash, data_for, register_data
from wfab.sampled.volumes import VdbGrid

UNPACKED: Counter[str] = Counter()
_LOCK = threading.Lock()


def known(key: str) -> bool:
    """Whether this process holds the datum registered as ``key``."""
    try:
        data_for(key)
    except DesignError:
        return False
    return True


def sampled_keys(design) -> list[str]:
    """Content hashes of the sampled data a design's nodes name, in graph order."""
    keys: list[str] = []
    for node in root_node(design).walk():
        if node.op != "sampled":
            continue
        for item in node.static:
            if isinstance(item, str) and item not in keys and known(item):
                keys.append(item)
    return keys


@dataclass
class DataPayload:
    """One datum as it travels: the object itself, or a NanoVDB grid as its buffer bytes and metadata."""

    key: str
    datum: object
    nvdb: bytes | None = None

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        with _LOCK:
            UNPACKED[self.key] += 1

    def unpack(self) -> object:
        """The datum, with a NanoVDB grid rebuilt as a ``wp.Volume`` on the CPU (other devices read it there)."""
        if self.nvdb is None:
            return self.datum
        import warp as wp

        from wfab.kernels.device import init_warp

        init_warp()
        buffer = wp.array(np.frombuffer(self.nvdb, np.uint8), dtype=wp.uint8, device="cpu")
        return replace(self.datum, volume=wp.Volume(buffer))


def pack(key: str) -> DataPayload:
    """The payload of the datum registered as ``key`` in this process."""
    datum = data_for(key)
    if isinstance(datum, VdbGrid):
        nvdb = datum.volume.array().numpy().tobytes()
        return DataPayload(key, replace(datum, volume=None), nvdb)
    return DataPayload(key, datum)


def pack_design_data(design) -> list[DataPayload]:
    """Payloads of every datum the design names."""
    return [pack(key) for key in sampled_keys(design)]


def install(payloads: list[DataPayload]) -> None:
    """Register each payload's datum under its hash unless this process already has it.

    Raises:
        PlanError: A NanoVDB grid arrived with different contents than its hash names.
    """
    for payload in payloads:
        if known(payload.key):
            continue
        datum = payload.unpack()
        if isinstance(datum, VdbGrid) and content_hash(datum.volume.array().numpy(), datum.name) != payload.key:
            raise PlanError("a NanoVDB grid reached the worker with contents that do not match its hash",
                            payload.key, "check the network and the wfab versions on client and workers")
        register_data(payload.key, datum)
