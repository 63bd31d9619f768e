"""Run a scenario and turn the trajectory into a canonical log with ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import __version__
from .integrate import Trajectory, integrate
from .log import ROLES, Channel, Log
from .scenario import Scenario

__all__ = ["Simulation", "simulate", "to_log"]

# truth role -> (trajectory array, column)
_TRUTH = {
    "truth_surface_angle": ("states", 0),
    "truth_pipe_angle": ("states", 1),
    "truth_collar_angle": ("states", 2),
    "truth_bit_angle": ("states", 3),
    "truth_surface_speed": ("states", 4),
    "truth_pipe_speed": ("states", 5),
    "truth_collar_speed": ("states", 6),
    "truth_bit_speed": ("states", 7),
    "truth_collar_x": ("states", 8),
    "truth_collar_y": ("states", 9),
    "truth_motor_torque": ("aux", 0),
    "truth_bit_torque": ("aux", 1),
    "truth_friction_torque": ("aux", 2),
    "truth_driving_torque": ("aux", 3),
    "truth_wall_force": ("aux", 4),
    "truth_wall_friction": ("aux", 5),
}


@dataclass(frozen=True)
class Simulation:
    """A scenario and its trajectory."""

    scenario: Scenario
    trajectory: Trajectory

    def log(self) -> Log:
        """The simulated log (noisy surface channels and ground truth)."""
        return to_log(self.scenario, self.trajectory)


def simulate(scenario: Scenario) -> Simulation:
    """Integrate ``scenario`` (see :func:`drillscope.integrate.integrate`)."""
    trajectory = integrate(
        scenario.string,
        scenario.controller,
        scenario.duration,
        scenario.output_rate,
        state0=np.asarray(scenario.state0),
        rtol=scenario.rtol,
        rule=scenario.rule,
        coupling=scenario.coupling,
    )
    return Simulation(scenario, trajectory)


def _channel(role: str, values: np.ndarray, source_name: str) -> Channel:
    unit = ROLES[role][0]
    return Channel(np.ascontiguousarray(values, dtype=np.float64), unit, source_name, unit)


def to_log(scenario: Scenario, trajectory: Trajectory) -> Log:
    """Surface channels with sensor noise (seeded) and every ground-truth channel.

    The surface channels are what a rig recorder logs: top-drive speed, motor torque and
    top-drive angle, each with white noise of the scenario's standard deviation drawn from
    ``numpy.random.default_rng(seed)`` in that order. The controllers act on the noise-free
    signals (the noise models the recorder, not the control sensors).
    """
    rng = np.random.default_rng(scenario.seed)
    n = trajectory.t.size
    x, y = trajectory.states[:, 8], trajectory.states[:, 9]
    surface = {
        "surface_speed": trajectory.states[:, 4] + rng.normal(0.0, scenario.noise.speed, n),
        "surface_torque": trajectory.aux[:, 0] + rng.normal(0.0, scenario.noise.torque, n),
        "surface_angle": trajectory.states[:, 0] + rng.normal(0.0, scenario.noise.angle, n),
    }
    channels = {role: _channel(role, v, "simulated sensor") for role, v in surface.items()}
    for role, (array, col) in _TRUTH.items():
        channels[role] = _channel(role, getattr(trajectory, array)[:, col], "simulator")
    channels["truth_collar_r"] = _channel("truth_collar_r", np.hypot(x, y), "simulator")
    channels["truth_collar_theta"] = _channel("truth_collar_theta", np.arctan2(y, x), "simulator")
    controller = type(scenario.controller).__name__
    return Log(
        time=trajectory.t.copy(),
        channels=channels,
        source=f"simulate: {scenario.name}",
        reader="simulator",
        history=[
            f"simulated by drillscope {__version__}: scenario {scenario.name!r}, {controller} controller, "
            f"{scenario.duration:g} s at {scenario.output_rate:g} Hz, rule {scenario.rule!r}, "
            f"coupling {scenario.coupling!r}, rtol {scenario.rtol:g}, "
            f"{trajectory.steps} steps ({trajectory.rejected} rejected)",
            f"sensor noise (seed {scenario.seed}): speed {scenario.noise.speed:g} rad/s, "
            f"torque {scenario.noise.torque:g} N·m, angle {scenario.noise.angle:g} rad",
        ],
        metadata={"scenario": scenario.name, "seed": str(scenario.seed), "controller": controller},
    )
