"""One validated set of analysis settings, from the command line, a TOML file or Python.

:class:`Settings` is built and range-checked once (a frozen dataclass: every instance is a
valid one), then carried unchanged from the command line through the process pool or a Dask
worker to the stages. ``drillscope.analyze(path, settings)`` from Python therefore refuses
what ``drillscope analyze`` refuses, with the same sentence (:class:`~drillscope.errors.ParameterError`).

A settings file (``drillscope analyze --settings FILE``, :func:`load_settings`) holds one
``[analysis]`` table whose keys are the command-line options' names without the dashes::

    [analysis]
    string = "well.toml"        # a string or geometry TOML, relative to this file
    depth = 2500.0              # [m], with a geometry only
    model = "chain"             # or "reduced"
    causal = false
    speed_noise = 0.0           # [rad/s]; 0: measured on the log
    torque_noise = 0.0          # [N·m]; 0: measured on the log
    detector = "detector.toml"  # [severity], [detector] and [rig_state] tables
    window = 30.0               # [s]
    states = "drilling,sliding"
    depth_step = 10.0           # [m]
    start_depth = 0.0           # [m]
    identify = false
    bit_diameter = 0.2159       # [m], for MSE
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..detect.rigstate import DRILLING, STATES, RigStateSettings, load_rig_state_settings
from ..detect.windows import DetectorSettings, load_detector_settings
from ..errors import ParameterError
from ..estimation.statespace import MODELS
from ..io.log import MAX_WELL_DEPTH
from ..io.noise import Noise
from ..string.geometry import Geometry
from ..string.params import PAPER_STRING, DrillString

__all__ = ["Settings", "load_settings", "SETTINGS_KEYS"]

#: Largest noise level or window length taken [rad/s, N·m, s]: anything larger is a typing slip.
_LARGEST = 1e12


@dataclass(frozen=True)
class Settings:
    """How one log is analysed: string, estimator, detector, rig states and depth.

    Attributes
    ----------
    string : DrillString or Geometry
        The lumped string, or a string geometry rebuilt along the bit depth (default: the paper's).
    string_source : str
        Where the string came from, for the summary (a file name, or ``paper``).
    depth : float or None
        Fixed bit depth [m] for a geometry (default: the log's bit depth as it changes).
    model : str
        Estimator model, one of :data:`drillscope.estimation.statespace.MODELS`.
    smoother : bool
        The smoother's estimates (``True``) or the causal filter's.
    noise : Noise
        Surface-channel noise levels [rad/s, N·m, rad]; 0 measures a level on the log.
    detector : DetectorSettings
        Detector thresholds and options (``window_s`` [s] a fixed window length).
    use_downhole : bool
        Classify a measured ``downhole_speed`` where the log has one.
    rig_state : RigStateSettings
        Rig-state thresholds (drillscope.detect.rigstate).
    start_depth : float or None
        Bit depth [m] at the first sample, for depth tracked from the block.
    states : tuple of str
        Rig states the stick-slip statistics cover (:data:`drillscope.detect.rigstate.STATES`).
    depth_step : float
        Length of the per-depth intervals [m].
    identify : bool
        Identify the string from the log first (whole logs only).
    bit_diameter : float or None
        Bit diameter [m] for the mechanical specific energy (default: a geometry's ``[bit]
        diameter``; without either, no MSE is reported).

    Raises
    ------
    ParameterError
        On any value out of range, in one sentence naming the option and the fix.
    """

    string: DrillString | Geometry = PAPER_STRING
    string_source: str = "paper"
    depth: float | None = None
    model: str = "chain"
    smoother: bool = True
    noise: Noise = field(default_factory=lambda: Noise(0.0, 0.0, 0.0))
    detector: DetectorSettings = field(default_factory=DetectorSettings)
    use_downhole: bool = True
    rig_state: RigStateSettings = field(default_factory=RigStateSettings)
    start_depth: float | None = None
    states: tuple[str, ...] = DRILLING
    depth_step: float = 10.0
    identify: bool = False
    bit_diameter: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.string, (DrillString, Geometry)):
            raise ParameterError(f"string = {self.string!r} is not a drill string; give a string or geometry TOML "
                                 "with --string (drillscope.load_string).")
        if self.model not in MODELS:
            raise ParameterError(f"--model {self.model!r} is unknown; use {' or '.join(MODELS)}.")
        for name, value, unit in (("--speed-noise", self.noise.speed, "rad/s"),
                                  ("--torque-noise", self.noise.torque, "N·m"),
                                  ("angle noise", self.noise.angle, "rad")):
            _check(0 <= value < _LARGEST, name, value, f"give a positive, finite number [{unit}], or 0 to measure it "
                   "on the log")
        window = self.detector.window_s
        if window is not None:
            _check(0 < window < _LARGEST, "--window", window, "give a positive, finite number of seconds")
        states = tuple(self.states)
        unknown = [x for x in states if x not in STATES]
        if unknown or not states:
            raise ParameterError(f"--states {','.join(states)!r}: "
                                 f"{unknown[0] + ' is not a rig state' if unknown else 'names none'}; "
                                 f"give some of {', '.join(STATES)}, comma-separated.")
        object.__setattr__(self, "states", states)
        _check(0 < self.depth_step < 1e6, "--depth-step", self.depth_step, "give a positive number of metres")
        if self.bit_diameter is not None:
            _check(0.02 <= self.bit_diameter <= 2.0, "--bit-diameter", self.bit_diameter,
                   "give the bit diameter in metres, from 0.02 to 2 (8.5 in is 0.2159 m)")
        if self.start_depth is not None:
            _check(0 <= self.start_depth <= MAX_WELL_DEPTH, "--start-depth", self.start_depth,
                   f"give the bit depth at the first sample in metres, from 0 to {MAX_WELL_DEPTH:g}")
        if self.depth is not None:
            _check(0 < self.depth <= MAX_WELL_DEPTH, "--depth", self.depth,
                   f"give the bit depth in metres, above 0 and at most {MAX_WELL_DEPTH:g}")
            if not isinstance(self.string, Geometry):
                raise ParameterError(f"--depth {self.depth:g} applies to a string geometry; give one with --string, "
                                     "or leave out --depth for a lumped string.")
            self.string.lengths(self.depth)  # a depth the geometry cannot reach: its own sentence

    @classmethod
    def from_options(cls, *, string: Path | None = None, depth: float | None = None, model: str | None = None,
                     causal: bool | None = None, speed_noise: float | None = None, torque_noise: float | None = None,
                     detector: Path | None = None, window: float | None = None, states: str | None = None,
                     depth_step: float | None = None, start_depth: float | None = None, identify: bool | None = None,
                     bit_diameter: float | None = None, base: Settings | None = None) -> Settings:
        """The settings the command line's options give (files read, then checked); an
        option left at ``None`` keeps ``base``'s value (a settings file's, else the default)."""
        from ..string.geometry import load_string_or_geometry

        base = base or cls()
        det = load_detector_settings(detector) if detector is not None else base.detector
        if window is not None:
            det = replace(det, window_s=window)
        noise = Noise(base.noise.speed if speed_noise is None else speed_noise,
                      base.noise.torque if torque_noise is None else torque_noise, base.noise.angle)
        loaded = load_string_or_geometry(string) if string is not None else base.string  # sized and checked first
        if string is not None and isinstance(loaded, DrillString):
            # a lumped string file's [noise] (drillscope identify writes it) fills the levels not given
            from ..string.params import string_noise
            from ..tomlio import read_toml

            filed = string_noise(read_toml(string, ParameterError), str(string))
            if filed is not None:
                noise = Noise(noise.speed if speed_noise is not None else filed[0],
                              noise.torque if torque_noise is not None else filed[1], noise.angle)
        return cls(
            string=loaded,
            string_source=str(string) if string is not None else base.string_source,
            depth=depth if depth is not None else base.depth, model=model if model is not None else base.model,
            smoother=base.smoother if causal is None else not causal, noise=noise, detector=det,
            use_downhole=base.use_downhole,
            rig_state=load_rig_state_settings(detector) if detector is not None else base.rig_state,
            start_depth=start_depth if start_depth is not None else base.start_depth,
            states=tuple(x.strip() for x in states.split(",") if x.strip()) if states is not None else base.states,
            depth_step=depth_step if depth_step is not None else base.depth_step,
            identify=base.identify if identify is None else identify,
            bit_diameter=bit_diameter if bit_diameter is not None else base.bit_diameter)

    def replace(self, **changes: Any) -> Settings:
        """A copy with ``changes``, checked again."""
        return replace(self, **changes)


#: The keys of a settings file's ``[analysis]`` table.
SETTINGS_KEYS = ("string", "depth", "model", "causal", "speed_noise", "torque_noise", "detector", "window", "states",
                 "depth_step", "start_depth", "identify", "bit_diameter")


def load_settings(path: str | Path) -> Settings:
    """The :class:`Settings` of a settings file (module notes): one ``[analysis]`` table,
    file names in it relative to the file's folder.

    Raises
    ------
    ParameterError
        An unknown table or key, a value of the wrong type or out of range, in one sentence.
    """
    from ..tomlio import read_toml

    path = Path(path)
    doc = read_toml(path, ParameterError)
    if set(doc) != {"analysis"} or not isinstance(doc["analysis"], dict):
        raise ParameterError(f"{path}: a settings file holds one [analysis] table; keys: {', '.join(SETTINGS_KEYS)}.")
    table = doc["analysis"]
    bad = sorted(set(table) - set(SETTINGS_KEYS))
    if bad:
        raise ParameterError(f"{path}: [analysis] has unknown key {bad[0]!r}; use {', '.join(SETTINGS_KEYS)}.")
    kinds = {"string": str, "detector": str, "model": str, "states": str, "causal": bool, "identify": bool}
    values: dict[str, Any] = {}
    for key, value in table.items():
        kind = kinds.get(key, float)
        ok = isinstance(value, kind) if kind is not float else (isinstance(value, (int, float))
                                                                and not isinstance(value, bool))
        if not ok:
            what = {str: "text in quotes", bool: "true or false", float: "number"}[kind]
            raise ParameterError(f"{path}: analysis.{key} = {value!r} is not a {what.split(' ')[0]}; write "
                                 f"{'a ' + what if kind is float else what}.")
        if kind is float and not math.isfinite(value):
            raise ParameterError(f"{path}: analysis.{key} = {value!r} is not a finite number; write a plain number.")
        values[key] = (path.parent / value) if key in ("string", "detector") else value
    noise = Noise(float(values.get("speed_noise", 0.0)), float(values.get("torque_noise", 0.0)), 0.0)
    for name, value in (("speed_noise", noise.speed), ("torque_noise", noise.torque)):
        _check(value >= 0, f"{path}: analysis.{name}", value, "give a positive number, or 0 to measure it on the log")
    base = Settings(noise=noise)
    return Settings.from_options(**{k: v for k, v in values.items() if k not in ("speed_noise", "torque_noise")},
                                 base=base)


def _check(ok: bool, name: str, value: float, fix: str) -> None:
    if not ok or not math.isfinite(value):
        raise ParameterError(f"{name} = {value:g} is impossible; {fix}.")
