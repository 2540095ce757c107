"""A small Marlin-like printer on a pseudo-terminal, for sender tests.

It checks line numbers and checksums the way Marlin does (``Error:checksum mismatch`` / ``Error:Line Number
is not Last Line Number+1`` followed by ``Resend: <n>`` and ``ok``), accepts ``M110 N<n>``, and can inject
faults by line number: ``noise`` (the line arrives corrupted once), ``resend`` (the printer asks for the
line again once), ``drop_ok`` (the line is executed but its ``ok`` is lost once), ``busy`` (``echo:busy``
messages before the ``ok``), ``disconnect`` (the port goes away on receiving that line) and ``mute`` (from
that line on the printer answers nothing). Executed
commands are recorded in order in :attr:`executed`.
"""

from __future__ import annotations

import os
import re
import threading
import time
import tty

LINE = re.compile(r"^N(\d+) (.*)\*(\d+)$")


def marlin_checksum(text: str) -> int:
    value = 0
    for byte in text.encode("ascii"):
        value ^= byte
    return value


class VirtualPrinter:
    """Run with ``with VirtualPrinter(...) as printer: Sender(printer.port) ...``."""

    def __init__(self, noise=(), resend=(), drop_ok=(), busy=(), disconnect=None, mute=None, busy_seconds=0.3):
        self.noise, self.resend, self.drop_ok, self.busy = set(noise), set(resend), set(drop_ok), set(busy)
        self.disconnect, self.mute, self.busy_seconds = disconnect, mute, busy_seconds
        self.executed: list[str] = []
        self.errors: list[str] = []
        self.last = 0
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.port = os.ttyname(self.slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self.closed = False

    def __enter__(self) -> VirtualPrinter:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self._close_master()
        os.close(self.slave)

    def _close_master(self) -> None:
        if not self.closed:
            self.closed = True
            os.close(self.master)

    def _reply(self, *lines: str) -> None:
        os.write(self.master, "".join(f"{line}\n" for line in lines).encode("ascii"))

    def _serve(self) -> None:
        buffer = b""
        os.set_blocking(self.master, False)
        while not self._stop.is_set() and not self.closed:
            try:
                chunk = os.read(self.master, 4096)
            except BlockingIOError:
                time.sleep(0.002)
                continue
            except OSError:
                return
            buffer += chunk
            while b"\n" in buffer:
                raw, buffer = buffer.split(b"\n", 1)
                self._handle(raw.decode("ascii").strip())
                if self.closed:
                    return

    def _handle(self, text: str) -> None:
        match = LINE.match(text)
        if not match:
            self.errors.append(f"unnumbered: {text}")
            self._reply(f"Error:No Line Number with checksum, Last Line: {self.last}", f"Resend: {self.last + 1}", "ok")
            return
        number, command, check = int(match.group(1)), match.group(2), int(match.group(3))
        if self.mute is not None and number >= self.mute:
            return
        body = f"N{number} {command}"
        if number in self.noise or marlin_checksum(body) != check:
            self.noise.discard(number)
            self.errors.append(f"checksum {number}")
            self._reply(f"Error:checksum mismatch, Last Line: {self.last}", f"Resend: {self.last + 1}", "ok")
            return
        if command.startswith("M110"):
            self.last = int(re.search(r"N(\d+)", command).group(1)) if "N" in command else number
            self._reply("ok")
            return
        if number != self.last + 1:
            self.errors.append(f"line {number} after {self.last}")
            self._reply(f"Error:Line Number is not Last Line Number+1, Last Line: {self.last}",
                        f"Resend: {self.last + 1}", "ok")
            return
        if number in self.resend:
            self.resend.discard(number)
            self._reply(f"Resend: {number}", "ok")
            return
        self._execute(number, command)

    def _execute(self, number: int, command: str) -> None:
        if number == self.disconnect:
            self._close_master()
            return
        self.last = number
        self.executed.append(command)
        if number in self.busy:
            for _ in range(3):
                self._reply("echo:busy: processing")
                time.sleep(self.busy_seconds)
        if number in self.drop_ok:
            self.drop_ok.discard(number)
            return
        self._reply("ok")
