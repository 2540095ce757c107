"""Layers planned ahead: a second thread works through the layers that do not depend on the nozzle's path.

A layer's grid, in-plane distance, perimeters, infill and band cuts depend on the design alone; its order,
process schedule and G-code depend on where the previous layer ended and on the nozzle's state. So one
thread plans layer ``i + 1`` (and up to ``depth`` layers ahead) while the caller orders and writes layer
``i``. Most of the planning is numpy, contourpy, shapely and scipy work that lets go of the GIL, so on two
cores the two overlap. Results come in layer order; an error in the planning thread is raised in the
caller when it reaches that layer, and leaving the loop early (an error, Ctrl-C) stops the thread.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Iterable, Iterator

DONE = object()


def planned_ahead(items: Iterable, plan: Callable, depth: int = 2) -> Iterator:
    """``plan(item)`` for every item, computed in a worker thread up to ``depth`` items ahead, in order."""
    results: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(value) -> bool:
        while not stop.is_set():
            try:
                results.put(value, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def work() -> None:
        try:
            for item in items:
                if stop.is_set() or not put((plan(item), None)):
                    return
            put((DONE, None))
        except BaseException as error:  # raised in the caller, at this place in the order
            put((None, error))
        finally:
            close = getattr(items, "close", None)
            if close is not None:
                close()

    worker = threading.Thread(target=work, name="wfab-mex-plan", daemon=True)
    worker.start()
    try:
        while True:
            value, error = results.get()
            if error is not None:
                raise error
            if value is DONE:
                return
            yield value
    finally:
        stop.set()
        worker.join(timeout=30)
