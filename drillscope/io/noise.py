"""Sensor-noise levels of a log's surface channels: what the simulator adds to the logged
signals (drillscope.sim.scenario) and what the estimator weighs them with (drillscope.estimation.estimator,
drillscope.estimation.sensornoise measures them on a log)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Noise"]


@dataclass(frozen=True)
class Noise:
    """Standard deviations of white sensor noise on the logged surface channels.

    Attributes
    ----------
    speed : float
        Top-drive speed [rad/s].
    torque : float
        Motor torque [N·m].
    angle : float
        Top-drive angle [rad].
    """

    speed: float = 0.0
    torque: float = 0.0
    angle: float = 0.0
