"""Progress on a pipe: a line per stage start, every 10 %, the end, and a heartbeat while a stage runs."""

import io
import re
import time

from wfab.progress import ProgressDisplay


class Pipe(io.StringIO):
    def isatty(self) -> bool:
        return False


def test_piped_progress_prints_steps_heartbeats_and_honest_eta():
    pipe = Pipe()
    with ProgressDisplay(heartbeat_s=0.2, stream=pipe) as progress:
        progress("sample", 0.0)
        time.sleep(0.7)  # a long first slab: heartbeats, no ETA yet
        progress("sample", 0.05)  # below the 10 % step: no line of its own
        progress("sample", 0.5)
        progress("sample", 1.0)
    lines = pipe.getvalue().splitlines()
    assert lines[0] == "[sample] started"
    beats = [line for line in lines if "ETA --" in line]
    assert len(beats) >= 2, lines
    half = next(line for line in lines if "50.0 %" in line)
    elapsed, eta = (float(v) for v in re.findall(r"([\d.]+) s", half))
    assert elapsed >= 0.7 and abs(eta - elapsed) < 0.05  # half done: as long again
    assert lines[-1].startswith("[sample] done in") and not any("5.0 %" in line for line in lines)


def test_disabled_progress_prints_nothing():
    pipe = Pipe()
    with ProgressDisplay(enabled=False, heartbeat_s=0.1, stream=pipe) as progress:
        progress("sample", 0.5)
        time.sleep(0.3)
    assert pipe.getvalue() == ""
