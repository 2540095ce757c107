"""Run corpus cases through the ``wfab`` command line in one process (start-up paid once).

Usage: ``python run_cases.py CASES.json`` where the file holds ``[{"id", "argv", "env"}, ...]``. Prints one
JSON line per case: ``{"id", "rc", "stdout", "stderr", "crash"}``; ``crash`` is the traceback of any exception that
escaped ``wfab.cli.commands.main`` (an untyped failure), else ``""``.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import sys
import traceback


def run_case(case: dict) -> dict:
    from wfab.cli import main

    saved = {name: os.environ.get(name) for name in case.get("env", {})}
    os.environ.update(case.get("env", {}))
    stdout, stderr, crash, rc = io.StringIO(), io.StringIO(), "", None
    try:
        with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(stdout):
            rc = main(case["argv"])
    except SystemExit as exit_:
        rc = exit_.code
    except BaseException:  # noqa: BLE001 - anything escaping main is what the corpus looks for
        crash = traceback.format_exc()
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
    return {"id": case["id"], "rc": rc, "stdout": stdout.getvalue(), "stderr": stderr.getvalue(), "crash": crash}


def main() -> None:
    with open(sys.argv[1]) as stream:
        cases = json.load(stream)
    for case in cases:
        print(json.dumps(run_case(case)), flush=True)


if __name__ == "__main__":
    main()
