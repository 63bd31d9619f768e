"""Regenerate the bundled sample logs exactly: ``python sample_logs/make_samples.py [DIR]``.

Every log comes from the simulator with a fixed seed; see sample_logs/README.md.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from drillscope.formats import writer_for
from drillscope.scenario import load_preset
from drillscope.simulate import simulate
from drillscope.tomlio import atomic_write_bytes

RPM = 2 * np.pi / 60
KFTLBF = 1355.8179483314004

#: file stem -> (preset, output rate [Hz]); each is written as .csv and .mcap
SIMULATED = {
    "stick_slip": ("pi", 20.0),
    "lqg_suppressed": ("lqg", 20.0),
    "no_stick_slip": ("smooth", 20.0),
    "mild_oscillation": ("mild", 20.0),
}


def recorder_1hz(seed: int = 11) -> str:
    """A rig-recorder-like export of the pi case: 1 Hz with jittered time stamps, vendor
    mnemonics and units, -999.25 nulls and one duplicated row; the true bit speed kept."""
    sim = simulate(load_preset("pi").with_(output_rate=100.0))
    log = sim.log()
    rng = np.random.default_rng(seed)
    n = int(log.time[-1])
    stamps = np.arange(n) + rng.uniform(-0.2, 0.2, n)
    stamps[0] = 0.0
    rows = ["TIME (s),TD_RPM (rpm),TQ (kft.lbf),truth_bit_speed [rad/s]"]
    nulls = set(rng.choice(np.arange(5, n), size=n // 50, replace=False).tolist())
    for i, t in enumerate(stamps):
        speed = np.interp(t, log.time, log["surface_speed"]) / RPM
        torque = np.interp(t, log.time, log["surface_torque"]) / KFTLBF
        bit = np.interp(t, log.time, log["truth_bit_speed"])
        cells = ["-999.25" if i in nulls else f"{speed:.1f}", f"{torque:.3f}", f"{bit:.4f}"]
        rows.append(f"{t:.2f}," + ",".join(cells))
        if i == n // 2:
            rows.append(rows[-1])  # a duplicated row, as recorders write on reconnect
    return "\n".join(rows) + "\n"


def main(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for stem, (preset, rate) in SIMULATED.items():
        log = simulate(load_preset(preset).with_(output_rate=rate)).log()
        for suffix in (".csv", ".mcap"):
            path = folder / f"{stem}{suffix}"
            writer_for(path).write(log, path)
    atomic_write_bytes(folder / "recorder_1hz.csv", recorder_1hz().encode())


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent)
