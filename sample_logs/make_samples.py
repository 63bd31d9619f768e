"""Regenerate the bundled sample logs: ``python sample_logs/make_samples.py [DIR]``.

Every log comes from the simulator with a fixed seed; see sample_logs/README.md. The output
is bit-identical only with the same numerical libraries on the same kind of processor
(``made_with.json`` records them): the stick-slip trajectories are chaotic, and another
compiler's last bit grows into a different trajectory after some seconds.
"""

from __future__ import annotations

import json
import platform
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np

from drillscope.io.formats import writer_for
from drillscope.sim.scenario import load_preset
from drillscope.sim.simulate import simulate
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


#: the packages whose arithmetic the simulated values depend on
NUMERICAL = ("numpy", "scipy", "numba", "llvmlite", "control")


def made_with() -> dict[str, str]:
    """The Python, numerical package versions and processor that make the samples."""
    import llvmlite.binding

    return {"python": platform.python_version(), **{name: version(name) for name in NUMERICAL},
            "cpu": f"{platform.machine()} {llvmlite.binding.get_host_cpu_name()}"}


def main(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for stem, (preset, rate) in SIMULATED.items():
        log = simulate(load_preset(preset).with_(output_rate=rate)).log()
        for suffix in (".csv", ".mcap"):
            path = folder / f"{stem}{suffix}"
            writer_for(path).write(log, path)
    atomic_write_bytes(folder / "recorder_1hz.csv", recorder_1hz().encode())
    atomic_write_bytes(folder / "made_with.json", (json.dumps(made_with(), indent=1) + "\n").encode())


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent)
