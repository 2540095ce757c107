# 12 — the calibration bar (Shore A 65 -> 85 along x) printed in foaming TPU: temperature and flow along every path.
# Shows: shore -> nozzle temperature -> flow (foaming-tpu), M104 scheduled ahead by the nozzle model, the report.
# Run: wfab compile examples/12_foaming_tpu_bar.py --target mex --workflow foaming-tpu -o bar.gcode [--coarse]
"""100 x 30 x 10 mm, Shore hardness linear from 65 A to 85 A between 12 mm from each end (as example 10)."""

import sys
import tempfile
from pathlib import Path

import wfab as wf

design = wf.box((100, 30, 10)).with_attribute("shore_hardness", wf.linear(65, 85, (-38, 0, 0), (38, 0, 0)))


def main(coarse: bool = False) -> None:
    """Compile to G-code in a temporary folder and print the process report's summary."""
    with tempfile.TemporaryDirectory() as folder:
        manifest = wf.compile(design, "mex", Path(folder) / "bar.gcode", workflow="foaming-tpu", coarse=coarse)
        report = manifest.data["report"]
        print(manifest.data["summary"])
        print(f"requested nozzle range {report['temperature_requested_c']} degC, "
              f"{report['temperature_commands']} M104 commands")


if __name__ == "__main__":
    main(coarse="--coarse" in sys.argv)
