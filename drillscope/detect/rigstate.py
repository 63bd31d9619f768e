"""Rig states per sample, from the channels a log has.

A sample is in one of :data:`STATES`:

* ``in_slips``: the hook load is below the slips threshold (the hook carries only the
  block and top drive; the string sits in the slips, as during a connection);
* otherwise the string hangs off the hook, and with the bit on bottom (within
  ``on_bottom_m`` of the hole depth, or weight on bit above its threshold) and cutting
  (circulating, weight on bit, or the log's own hole depth deepening): ``drilling`` when
  the rotary turns, ``sliding`` when it does not and the hole deepens within ``advance_s``
  (a bit on bottom that neither turns nor advances is only circulating);
* off bottom, with the block moving faster than ``trip_speed``: ``reaming`` when rotating
  and circulating (or rotating, in a log without a flow channel), else ``tripping_in`` (block going down) or ``tripping_out`` (going up);
  with the block still: ``rotating_off_bottom``, ``circulating`` or ``static``;
* a stand run in or pulled: a stretch on the hook between two slips periods, pumps off
  and no drilling in it, over which the block travels at least ``trip_fraction`` of its
  stroke, is ``tripping_in`` or ``tripping_out`` throughout, its pauses included;
* ``unknown`` where the hook load (or a depth channel standing in for it) is missing.

Without a hook load the slips cannot be seen: a connection is then the bit off bottom with
the rotary stopped between two drilling runs (:meth:`RigStates.connections`).

Every threshold is relative to what the log shows, or a documented constant, and each can
be overridden in the ``[rig_state]`` table of the detector TOML (:class:`RigStateSettings`):

* slips: the hook load splits at ``empty + slips_fraction·(string − empty)``, ``empty``
  the 5th and ``string`` the 95th percentile of the finite hook load (the block's own
  weight and the string weight off bottom), with a hysteresis ``slips_band`` wide; where
  ``string − empty`` is less than ``min_string_share`` of ``empty`` the slips cannot be
  seen and no sample is called in slips (:attr:`RigStates.notes` says so);
* circulation: any flow channel (``flow_in``, ``flow_out``, ``pump_strokes``,
  ``standpipe_pressure``) above ``circulation_fraction`` of its own 95th percentile;
* rotation: surface speed above ``rotating_speed`` (the detector's 0.5 rad/s, 4.8 rpm);
* movement: the block speed, a centred difference over ``smoothing_s``, above
  ``trip_speed``;
* weight on bit (when the log has ``wob``): above ``wob_fraction`` of its 95th percentile,
  which puts the bit on bottom only where the depths are tracked from the block (a log's
  own bit and hole depth say where the bit is).

Where the log has no ``bit_depth`` and ``hole_depth`` channels, the depths come from the
block (:mod:`drillscope.detect.blockdepth`), starting at ``start_depth``. A contractor's
activity-code channel (``rig_activity``, WITS0 codes) is compared sample by sample
(:func:`agreement`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .blockdepth import Depths, track_depth
from ..errors import ParameterError
from ..io.log import Log
from ..io.strided import median_step
from ..tomlio import read_toml

__all__ = ["STATES", "DRILLING", "WITS_CODES", "STATE_WITS", "RigStateSettings", "RigStates", "classify_rig_states",
           "load_rig_state_settings", "agreement", "connections", "runs"]

STATES = ("drilling", "sliding", "reaming", "rotating_off_bottom", "circulating", "in_slips", "tripping_in",
          "tripping_out", "static", "unknown")
#: The states in which the bit cuts rock.
DRILLING = ("drilling", "sliding")
#: WITS0 rig-activity codes and their meaning (the codes the PDC sample carries).
WITS_CODES = {2: "drilling", 3: "connection", 4: "reaming", 7: "condition / circulate", 8: "tripping in",
              9: "tripping out"}
#: The WITS0 code each state compares with (off-bottom rotation counts as reaming, sliding as drilling;
#: ``static`` and ``unknown`` have none).
STATE_WITS = {"drilling": 2, "sliding": 2, "in_slips": 3, "reaming": 4, "rotating_off_bottom": 4,
              "circulating": 7, "tripping_in": 8, "tripping_out": 9}
#: Off-bottom states without rotation: where a log without hook load may sit in the slips.
_STILL_OFF_BOTTOM = ("static", "circulating", "tripping_in", "tripping_out")
_FLOW_ROLES = ("flow_in", "flow_out", "pump_strokes", "standpipe_pressure")


@dataclass(frozen=True)
class RigStateSettings:
    """Rig-state thresholds (the ``[rig_state]`` table of the detector TOML).

    Attributes
    ----------
    slips_fraction : float
        Where between the empty-hook and the string weight the slips threshold lies [-].
    slips_band : float
        Width of the hysteresis around it, as a share of the same span [-]: the string
        hangs once the hook load rises above ``slips_fraction + slips_band/2`` and sits in
        the slips once it falls below ``slips_fraction − slips_band/2`` (a stand picked up
        in the elevator, or weight on bit, moves the hook load inside the band).
    circulation_fraction : float
        Share of a flow channel's 95th percentile above which the well circulates [-].
    wob_fraction : float
        Share of the WOB's 95th percentile above which the bit is on bottom [-].
    rotating_speed : float
        Surface speed above which the rotary turns [rad/s].
    trip_speed : float
        Block speed above which the string moves [m/s].
    smoothing_s : float
        Span of the centred difference that gives the block speed [s].
    on_bottom_m : float
        Height above the hole depth at which the bit still counts as on bottom [m].
    min_drilling_s : float
        Drilling runs shorter than this [s] (the bit tagging bottom during a connection) do
        not end a connection.
    advance_s : float
        Span [s] centred on a sample within which the hole must deepen for a bit on bottom
        without rotation to count as sliding (else it is circulating or static).
    trip_fraction : float
        Share of the block's stroke (its 5th to 95th percentile of height) a pumps-off
        stretch on the hook between two slips periods must travel to be a stand run in or
        pulled [-].
    min_string_share : float
        The least span of the hook load (its 5th to 95th percentile) that shows the slips, as
        a share of its 5th percentile (the travelling equipment's weight) [-]: below it the
        string's weight does not show (a string barely in the hole, or a log that never sets
        the slips) and no sample is called in slips.
    bit_diameter : float or None
        Bit diameter for MSE [m]; ``None`` takes twice the string's borehole radius ``Rh``.
    """

    slips_fraction: float = 0.2
    slips_band: float = 0.1
    circulation_fraction: float = 0.2
    wob_fraction: float = 0.1
    rotating_speed: float = 0.5
    trip_speed: float = 0.02
    smoothing_s: float = 5.0
    on_bottom_m: float = 0.3
    min_drilling_s: float = 60.0
    advance_s: float = 120.0
    trip_fraction: float = 0.3
    min_string_share: float = 0.2
    bit_diameter: float | None = None

    def as_dict(self) -> dict[str, Any]:
        """Plain types, for JSON."""
        return asdict(self)


def load_rig_state_settings(path: str | Path | None) -> RigStateSettings:
    """The ``[rig_state]`` table of the detector TOML at ``path`` (defaults where absent)."""
    settings = RigStateSettings()
    if path is None:
        return settings
    table = read_toml(path, ParameterError).get("rig_state", {})
    if not isinstance(table, dict):
        raise ParameterError(f"{path}: rig_state must be a table; write [rig_state] with its keys below.")
    names = {f.name for f in fields(RigStateSettings)}
    bad = set(table) - names
    if bad:
        raise ParameterError(f"{path}: [rig_state] has unknown key {sorted(bad)[0]!r}; use one of {', '.join(sorted(names))}.")
    values: dict[str, float] = {}
    for key, value in table.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
            raise ParameterError(f"{path}: rig_state.{key} = {value!r} is impossible; give a positive number.")
        if key.endswith("_fraction") and value >= 1:
            raise ParameterError(f"{path}: rig_state.{key} = {value:g} is impossible; give a share between 0 and 1.")
        values[key] = float(value)
    return replace(settings, **values)  # type: ignore[arg-type]


@dataclass
class RigStates:
    """Rig states and depths of one log.

    Attributes
    ----------
    codes : ndarray of uint8
        Per sample, the index into :data:`STATES`.
    depths : Depths or None
        Bit and hole depth per sample [m] (None when the log has neither depth channels nor
        a block height).
    depth_source : str or None
        ``"block"`` (tracked from the block height), ``"channels"`` (the log's own) or None.
    thresholds : dict
        The thresholds used, in SI units (slips hook load [N], circulation levels, ...).
    settings : RigStateSettings
    available : bool
        Whether the log has the channels for rig states at all (hook load or depths); when
        it has not, every sample is ``unknown``.
    min_drilling_samples : int
        ``min_drilling_s`` in samples (:func:`connections`).
    wob : ndarray or None
        Weight on bit [N] on bottom, NaN elsewhere: the log's ``wob``, else the hook load's
        drop below its last off-bottom value while the string hung (the driller's zeroing of
        the weight indicator off bottom); None without either.
    hook_load : bool
        Whether the log has a hook load that shows the slips (else they cannot be seen:
        :meth:`connections`).
    notes : list of str
        What the log cannot show and why (sentences without the final period).
    """

    codes: np.ndarray
    depths: Depths | None
    depth_source: str | None
    thresholds: dict[str, float]
    settings: RigStateSettings
    available: bool

    def names(self) -> np.ndarray:
        """The state name of each sample."""
        return np.asarray(STATES, dtype=object)[self.codes]

    min_drilling_samples: int = 1
    wob: np.ndarray | None = None
    hook_load: bool = True
    notes: list[str] = field(default_factory=list)

    def connections(self) -> np.ndarray:
        """The connections (:func:`connections`) as ``(start, stop)`` sample indices. Without a
        hook load the slips cannot be seen, and the bit off bottom with the rotary stopped
        stands in for them (the string hung still between two stands)."""
        slips = self.mask(("in_slips",)) if self.hook_load else self.mask(_STILL_OFF_BOTTOM)
        return connections(self.mask(DRILLING), slips, self.min_drilling_samples)

    def mask(self, states: tuple[str, ...] | list[str]) -> np.ndarray:
        """Samples in any of ``states``."""
        return np.isin(self.codes, [STATES.index(s) for s in states])


def _level(x: np.ndarray, fraction: float) -> float:
    """``fraction`` of the 95th percentile of the finite values of ``x`` (NaN when none)."""
    ok = x[np.isfinite(x)]
    return float(fraction * np.percentile(ok, 95)) if ok.size else float("nan")


def _centred(t: np.ndarray, span: float) -> tuple[np.ndarray, np.ndarray]:
    """Per sample, the indices about ``span/2`` [s] before and after it (clipped to the log)."""
    n = t.size
    k = max(1, int(round(span / 2 / median_step(t))))
    return np.maximum(np.arange(n) - k, 0), np.minimum(np.arange(n) + k, n - 1)


def _speed(t: np.ndarray, x: np.ndarray, span: float) -> np.ndarray:
    """Centred difference of ``x`` over about ``span`` [s] (missing samples take the last finite
    value; NaN before the first)."""
    n = x.size
    if n < 2:
        return np.zeros(n)
    ok = np.isfinite(x)
    idx = np.where(ok, np.arange(n), 0)
    np.maximum.accumulate(idx, out=idx)
    filled = np.where(ok[idx], x[idx], np.nan)
    lo, hi = _centred(t, span)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (filled[hi] - filled[lo]) / (t[hi] - t[lo])


def _advancing(t: np.ndarray, hole: np.ndarray, span: float) -> np.ndarray:
    """Whether the hole deepens within about ``span`` [s] centred on each sample."""
    if hole.size < 2:
        return np.zeros(hole.size, bool)
    lo, hi = _centred(t, span)
    with np.errstate(invalid="ignore"):
        return hole[hi] > hole[lo]


def _forward_fill(mask: np.ndarray, known: np.ndarray) -> np.ndarray:
    """``mask`` with each unknown sample taking the last known one (False before any)."""
    idx = np.where(known, np.arange(mask.size), -1)
    np.maximum.accumulate(idx, out=idx)
    return np.where(idx >= 0, mask[np.maximum(idx, 0)], False)


def classify_rig_states(log: Log, settings: RigStateSettings | None = None, *,
                        start_depth: float | None = None) -> RigStates:
    """Rig state and depth of every sample of ``log``.

    Parameters
    ----------
    log : Log
    settings : RigStateSettings, optional
    start_depth : float, optional
        Bit depth at the first sample [m] for depths tracked from the block (default 0: the
        depths are then measured from where the bit was at the first sample).
    """
    s = settings or RigStateSettings()
    n, t = len(log), log.time
    nan = np.full(n, np.nan)
    has_depths = "bit_depth" in log and "hole_depth" in log
    thresholds: dict[str, float] = {}
    if "hook_load" not in log and not has_depths:
        return RigStates(np.full(n, STATES.index("unknown"), dtype=np.uint8), None, None, thresholds, s, False)
    with np.errstate(invalid="ignore"):
        rotating = np.abs(log["surface_speed"]) > s.rotating_speed if "surface_speed" in log else np.zeros(n, bool)
        circulating = np.zeros(n, bool)
        for role in _FLOW_ROLES:
            if role in log:
                level = _level(log[role], s.circulation_fraction)
                thresholds[f"{role}_circulating"] = level
                circulating |= log[role] > level
        wob_on = np.zeros(n, bool)
        if "wob" in log:
            thresholds["wob_on_bottom"] = _level(log["wob"], s.wob_fraction)
            wob_on = log["wob"] > thresholds["wob_on_bottom"]
        block = log["block_height"] if "block_height" in log else nan
        notes: list[str] = []
        slips_seen = "hook_load" in log
        if slips_seen:
            hook = log["hook_load"]
            known = np.isfinite(hook)
            empty, string = (np.percentile(hook[known], [5, 95]) if known.any() else (np.nan, np.nan))
            span = string - empty
            if not span >= s.min_string_share * abs(empty):
                slips_seen = False
                notes.append(f"the hook load spans only {span / 1e3:.4g} kN (its 5th to 95th percentile, from "
                             f"{empty / 1e3:.4g} kN), less than min_string_share = {s.min_string_share:g} of its "
                             "lowest level: the string in the slips cannot be told from the string on the hook, so "
                             "no sample is called in slips" +
                             (" and connections are the bit off bottom with the rotary stopped" if has_depths else
                              ", and without bit and hole depth channels every sample is unknown"))
                if not has_depths:
                    return RigStates(np.full(n, STATES.index("unknown"), dtype=np.uint8), None, None, thresholds, s,
                                     False, hook_load=False, notes=notes)
        if slips_seen:
            thresholds.update(empty_hook_load=float(empty), string_weight=float(string),
                              slips_hook_load=float(empty + s.slips_fraction * span),
                              hanging_on=float(empty + (s.slips_fraction + s.slips_band / 2) * span),
                              hanging_off=float(empty + (s.slips_fraction - s.slips_band / 2) * span))
            # a Schmitt trigger: the string hangs from above hanging_on until below hanging_off
            decided = (hook >= thresholds["hanging_on"]) | (hook < thresholds["hanging_off"])
            hanging = _forward_fill(hook >= thresholds["hanging_on"], decided)
        else:  # depth channels only: the string counts as hanging throughout
            known, hanging = np.ones(n, bool), np.ones(n, bool)
            if "hook_load" not in log:
                notes.append("the log has no hook load: the slips cannot be seen, so no sample is called in slips "
                             "and connections are the bit off bottom with the rotary stopped")
        cutting = circulating | wob_on
        if has_depths:
            bit, hole = log["bit_depth"], log["hole_depth"]
            depths = Depths(bit, hole, bit >= hole - s.on_bottom_m)
            source = "channels"
            speed = _speed(t, block, s.smoothing_s) if "block_height" in log else -_speed(t, bit, s.smoothing_s)
        elif "block_height" in log:
            depths = track_depth(block, hanging, cutting, start_depth=start_depth or 0.0,
                                 on_bottom_m=s.on_bottom_m)
            source = "block"
            speed = _speed(t, block, s.smoothing_s)
        else:
            depths, source, speed = None, None, nan
        # the hole deepens only while the bit cuts: a log's own hole depth rising shows it
        advancing = _advancing(t, depths.hole_depth, s.advance_s) if depths is not None else np.zeros(n, bool)
        if has_depths:
            cutting = cutting | advancing
        # weight on bit puts a bit on bottom whose depth is tracked from the block; a log's own
        # bit and hole depth say it themselves (a WOB reading with the bit far off bottom is a
        # sensor's offset)
        on_bottom = (depths.on_bottom if depths is not None else np.zeros(n, bool)) | (wob_on & (not has_depths))
        moving = np.abs(speed) > s.trip_speed
    code = np.full(n, STATES.index("static"), dtype=np.uint8)
    pumps_seen = any(role in log for role in _FLOW_ROLES)  # else circulation is unknown, not off
    off = ~(on_bottom & cutting & (rotating | advancing))
    rules = [  # later rules win
        (off & ~moving & circulating, "circulating"),
        (off & ~moving & rotating, "rotating_off_bottom"),
        (off & moving & (speed < 0), "tripping_in"),
        (off & moving & (speed > 0), "tripping_out"),
        (off & moving & rotating & (circulating | (not pumps_seen)), "reaming"),
        (~off & ~rotating, "sliding"),
        (~off & rotating, "drilling"),
        (~hanging, "in_slips"),
        (~known, "unknown"),
    ]
    for where, name in rules:
        code[where] = STATES.index(name)
    if "block_height" in log and pumps_seen:
        _trip_runs(code, block, hanging & known, circulating, s.trip_fraction)
    drilling = np.isin(code, [STATES.index(x) for x in DRILLING])
    if "wob" in log:
        wob = np.where(drilling, log["wob"], np.nan)
    elif "hook_load" in log:
        off_bottom = np.isin(code, [STATES.index(x) for x in ("reaming", "rotating_off_bottom", "circulating",
                                                              "tripping_in", "tripping_out", "static")])
        idx = np.where(off_bottom & known, np.arange(n), -1)
        np.maximum.accumulate(idx, out=idx)
        with np.errstate(invalid="ignore"):
            wob = np.where(drilling & (idx >= 0), np.maximum(log["hook_load"][np.maximum(idx, 0)] - log["hook_load"], 0.0),
                           np.nan)
    else:
        wob = None
    return RigStates(code, depths, source, thresholds, s, True,
                     max(1, int(round(s.min_drilling_s / median_step(t)))) if n > 1 else 1, wob, slips_seen, notes)


def _trip_runs(code: np.ndarray, block: np.ndarray, hanging: np.ndarray, circulating: np.ndarray,
               fraction: float) -> None:
    """Mark, in place, the stands run in or pulled: a stretch on the hook between two slips
    periods, pumps off throughout, no drilling in it, over which the block travels at least
    ``fraction`` of its stroke (its 5th to 95th percentile of height); its off-bottom samples,
    pauses included, are ``tripping_in`` (block net down) or ``tripping_out``."""
    ok = np.isfinite(block)
    if not ok.any():
        return
    lo, hi = np.percentile(block[ok], [5, 95])
    stroke = hi - lo
    if not stroke > 0:
        return
    off_codes = [STATES.index(x) for x in ("static", "tripping_in", "tripping_out", "reaming", "rotating_off_bottom",
                                           "circulating")]
    for a, b in runs(hanging):
        if a == 0 or b == code.size:  # not between two slips periods
            continue
        seg = slice(a, b)
        if circulating[seg].any() or not np.isin(code[seg], off_codes).all():
            continue
        fin = np.flatnonzero(ok[seg])
        if fin.size < 2:
            continue
        travel = block[a + fin[-1]] - block[a + fin[0]]
        if abs(travel) >= fraction * stroke:
            code[seg] = STATES.index("tripping_out" if travel > 0 else "tripping_in")


def runs(mask: np.ndarray) -> np.ndarray:
    """``(start, stop)`` sample indices of the runs of True in ``mask``, as an ``(k, 2)`` array."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return np.column_stack((np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def connections(drilling: np.ndarray, slips: np.ndarray, min_samples: int = 1) -> np.ndarray:
    """Connections: each stretch between two drilling runs (of at least ``min_samples``
    samples; shorter ones are part of the stretch) in which the string sat in the slips, as
    ``(start, stop)`` sample indices of the stretch (an ``(k, 2)`` array)."""
    r = runs(drilling)
    r = r[r[:, 1] - r[:, 0] >= min_samples]
    if len(r) < 2:
        return np.empty((0, 2), dtype=np.int64)
    between = np.column_stack((r[:-1, 1], r[1:, 0]))
    count = np.concatenate(([0], np.cumsum(slips)))
    return between[count[between[:, 1]] - count[between[:, 0]] > 0]


def agreement(states: RigStates, activity: np.ndarray) -> dict[str, Any]:
    """Compare the states with a contractor's WITS0 activity codes, sample by sample.

    Only samples whose code is one of :data:`WITS_CODES` count (``0``, undefined, and other
    codes are left out). Returns ``labelled`` (their number), ``agreement`` (the share where
    the state's code, :data:`STATE_WITS`, is the contractor's), ``per_code`` (that share per
    code, with the count) and the connections each side counts (:func:`connections`).
    """
    mapped = np.array([STATE_WITS.get(name, -1) for name in STATES])[states.codes]
    with np.errstate(invalid="ignore"):
        code = np.where(np.isfinite(activity), activity, -1).astype(np.int64)
    labelled = np.isin(code, list(WITS_CODES))
    per_code = {}
    for c, meaning in WITS_CODES.items():
        m = code == c
        if m.any():
            per_code[str(c)] = {"meaning": meaning, "samples": int(m.sum()), "agreement": float(np.mean(mapped[m] == c))}
    n = int(labelled.sum())
    return {
        "labelled": n,
        "agreement": float(np.mean(mapped[labelled] == code[labelled])) if n else None,
        "per_code": per_code,
        "connections": len(states.connections()),
        "connections_activity": len(connections(code == 2, code == 3, states.min_drilling_samples)),
    }
