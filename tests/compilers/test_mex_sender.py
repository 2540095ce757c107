"""The serial sender against a Marlin-like virtual printer on a pseudo-terminal (tests/compilers/virtual_printer.py):
resends, corrupted lines, a dropped ok, busy, a disconnect, cancel with the safe stop, pause/resume and the CLI."""

import io
import threading
import time
from functools import reduce

import pytest
from virtual_printer import VirtualPrinter

from wfab.cli import main
from wfab.compilers.mex.sender import SAFE_STOP, Sender, SendError, checksum, gcode_commands, numbered

COMMANDS = [f"G1 X{i} Y{2 * i} E0.1" for i in range(30)]


def test_checksum_is_marlins_xor():
    body = "N7 G1 X10 Y20"
    assert checksum(body) == reduce(lambda a, b: a ^ b, body.encode())
    assert numbered(7, "G1 X10 Y20") == f"{body}*{reduce(lambda a, b: a ^ b, body.encode())}"


def test_comments_and_blank_lines_are_not_sent():
    text = "; header\nG28 ; home\n\n  M104 S200 (set)\n;TYPE:Perimeter\nG1 X1\n"
    assert gcode_commands(text) == ["G28", "M104 S200", "G1 X1"]


def test_clean_send_executes_every_line_once_in_order():
    with VirtualPrinter() as printer:
        sender = Sender(printer.port, timeout=0.5)
        result = sender.send_commands(COMMANDS)
        sender.close()
    assert printer.executed == COMMANDS
    assert result.acknowledged == len(COMMANDS) and result.resends == 0 and not result.cancelled


def test_faults_are_recovered_without_loss_or_duplication():
    log = io.StringIO()
    with VirtualPrinter(noise={3, 17}, resend={8}, drop_ok={12}, busy={20}, busy_seconds=0.2) as printer:
        sender = Sender(printer.port, timeout=0.4, log=log)
        result = sender.send_commands(COMMANDS)
        sender.close()
    assert printer.executed == COMMANDS
    assert result.resends >= 4 and result.timeouts >= 1
    assert any(e.startswith("checksum") for e in printer.errors)
    text = log.getvalue()
    assert "< Resend: 3" in text and "echo:busy" in text


def test_a_disconnect_raises_naming_the_progress():
    with VirtualPrinter(disconnect=11) as printer:
        sender = Sender(printer.port, timeout=0.4)
        with pytest.raises(SendError, match="disconnected.*of 30 commands acknowledged"):
            sender.send_commands(COMMANDS)
        sender.close()
    assert printer.executed == COMMANDS[:10]  # N0 is M110; N1..N10 are the first ten commands


def test_no_answer_gives_up_after_the_retries():
    with VirtualPrinter(mute=4) as printer:
        sender = Sender(printer.port, timeout=0.2, retries=2)
        with pytest.raises(SendError, match="no answer from the printer after 3 tries of line 4"):
            sender.send_commands(COMMANDS)
        sender.close()
    assert printer.executed == COMMANDS[:3]


def test_cancel_sends_the_safe_stop():
    with VirtualPrinter(busy={6}, busy_seconds=0.3) as printer:
        sender = Sender(printer.port, timeout=2.0)
        threading.Timer(0.3, sender.cancel).start()
        result = sender.send_commands(COMMANDS)
        sender.close()
    assert result.cancelled and 0 < result.acknowledged < len(COMMANDS)
    assert printer.executed[-len(SAFE_STOP):] == list(SAFE_STOP)
    assert printer.executed[:-len(SAFE_STOP)] == COMMANDS[:result.acknowledged]


def test_pause_holds_and_resume_continues():
    with VirtualPrinter() as printer:
        sender = Sender(printer.port, timeout=0.5)
        sender.open()
        sender.pause()
        worker = threading.Thread(target=sender.send_commands, args=(COMMANDS,))
        worker.start()
        time.sleep(0.3)
        held = len(printer.executed)
        sender.resume()
        worker.join(timeout=10)
        sender.close()
    assert held == 0 and printer.executed == COMMANDS


def test_cli_send_streams_a_file(tmp_path, capsys):
    gcode = tmp_path / "part.gcode"
    gcode.write_text(";LAYER_CHANGE\n" + "\n".join(COMMANDS) + "\n")
    log = tmp_path / "send.log"
    with VirtualPrinter(noise={5}) as printer:
        code = main(["send", str(gcode), "--port", printer.port, "--timeout", "0.5", "--log", str(log), "--quiet"])
    assert code == 0 and printer.executed == COMMANDS
    assert "sent 30 commands" in capsys.readouterr().out
    assert "> N0 M110 N0*" in log.read_text()


def test_cli_send_reports_a_missing_port(tmp_path, capsys):
    gcode = tmp_path / "part.gcode"
    gcode.write_text("G28\n")
    assert main(["send", str(gcode), "--port", str(tmp_path / "no-such-tty"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "SendError" in err and "cannot open serial port" in err and len(err.strip().splitlines()) == 1
