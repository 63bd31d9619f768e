"""The benchmarks' long log: the pi preset run for a day without a break, as CSV and MCAP.

The CSV is a vendor-style export (``TIME (s),TD_RPM (rpm),TQ (kft.lbf),HKLD (klbf)``); the
MCAP uses drillscope's layout (surface topic).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def day_surface(hours: float, rate: float = 100.0, seed: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time [s], surface speed [rad/s] and motor torque [N·m] of the pi preset run for
    ``hours`` without a break (integrated an hour at a time, each hour starting from the
    last state), with the preset's sensor noise (seeded)."""
    from drillscope.sim.integrate import initial_state, integrate
    from drillscope.sim.scenario import load_preset

    sc = load_preset("pi")
    n = int(round(hours * 3600 * rate))
    speed, torque = np.empty(n), np.empty(n)
    state = initial_state()
    done = 0
    while done < n:
        count = min(n - done, int(3600 * rate))
        tr = integrate(sc.string, sc.controller, count / rate, rate, state0=state)
        speed[done:done + count] = tr.states[:count, 4]
        torque[done:done + count] = tr.aux[:count, 0]
        state = tr.states[count]
        done += count
    rng = np.random.default_rng(seed)
    speed += rng.normal(0.0, sc.noise.speed, n)
    torque += rng.normal(0.0, sc.noise.torque, n)
    return np.arange(n) / rate, speed, torque


def write_vendor_csv(path: Path, t: np.ndarray, speed: np.ndarray, torque: np.ndarray) -> None:
    """The vendor-style CSV export of a run (module notes)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    n = t.size
    table = pa.table({"TIME (s)": t, "TD_RPM (rpm)": speed * 60 / (2 * np.pi),
                      "TQ (kft.lbf)": torque / 1355.8179483314004,
                      "HKLD (klbf)": np.full(n, 210.0) + 0.01 * (np.arange(n) % 100)})
    pacsv.write_csv(table, path)


def make_day_logs(folder: Path, hours: float, rate: float = 100.0) -> tuple[Path, Path, int]:
    """``day.csv`` and ``day.mcap`` in ``folder`` (:func:`day_surface`)."""
    from drillscope.io.formats import writer_for
    from drillscope.io.log import Channel, Log

    t, speed, torque = day_surface(hours, rate)
    n = t.size
    csv = folder / "day.csv"
    write_vendor_csv(csv, t, speed, torque)
    mcap = folder / "day.mcap"
    log = Log(time=t, channels={"surface_speed": Channel(speed, "rad/s", "", "rad/s"),
                                "surface_torque": Channel(torque, "N·m", "", "N·m")})
    writer_for(mcap).write(log, mcap)
    return csv, mcap, n
