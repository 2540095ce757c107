# 10 — the paper's calibration bar: one design, Shore A 65 -> 85 along x, for every material system.
# Shows: the resolver picking shore -> fractions (J750 inkjet) or shore -> temperature -> flow (foaming TPU).
# Run: python examples/10_calibration_bar.py [--coarse] ; wfab explain examples/10_calibration_bar.py --target inkjet
"""The calibration bar: 100 x 30 x 10 mm, Shore hardness linear from 65 A to 85 A between 12 mm from each end."""

import sys

import numpy as np

import wfab as wf

design = wf.box((100, 30, 10)).with_attribute("shore_hardness", wf.linear(65, 85, (-38, 0, 0), (38, 0, 0)))


def main(coarse: bool = False) -> None:
    """Print both chains and the Vero / temperature / flow profiles along the bar."""
    from wfab.translation.resolver import explain_chain, resolve

    count = 5 if coarse else 11
    points = np.stack([np.linspace(-38, 38, count), np.zeros(count), np.zeros(count)], -1)
    inkjet = resolve(design, {"volume_fractions"}, "j750")
    print(explain_chain(design, {"volume_fractions"}, "j750"))
    fractions = wf.sample(inkjet, points, ["volume_fractions"])
    vero = fractions.values["volume_fractions"][:, fractions.materials["volume_fractions"].index("vero")]
    tpu = resolve(design, {"temperature", "flow_rate"}, "foaming-tpu")
    print(explain_chain(design, {"temperature", "flow_rate"}, "foaming-tpu"))
    process = wf.sample(tpu, points, ["temperature", "flow_rate"])
    print("   x mm   vero   nozzle degC   flow")
    for x, v, t, f in zip(points[:, 0], vero, process.values["temperature"], process.values["flow_rate"], strict=True):
        print(f"{x:7.1f} {v:6.4f} {t:13.1f} {f:6.3f}")


if __name__ == "__main__":
    main(coarse="--coarse" in sys.argv)
