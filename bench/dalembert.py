"""Benchmark: drillscope's bit speed against a d'Alembert reconstruction of the same log.

The log is the independent distributed string of the tests (tests/distributed_string.py:
a 180-element finite-difference wave equation with its own damping, velocity-weakening bit
friction and PI top drive; stages at 1,200 / 2,000 / 2,800 / 3,600 m), with the top
drive's own torque logged (``top_drive``) or a torque sub's at the top of the string
(``string``). drillscope analyses it with the geometry (the ``[[section]]`` form, the
``torque_sensor`` declared as it is); the baseline reconstructs the bit speed from the same
surface speed and torque by the two Riemann invariants of the wave equation, twenty lines
with no filter (:func:`dalembert`):

* the torque into the string: the logged torque, less the drive's inertia times the
  surface acceleration and its bearing damping times the speed where the torque is the
  drive's own (the speed low-passed at :data:`LOWPASS` Hz before it is differentiated);
* the waves at the top of the pipe, ``w± = (ω ± T/Z)/2`` (``Z = √(G·Ip·j)``, the pipe's
  characteristic impedance), shifted by the pipe's travel time ``L/c`` (``c = √(G·Ip/j)``),
  down (``w+`` later) and up (``w−`` earlier), give speed and torque at the top of the
  collars; the same step with the collars' impedance and travel time gives the bit's
  speed. Lossless (the mud's drag is left out), the pipe's length from the bit depth.

Figures per stage: the bit-speed RMS error over the drilling samples of the classified
windows (drillscope.pipeline.validation.stage_figures), as a share of the mean bit speed.
The ratio is drillscope's RMS over the baseline's at the worst stage (below 1: drillscope
is ahead at every depth). Run: ``python bench/dalembert.py``; the last line is one JSON
object.
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import distributed_string as ds  # noqa: E402

from drillscope.io.formats import reader_for  # noqa: E402
from drillscope.pipeline.analysis import analyze  # noqa: E402
from drillscope.pipeline.validation import stage_figures, stage_samples  # noqa: E402
from drillscope.string.geometry import load_geometry  # noqa: E402

#: The surface speed is low-passed at this frequency [Hz] before it is differentiated for
#: the drive's inertia (the speed's 0.05 rad/s noise at 100 Hz differentiates to 7 rad/s²,
#: 20 kN·m through 2,900 kg·m²); the stick-slip's harmonics of interest lie below it.
LOWPASS = 5.0


def _tube(section: tuple[float | None, float, float]) -> tuple[float, float]:
    """Characteristic impedance [N·m·s/rad] and wave speed [m/s] of a section."""
    rigidity, inertia = ds._tube(section[1], section[2])
    return math.sqrt(rigidity * inertia), math.sqrt(rigidity / inertia)


def dalembert(t: np.ndarray, speed: np.ndarray, torque: np.ndarray, depth: np.ndarray, sensor: str) -> np.ndarray:
    """The bit speed [rad/s] reconstructed from the surface speed [rad/s] and torque [N·m]
    by the Riemann invariants of the pipe and the collars (module notes)."""
    fs = 1.0 / float(np.median(np.diff(t)))
    smooth = sosfiltfilt(butter(4, LOWPASS, fs=fs, output="sos"), speed)
    top = torque if sensor == "string" else (torque - ds.TOP_DRIVE_INERTIA * np.gradient(smooth, t)
                                             - ds.TOP_DRIVE_DAMPING * smooth)
    omega = smooth
    for (z, c), length in ((_tube(ds.PIPE), depth - ds.BHA[0]), (_tube(ds.BHA), np.full(t.size, ds.BHA[0]))):
        down, up = 0.5 * (omega + top / z), 0.5 * (omega - top / z)
        lag = length / c
        d, u = np.interp(t - lag, t, down), np.interp(t + lag, t, up)
        omega, top = d + u, z * (d - u)
    return omega


class _Schedule:
    def __init__(self, log) -> None:  # type: ignore[no-untyped-def]
        self.log = log

    def phases(self) -> list[tuple[float, float, bool]]:
        return [(p.t0, p.t1, p.kind == "drill") for p in ds.schedule()]

    def depths(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.interp(t, self.log.time, self.log["hole_depth"]), np.interp(t, self.log.time, self.log["bit_depth"])


def run(sensor: str, folder: Path) -> dict[str, list[float]]:
    csv, geometry = folder / f"{sensor}.csv", folder / f"{sensor}.toml"
    csv.write_text(ds.field_csv(ds.simulate(torque_sensor=sensor)), encoding="utf-8")
    geometry.write_text(ds.geometry_toml(sensor), encoding="utf-8")
    log = reader_for(csv).read(csv)
    true = np.loadtxt(csv, delimiter=",", skiprows=1, usecols=5) * 2 * math.pi / 60
    result = analyze(log, load_geometry(geometry), use_downhole=False, string_source="bench")
    samples = stage_samples(result)
    scenario = type("Run", (), {"schedule": _Schedule(log)})()
    ours = stage_figures(scenario, log.time, true, result.estimates["bit_speed"], samples)  # type: ignore[arg-type]
    wave = dalembert(log.time, log["surface_speed"], log["surface_torque"], log["bit_depth"], sensor)
    base = stage_figures(scenario, log.time, true, wave, samples)  # type: ignore[arg-type]
    return {"depth_m": [round(s["depth_m"]) for s in ours], "drillscope": [s["rms_share"] for s in ours],
            "dalembert": [s["rms_share"] for s in base]}


def main() -> dict[str, object]:
    with tempfile.TemporaryDirectory() as tmp:
        figures = {sensor: run(sensor, Path(tmp)) for sensor in ("top_drive", "string")}
    print("bit-speed RMS error per stage, % of the mean bit speed (drillscope with the geometry / d'Alembert)")
    for sensor, f in figures.items():
        cells = ", ".join(f"{d} m {a:.1%} / {b:.1%}" for d, a, b in zip(f["depth_m"], f["drillscope"], f["dalembert"]))
        print(f"  torque {sensor:9s}: {cells}")
    worst = max(a / b for f in figures.values() for a, b in zip(f["drillscope"], f["dalembert"]))
    result = {"bench": "dalembert",
              "baseline": "d'Alembert reconstruction (Riemann invariants of pipe and collars, lossless) of the same "
                          "surface speed and torque; ratio = drillscope's bit-speed RMS over the baseline's at the "
                          "worst stage (below 1: ahead at every depth)",
              "ratio": round(worst, 3),
              **{f"{sensor}_{k}": [round(x, 4) for x in v] if k != "depth_m" else v
                 for sensor, f in figures.items() for k, v in f.items()}}
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
