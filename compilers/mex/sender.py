"""Stream G-code to a Marlin-like printer over a serial port (pyserial), one checked line in flight.

Every command goes out as ``N<n> <command>*<checksum>`` (XOR of the bytes before ``*``) after ``M110 N0``
resets the printer's line counter. The printer answers ``ok``; ``Resend: <n>`` (or ``rs <n>``) rewinds to
line ``n`` (the ``ok`` that follows it acknowledges nothing); ``echo:busy`` extends the wait; ``wait`` or
silence for ``timeout`` seconds retransmits the line in flight (a printer that had it answers with a
resend of the next one, so a dropped ``ok`` costs one round trip). A lost port raises :class:`SendError`
naming the last line the printer acknowledged. :meth:`Sender.pause`, :meth:`Sender.resume` and
:meth:`Sender.cancel` may be called from another thread; cancelling (and Ctrl-C in ``wfab send``) sends
:data:`SAFE_STOP` — heaters and fan off, nozzle lifted, motors off.
"""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from wfab.errors import WfabError

SAFE_STOP = ("M104 S0", "M140 S0", "M107", "G91", "G1 Z10 F600", "G90", "M84")
RESEND = re.compile(r"^(?:resend|rs)[: ]*N?(\d+)", re.IGNORECASE)


class SendError(WfabError, OSError):
    """Streaming G-code to a printer failed (port lost, printer halted, too many retries)."""


def checksum(text: str) -> int:
    """Marlin's line checksum: XOR of the bytes."""
    value = 0
    for byte in text.encode("ascii"):
        value ^= byte
    return value


def numbered(number: int, command: str) -> str:
    """``N<number> <command>*<checksum>``."""
    body = f"N{number} {command}"
    return f"{body}*{checksum(body)}"


def gcode_commands(text: str) -> list[str]:
    """The commands of a G-code text: comments (``;`` and ``(...)``) and blank lines removed."""
    commands = []
    for line in text.splitlines():
        line = re.sub(r"\(.*?\)", "", line.split(";", 1)[0]).strip()
        if line:
            commands.append(line)
    return commands


@dataclass
class SendResult:
    """What a send did: lines acknowledged, resends and retransmits, seconds, and whether it was cancelled."""

    lines: int
    acknowledged: int
    resends: int
    timeouts: int
    seconds: float
    cancelled: bool


