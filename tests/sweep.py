"""The validation sweep of the detection tests: 24 scenarios from none to critical.

Set-point, WOB, string stiffness and damping, kick, sample rate (100, 10, 1 Hz) and
sensor noise are varied; every scenario lasts 200 s and is scored from 30 s on.
"""

from __future__ import annotations

from drillscope.sim.scenario import Scenario, load_preset, scenario_from_dict

NOISE = {"speed": 0.05236, "torque": 500.0, "angle": 0.001}
LIGHT = {"cp": 10.0, "cc": 10.0, "cb": 10.0, "cm": 3.0}


def _pi(name: str, setpoint: float, rate: float = 100.0, noise: float = 1.0, string: dict | None = None,
        kick: float | None = None, seed: int = 11) -> Scenario:
    doc = {
        "scenario": {"name": name, "duration": 200.0, "output_rate": rate, "seed": seed},
        "controller": {"kind": "pi", "setpoint": setpoint, "kp": 2e4, "ki": 4e3},
        "noise": {k: v * noise for k, v in NOISE.items()},
        "string": dict(string or {}),
    }
    if kick is not None:
        doc["initial"] = {"start": "steady", "speeds": [setpoint, setpoint, setpoint, kick * setpoint]}
    return scenario_from_dict(doc, name)


def sweep() -> list[Scenario]:
    """The scenarios, named for what they vary."""
    return [
        load_preset("smooth").with_(duration=200.0),
        load_preset("mild").with_(duration=200.0),
        load_preset("pi").with_(duration=200.0),
        load_preset("lqg").with_(duration=200.0),
        _pi("sp20-wob200k", 20.0, string={"wob": 2e5}),
        _pi("sp11.6-wob200k", 11.6, string={"wob": 2e5}),
        _pi("sp15-wob300k", 15.0, string={"wob": 3e5}),
        _pi("sp25-wob400k", 25.0, string={"wob": 4e5}),
        _pi("sp30-wob400k", 30.0, string={"wob": 4e5}),
        _pi("sp11.6-wob400k", 11.6, string={"wob": 4e5}),
        _pi("sp8-wob200k", 8.0, string={"wob": 2e5}),
        _pi("sp8-wob400k", 8.0, string={"wob": 4e5}),
        _pi("sp4-wob300k", 4.0, string={"wob": 3e5}),
        _pi("light-sp20-kick0.2", 20.0, string=LIGHT, kick=0.2),
        _pi("light-sp33-kick0.2", 33.0, string=LIGHT, kick=0.2),
        _pi("light-sp33-kick0.5", 33.0, string=LIGHT, kick=0.5),
        _pi("light-sp20-kick0.8", 20.0, string=LIGHT, kick=0.8),
        _pi("pi-soft-pipe", 11.6, string={"kp": 0.7 * 698.3}),
        _pi("pi-stiff-pipe", 11.6, string={"kp": 1.3 * 698.3}),
        _pi("pi-10Hz", 11.6, rate=10.0),
        _pi("pi-1Hz", 11.6, rate=1.0),
        _pi("light-sp33-kick0.5-10Hz", 33.0, rate=10.0, string=LIGHT, kick=0.5),
        _pi("pi-noise2x", 11.6, noise=2.0),
        _pi("sp15-wob300k-noise0.5x", 15.0, noise=0.5, string={"wob": 3e5}),
    ]
