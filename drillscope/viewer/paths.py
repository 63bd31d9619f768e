"""The timeline and the entity paths of a drillscope recording.

Timeline and entities
---------------------
One timeline, ``time``: a duration in seconds from the log start, stored by rerun as
whole nanoseconds (``round(t * 1e9)``: float64 seconds keep that nanosecond for any log
shorter than 100 days). The log's absolute start time, when it has one, is the recording's start
time property; the summary's headline figures are the property ``drillscope``.

==============================  =========================================================
entity                          content
==============================  =========================================================
``speed/surface``               surface speed [rad/s] as logged (derived from the angle
                                when the log has no speed channel)
``speed/downhole``              measured downhole speed [rad/s], when logged
``speed/bit``                   four series: the bit-speed estimate [rad/s], its lower
                                and upper ±2σ band (estimate ∓ 2·``bit_speed_std``) and
                                the causal filter's ``bit_speed_filtered``
``torque/surface``              surface torque [N·m] as logged
``torque/friction``             three series: the bit-rock torque estimate [N·m] and its
                                ±2σ band
``angle/surface``               surface angle [rad], when logged
``truth/<group>/<name>``        ground truth of simulated logs, one entity per
                                ``truth_<name>`` channel, grouped by unit: ``speed``
                                [rad/s], ``torque`` [N·m], ``angle`` [rad], ``position``
                                [m], ``force`` [N]
``severity/class``              the window labels as a state timeline
                                (``rr.StateChange`` at each window start, coloured by
                                ``rr.StateConfiguration``)
``severity/ssi``                the window swing index, a step line coloured by class
``severity/thresholds``         the SSI lower bounds of mild, moderate, severe, critical
``events/stick_slip``           one ``rr.TextLog`` per stick-slip event at its start
``events/gaps``                 one ``rr.TextLog`` per gap in the log at its start
``rig/state``                   the rig state of each sample as a state timeline
                                (``rr.StateChange`` where it changes; drillscope.detect.rigstate)
``rig/depth``                   two series: bit depth and hole depth [m], when known
``collar/wall``                 simulations: the circle of radius ``Rh − R`` [m] where
                                the collar centre touches the borehole wall (static)
``collar/path``                 simulations: the whole collar-centre path [m] (static)
``collar/centre``               simulations: the collar centre at each sample [m]
==============================  =========================================================
"""

from __future__ import annotations

from ..io.log import ROLES, TRUTH_PREFIX

#: The one timeline: seconds from the log start.
TIMELINE = "time"

SPEED_SURFACE = "speed/surface"
SPEED_DOWNHOLE = "speed/downhole"
SPEED_BIT = "speed/bit"
TORQUE_SURFACE = "torque/surface"
TORQUE_FRICTION = "torque/friction"
ANGLE_SURFACE = "angle/surface"
SEVERITY_CLASS = "severity/class"
SEVERITY_SSI = "severity/ssi"
SEVERITY_THRESHOLDS = "severity/thresholds"
RIG_STATE = "rig/state"
RIG_DEPTH = "rig/depth"
EVENTS = "events/stick_slip"
GAPS = "events/gaps"
COLLAR_WALL = "collar/wall"
COLLAR_PATH = "collar/path"
COLLAR_CENTRE = "collar/centre"
#: Unit of a truth channel -> its group under ``truth/``.
TRUTH_GROUPS = {"rad/s": "speed", "N·m": "torque", "rad": "angle", "m": "position", "N": "force"}


def truth_path(role: str) -> str:
    """Entity of a ``truth_*`` channel: ``truth/<group by unit>/<name>``."""
    unit = ROLES.get(role, ("",))[0]
    return f"truth/{TRUTH_GROUPS.get(unit, 'other')}/{role[len(TRUTH_PREFIX):]}"
