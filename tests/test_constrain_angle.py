"""Found in review (issue 27): an angle-only log's constraint takes the sign of the top drive's turning from
``np.gradient`` of the raw angle, sample to sample (drillscope.estimation.estimator.estimate,
``ref``). At a high rate the encoder's noise alone makes that gradient exceed STOP_SPEED: a
top drive that never turns is read as turning, forwards and backwards at random, and the
bit's estimate is held at zero one way or the other on those samples."""

from __future__ import annotations

import numpy as np

from drillscope.estimation.estimator import estimate
from drillscope.io.log import Channel, Log


def test_a_stopped_top_drive_is_not_turning_in_an_angle_only_log() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 20.0, 1e-3)  # 1 kHz, the top drive held still the whole time
    angle = 1.0 + rng.normal(0.0, 1e-3, t.size)  # 1 mrad encoder noise (the presets' level)
    torque = 20000.0 + rng.normal(0.0, 500.0, t.size)
    log = Log(time=t, channels={"surface_angle": Channel(angle, "rad", "", "rad"),
                                "surface_torque": Channel(torque, "N·m", "", "N·m")})
    est = estimate(log)
    # measured: about 48 % of the samples count as turning, and some 24 % are held at zero
    assert est.counts["bit_speed_turning"] <= 0.01 * t.size, est.counts
    assert est.counts["bit_speed_held"] <= 0.01 * t.size, est.counts