class Sender:
    """A G-code sender over ``port`` (a device path or any pyserial URL, e.g. ``loop://``).

    Args:
        port: Serial port.
        baud: Baud rate.
        timeout: Seconds without an answer before the line in flight is sent again.
        retries: Retransmissions of one line before giving up.
        log: A text stream receiving ``>`` sent and ``<`` received lines with timestamps.
        progress: ``progress(stage, fraction)`` callback.
    """

    def __init__(self, port: str, baud: int = 115200, timeout: float = 10.0, retries: int = 5,
                 log: TextIO | None = None, progress: Callable[[str, float], None] | None = None):
        self.port_name, self.baud, self.timeout, self.retries = port, baud, timeout, retries
        self.log, self.progress = log, progress
        self.port = None
        self.number = 0
        self.history: dict[int, str] = {}
        self.resends = self.timeouts = 0
        self._swallow_ok = False
        self._running = threading.Event()
        self._running.set()
        self._cancel = threading.Event()
        self.started = time.monotonic()
        self.done = 0
        self.total = 0

    def open(self) -> None:
        """Open the port and reset the printer's line counter."""
        import serial

        try:
            self.port = serial.serial_for_url(self.port_name, baudrate=self.baud, timeout=0.05, write_timeout=5)
        except (serial.SerialException, OSError, ValueError) as error:
            raise SendError(f"cannot open serial port: {error}", self.port_name,
                            "check the port name (ls /dev/tty*), cable and permissions (dialout group)") from error
        self.number = 0
        self._transmit_and_wait(0, "M110 N0")

    def close(self) -> None:
        if self.port is not None:
            try:
                self.port.close()
            except OSError:
                pass
            self.port = None

    def pause(self) -> None:
        """Stop sending after the line in flight (the printer finishes what it has)."""
        self._running.clear()

    def resume(self) -> None:
        self._running.set()

    def cancel(self) -> None:
        """Stop sending; :meth:`send_commands` then sends :data:`SAFE_STOP` and returns."""
        self._cancel.set()
        self._running.set()

    @property
    def eta_s(self) -> float | None:
        """Seconds left at the rate so far (None before the first line)."""
        if not self.done:
            return None
        return (time.monotonic() - self.started) / self.done * (self.total - self.done)

    def send_file(self, path: str | Path) -> SendResult:
        """Send a G-code file (see :meth:`send_commands`)."""
        try:
            text = Path(path).read_text()
        except OSError as error:
            raise SendError(f"cannot read G-code: {error.strerror or error}", str(path), "check the path") from error
        return self.send_commands(gcode_commands(text))

    def send_commands(self, commands: list[str]) -> SendResult:
        """Send commands in order, each acknowledged before the next; a KeyboardInterrupt cancels safely."""
        if self.port is None:
            self.open()
        self.started, self.total, self.done = time.monotonic(), len(commands), 0
        try:
            for command in commands:
                self._running.wait()
                if self._cancel.is_set():
                    break
                self.send_line(command)
                self.done += 1
                if self.progress:
                    self.progress("send", self.done / max(self.total, 1))
        except KeyboardInterrupt:
            self._cancel.set()
        cancelled = self._cancel.is_set()
        if cancelled:
            self.safe_stop()
        return SendResult(len(commands), self.done, self.resends, self.timeouts,
                          time.monotonic() - self.started, cancelled)

    def safe_stop(self) -> None:
        """Heaters and fan off, lift the nozzle, motors off (each line acknowledged)."""
        for command in SAFE_STOP:
            self.send_line(command)

    def send_line(self, command: str) -> None:
        """Send one command with the next line number and wait until the printer has it."""
        self.number += 1
        self.history[self.number] = command
        self._transmit_and_wait(self.number, command)

    def _transmit_and_wait(self, number: int, command: str) -> None:
        self.history[number] = command
        cursor, tries = number, 0
        while cursor <= number:
            self._write(numbered(cursor, self.history[cursor]))
            answer = self._await_ok()
            if answer == "ok":
                cursor, tries = cursor + 1, 0
            elif isinstance(answer, int):
                cursor = self._rewind(answer, number)
            else:
                tries += 1
                self.timeouts += 1
                if tries > self.retries:
                    raise SendError(f"no answer from the printer after {tries} tries of line {cursor}",
                                    self.port_name, "check the printer; it may have halted or reset")

    def _rewind(self, wanted: int, number: int) -> int:
        self.resends += 1
        if wanted > number + 1 or (wanted <= number and wanted not in self.history):
            raise SendError(f"printer asked to resend line {wanted}, which was never sent (last {number})",
                            self.port_name, "the printer's line counter is out of step; restart the send")
        self._swallow_ok = True
        return wanted

    def _await_ok(self) -> str | int | None:
        """``"ok"``, a line number to resend from, or None on timeout or ``wait``."""
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            line = self._readline()
            if not line:
                continue
            low = line.lower()
            match = RESEND.match(line)
            if match:
                return int(match.group(1))
            if low.startswith("ok"):
                if self._swallow_ok:
                    self._swallow_ok = False
                    continue
                return "ok"
            if "busy" in low:
                deadline = time.monotonic() + self.timeout
            elif low == "wait":
                return None
            elif low.startswith("error") and ("halted" in low or "kill" in low):
                raise SendError(f"the printer halted: {line}", self.port_name, "fix the printer and reset it")
        return None

    def _write(self, text: str) -> None:
        self._log(">", text)
        try:
            self.port.write((text + "\n").encode("ascii"))
            self.port.flush()
        except OSError as error:
            self._lost(error)

    def _readline(self) -> str:
        try:
            raw = self.port.readline()
        except OSError as error:
            self._lost(error)
        line = raw.decode("ascii", "replace").strip()
        if line:
            self._log("<", line)
        return line

    def _lost(self, error: Exception):
        raise SendError(f"the printer disconnected ({type(error).__name__}: {error}); last line sent "
                        f"{self.number}, {self.done} of {self.total} commands acknowledged", self.port_name,
                        "reconnect and resume from that line, or restart the print") from error

    def _log(self, direction: str, text: str) -> None:
        if self.log is not None:
            self.log.write(f"{time.monotonic() - self.started:10.3f} {direction} {text}\n")


def send_command(path: str, port: str, baud: int = 115200, timeout: float = 10.0, log: str | None = None,
                 quiet: bool = False) -> int:
    """``wfab send``: stream a G-code file with progress and ETA; Ctrl-C stops safely. Returns the exit code.

    Raises:
        SendError: The port cannot be opened, the printer halts, disconnects or stops answering.
    """
    import sys
    from contextlib import nullcontext

    from wfab.progress import ProgressDisplay

    log_stream = open(log, "a") if log else nullcontext()  # noqa: SIM115 (closed by the with below)
    with log_stream as stream, ProgressDisplay(enabled=not quiet) as progress:
        sender = Sender(port, baud, timeout, log=stream if log else None, progress=progress)
        try:
            result = sender.send_file(path)
        finally:
            sender.close()
    if result.cancelled:
        print(f"wfab: send cancelled after {result.acknowledged} of {result.lines} commands; sent the safe stop "
              "(heaters and fan off, nozzle lifted, motors off)", file=sys.stderr)
        return 130
    print(f"sent {result.acknowledged} commands in {result.seconds:.1f} s ({result.resends} resends, "
          f"{result.timeouts} timeouts)")
    return 0
