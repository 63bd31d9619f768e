"""Simulator sweeps, the specification: a grid of scenarios around a base one.

The run (drillscope.pipeline.sweeprun) simulates and classifies every point; the map
(drillscope.pipeline.sweepmap) draws the result.

A sweep simulates a base scenario at every point of a grid of set-points, weights on bit
and drill-string parameters, classifies the true bit speed of each run the way the
detector classifies a window, and tabulates severity, period and stick fraction over the
grid: the map an engineer picks an operating window from. A sweep file::

    base = "pi"               # a preset name, or a scenario file ("*.toml", relative to this file)
    name = "pi-envelope"      # optional (default: the file's stem)
    duration = 150.0          # s (default: the base scenario's)
    output_rate = 20.0        # Hz (default: the base scenario's)
    skip = 90.0               # s left out of the classification (default 60 % of duration)
    start = "base"            # "base", "rest" or "steady" (default below)

    [sweep]                   # the axes, in order: the map's x, y, then panels
    setpoint = {start = 4.0, stop = 30.0, num = 20}   # rad/s (or setpoint_rpm, in rpm)
    wob = [1.0e5, 2.0e5, 3.0e5, 4.0e5]                # N

An axis is a list of increasing values or ``{start, stop, num}`` (``num`` evenly spaced
values, both ends included). Its key is ``setpoint`` [rad/s] (``setpoint_rpm`` in a file
is converted to rad/s when read, the only unit conversion), or any symbol of the
``[string]`` or ``[friction]`` tables (``wob`` [N], ``kp`` [N·m/rad], ``cb``, ``mu_w``,
``nu``, ...: drillscope.string.params), in SI. One to three axes: the grid is their Cartesian
product (all points, in the table), the map shows the first axis across and the second up,
and a third axis (at most :data:`MAX_PANELS` values) gives one panel per value.

Every point is the base scenario with the point's values, started as ``start`` says:
``base`` keeps the base scenario's initial state (the paper's rest unless its
``[initial]`` table says otherwise), ``rest`` starts from the paper's rest, ``steady``
starts wound up at the point's own set-point and string (``[initial] start = "steady"``).
A sweep file's default is ``steady`` when the base scenario file starts steady, ``base``
otherwise. The model is bistable (docs/model.md §10): from rest a low set-point winds up
into stick-slip that a steady start at the same point would not show, so the two starts
answer different questions (starting to drill, against staying at a point).

Each point is classified from the simulator's true bit speed after ``skip`` seconds, as one
window with the detector's settings (drillscope.detect.windows): the swing index
``SSI = (max − min)/(2·mean)`` and its class, the stick fraction, the period by the
detector's autocorrelation (:func:`drillscope.detect.windows.dominant_period`, only where the
class is above ``none``), and the bit-speed minimum, mean and maximum. The simulation is
deterministic: sensor noise, the only random part of a scenario, is not used.

A point whose scenario is impossible (for instance a swept ``Rh`` below the collar radius)
or whose integration fails is kept in the table with ``status = "failed"`` and its error
sentence, and counted.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from ..errors import ScenarioError
from ..string.params import PAPER_STRING, DrillString, Friction, string_from_tables
from ..tomlio import read_toml
from .controllers import LQG, PI
from .integrate import initial_state
from .scenario import Scenario, load_preset, load_scenario, preset_names, settle_controller, steady_state

if TYPE_CHECKING:
    pass

__all__ = ["SweepSpec", "load_sweep", "sweep_from_dict", "point_scenario", "axis_names", "axis_unit", "axis_doc", "RPM",
           "FRICTION_AXES", "STARTS",
           "MAX_PANELS", "DEFAULT_SKIP_FRACTION"]

#: Start rules of the points (see the module docstring).
STARTS = ("base", "rest", "steady")
#: Share of the duration left out of each point's classification by default: 90 s of a 150 s
#: run, leaving 60 s (four first natural periods of the paper's string). With 30 s left out
#: (drillscope validate's wind-up), torsional oscillations still decaying after the start
#: are classed mild or moderate (docs/sweep.md).
DEFAULT_SKIP_FRACTION = 0.6
#: Most values of a third axis (one map panel each).
MAX_PANELS = 12
#: Most axes of a sweep.
MAX_AXES = 3
#: Fewest samples after ``skip`` a point needs to be classified.
MIN_SAMPLES = 16
#: Most output samples of one point (a day at 100 Hz is 8.64 million): every worker holds
#: a point's whole trajectory.
MAX_SAMPLES = 10_000_000
#: Radians per second in one rpm.
RPM = 2.0 * math.pi / 60.0

_STRING = {f.name: f for f in fields(DrillString) if f.name != "friction"}
#: The bit-friction axes: the fields of :class:`~drillscope.string.params.Friction` by name.
FRICTION_AXES = {f.name: f for f in fields(Friction)}


def axis_names() -> list[str]:
    """Every key a sweep axis may have: ``setpoint`` and the string and friction symbols."""
    return ["setpoint", *_STRING, *FRICTION_AXES]


def axis_unit(name: str) -> str:
    """SI unit of an axis."""
    if name == "setpoint":
        return "rad/s"
    return (_STRING.get(name) or FRICTION_AXES[name]).metadata["unit"]


def axis_doc(name: str) -> str:
    """What an axis is, in words (the parameter's description)."""
    if name == "setpoint":
        return "top-drive speed set-point"
    return (_STRING.get(name) or FRICTION_AXES[name]).metadata["doc"]


# --------------------------------------------------------------------------------------------
# the spec


@dataclass(frozen=True, eq=False)
class SweepSpec:
    """What a sweep simulates.

    Attributes
    ----------
    base : Scenario
        The scenario every point starts from (its duration and output rate are used).
    axes : dict of str to ndarray
        Axis name -> increasing values [SI]; the order is the map's: x, y, panels.
    skip : float, optional
        Time left out of each point's classification [s] (the wind-up from the start and
        the decay of its transient); default :data:`DEFAULT_SKIP_FRACTION` of the duration.
    start : str
        ``base``, ``rest`` or ``steady`` (module docstring).
    name : str
        Name of the sweep (titles, ``sweep.json``).
    source : str
        Where the spec came from, for error messages.

    Raises
    ------
    ScenarioError
        On an unknown, empty, unordered or impossible axis, or an impossible option.
    """

    base: Scenario
    axes: dict[str, np.ndarray]
    skip: float | None = None
    start: str = "base"
    name: str = "sweep"
    source: str = field(default="sweep", compare=False)

    def __post_init__(self) -> None:
        axes = {str(k): np.array(v, dtype=float, ndmin=1) for k, v in dict(self.axes).items()}
        object.__setattr__(self, "axes", axes)
        _check_spec(self)

    @property
    def skip_s(self) -> float:
        """Time left out of each point's classification [s]: ``skip``, or by default
        :data:`DEFAULT_SKIP_FRACTION` of the base scenario's duration."""
        return DEFAULT_SKIP_FRACTION * self.base.duration if self.skip is None else float(self.skip)

    @property
    def shape(self) -> tuple[int, ...]:
        """Values per axis."""
        return tuple(v.size for v in self.axes.values())

    @property
    def size(self) -> int:
        """Number of grid points."""
        return int(np.prod(self.shape))

    def point(self, index: int) -> dict[str, float]:
        """The axis values of grid point ``index`` (C order: the last axis varies fastest)."""
        where = np.unravel_index(index, self.shape)
        return {k: float(v[i]) for (k, v), i in zip(self.axes.items(), where)}

    def with_(self, **changes: Any) -> "SweepSpec":
        """A validated copy with some fields changed."""
        return replace(self, **changes)


def _check_spec(spec: SweepSpec) -> None:
    src = spec.source
    if not spec.axes:
        raise ScenarioError(f"{src}: [sweep] has no axis; add one, e.g. setpoint = [8.0, 11.6, 16.0].")
    if len(spec.axes) > MAX_AXES:
        raise ScenarioError(f"{src}: [sweep] has {len(spec.axes)} axes; a sweep has at most {MAX_AXES}, so fix "
                            "the others in the base scenario.")
    known = axis_names()
    for name, values in spec.axes.items():
        where = f"{src}: [sweep] {name}"
        if name not in known:
            raise ScenarioError(f"{where} is not a sweep axis; use setpoint or a [string] or [friction] symbol "
                                f"({', '.join(known[1:])}).")
        unit = axis_unit(name)
        if values.ndim != 1:
            raise ScenarioError(f"{where} is not a flat list of values; give one number per grid line [{unit}].")
        if values.size == 0:
            raise ScenarioError(f"{where} has no values; give at least one.")
        if not np.all(np.isfinite(values)):
            raise ScenarioError(f"{where} has a value that is not finite; give finite numbers [{unit}].")
        if values.size > 1 and not np.all(np.diff(values) > 0):
            raise ScenarioError(f"{where} values must increase without repeats; write them in increasing order.")
        rule = ">0" if name == "setpoint" else (_STRING.get(name) or FRICTION_AXES[name]).metadata["rule"]
        low = float(values[0])
        if (rule in (">0", ">R") and not low > 0) or (rule == ">=0" and not low >= 0):
            need = "zero or positive" if rule == ">=0" else "positive"
            raise ScenarioError(f"{where} = {low:g} is impossible ({axis_doc(name)} must be {need}); "
                                f"give values {'>= 0' if rule == '>=0' else '> 0'} [{unit}].")
    if len(spec.axes) == 3 and spec.shape[2] > MAX_PANELS:
        name = list(spec.axes)[2]
        raise ScenarioError(f"{src}: [sweep] {name} has {spec.shape[2]} values; a third axis draws one map per "
                            f"value, so give at most {MAX_PANELS}.")
    controller = spec.base.controller
    if ("setpoint" in spec.axes or spec.start == "steady") and not isinstance(controller, (PI, LQG)):
        what = "a setpoint axis" if "setpoint" in spec.axes else "start = 'steady'"
        raise ScenarioError(f"{src}: {what} needs a set-point, but the base scenario {spec.base.name!r} has an "
                            "open-loop controller; use a pi or lqg base scenario.")
    if spec.start not in STARTS:
        raise ScenarioError(f"{src}: start = {spec.start!r} is unknown; use one of {', '.join(STARTS)}.")
    skip = spec.skip
    if skip is not None and (isinstance(skip, bool) or not isinstance(skip, (int, float)) or not math.isfinite(skip)
                             or skip < 0):
        raise ScenarioError(f"{src}: skip = {skip!r} is impossible; give the wind-up to leave out as seconds >= 0.")
    samples = spec.base.duration * spec.base.output_rate
    if samples > MAX_SAMPLES:
        raise ScenarioError(f"{src}: duration {spec.base.duration:g} s at {spec.base.output_rate:g} Hz makes "
                            f"{samples:.3g} samples per point, more than {MAX_SAMPLES:.0e}; shorten the duration or "
                            "lower output_rate.")
    skip = spec.skip_s
    left = spec.base.duration - skip
    if left * spec.base.output_rate < MIN_SAMPLES:
        raise ScenarioError(f"{src}: skip = {skip:g} s leaves {max(left, 0.0):g} s of the {spec.base.duration:g} s "
                            f"scenario, fewer than {MIN_SAMPLES} samples; lengthen duration or shorten skip.")


def _axis_from_toml(source: str, key: str, value: Any) -> np.ndarray:
    where = f"{source}: [sweep] {key}"
    if isinstance(value, Mapping):
        extra = sorted(set(value) - {"start", "stop", "num"})
        missing = sorted({"start", "stop", "num"} - set(value))
        if extra or missing:
            bad = f"has unknown key {extra[0]!r}" if extra else f"has no {missing[0]}"
            raise ScenarioError(f"{where} {bad}; write {{start = <first>, stop = <last>, num = <count>}} or a list.")
        num = value["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 2:
            raise ScenarioError(f"{where} num = {num!r} is impossible; give a whole number of values >= 2 "
                                "(or a list for fewer).")
        ends = []
        for end in ("start", "stop"):
            v = value[end]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"{where} {end} = {v!r} is not a finite number; give it in SI units.")
            ends.append(float(v))
        if not ends[1] > ends[0]:
            raise ScenarioError(f"{where} stop = {ends[1]:g} is not above start = {ends[0]:g}; give stop > start.")
        return np.linspace(ends[0], ends[1], num)
    if isinstance(value, list):
        if not value:
            raise ScenarioError(f"{where} = [] has no values; give at least one.")
        for v in value:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"{where} holds {v!r}, which is not a finite number; give numbers in SI units.")
        return np.array(value, dtype=float)
    raise ScenarioError(f"{where} = {value!r} is not an axis; give a list of values or {{start, stop, num}}.")


_TOP_KEYS = ("base", "name", "duration", "output_rate", "skip", "start")


def sweep_from_dict(doc: Mapping[str, Any], source: str = "sweep", folder: str | os.PathLike[str] = ".",
                    base_string: DrillString | None = None) -> SweepSpec:
    """Build a validated :class:`SweepSpec` from a parsed sweep file.

    Parameters
    ----------
    doc : mapping
        The parsed TOML document (module docstring).
    source : str
        File name for error messages.
    folder : path-like
        Where a base scenario file named in ``base`` is looked for.
    base_string : DrillString, optional
        Parameters the base scenario's ``[string]`` and ``[friction]`` tables override
        (``--string FILE``; default the paper's).

    Raises
    ------
    ScenarioError
        With one sentence naming the file, the key and the fix.
    """
    for key, value in doc.items():
        if key == "sweep":
            if not isinstance(value, Mapping):
                raise ScenarioError(f"{source}: sweep must be a table of axes, written [sweep].")
        elif isinstance(value, Mapping):
            raise ScenarioError(f"{source}: unknown table [{key}]; a sweep file has top-level options "
                                f"({', '.join(_TOP_KEYS)}) and one [sweep] table of axes.")
        elif key in axis_names() or key == "setpoint_rpm":
            raise ScenarioError(f"{source}: axis {key!r} stands outside [sweep]; put it under the [sweep] header.")
        elif key not in _TOP_KEYS:
            raise ScenarioError(f"{source}: unknown key {key!r}; use {', '.join(_TOP_KEYS)} and a [sweep] table.")
    base_name = doc.get("base")
    if not isinstance(base_name, str) or not base_name:
        raise ScenarioError(f"{source}: has no base scenario; add base = \"pi\" (a preset) or base = \"file.toml\".")
    strings = base_string or PAPER_STRING
    if base_name.endswith(".toml"):
        path = Path(folder) / base_name
        if not path.is_file():
            raise ScenarioError(f"{source}: base = {base_name!r} names no file ({path}); give the scenario file's "
                                "path relative to the sweep file.")
        base_doc = read_toml(path, ScenarioError)
        base = load_scenario(path, strings)
    elif base_name in preset_names():
        base_doc = tomllib.loads((resources.files("drillscope.sim") / "presets" / f"{base_name}.toml")
                                 .read_text("utf-8"))
        base = load_preset(base_name, strings)
    else:
        raise ScenarioError(f"{source}: base = {base_name!r} is neither a preset ({', '.join(preset_names())}) nor "
                            "a scenario file; name a preset or a file ending in .toml.")
    changes: dict[str, Any] = {}
    for key in ("duration", "output_rate", "skip"):
        if key in doc:
            v = doc[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not v >= 0 \
                    or (key != "skip" and v == 0):
                need = "zero or positive" if key == "skip" else "positive"
                unit = "Hz" if key == "output_rate" else "s"
                raise ScenarioError(f"{source}: {key} = {v!r} is impossible; give a {need} number [{unit}].")
            changes[key] = float(v)
    if "duration" in changes or "output_rate" in changes:
        base = base.with_(duration=changes.get("duration", base.duration),
                          output_rate=changes.get("output_rate", base.output_rate))
    initial = base_doc.get("initial", {})
    steady = isinstance(initial, Mapping) and initial.get("start") == "steady"
    start = doc.get("start", "steady" if steady else "base")
    if start not in STARTS:
        raise ScenarioError(f"{source}: start = {start!r} is unknown; use one of {', '.join(STARTS)}.")
    name = doc.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ScenarioError(f"{source}: name = {name!r} is not a string; quote it.")
    table = doc.get("sweep", {})
    if "setpoint" in table and "setpoint_rpm" in table:
        raise ScenarioError(f"{source}: [sweep] has both setpoint and setpoint_rpm; keep one.")
    axes = {}
    for key, value in table.items():
        values = _axis_from_toml(source, key, value)
        if key == "setpoint_rpm":
            key, values = "setpoint", values * RPM
        axes[key] = values
    return SweepSpec(base=base, axes=axes, skip=changes.get("skip"), start=start, name=name,
                     source=source)


def load_sweep(path: str | os.PathLike[str], base_string: DrillString | None = None) -> SweepSpec:
    """Read a sweep file (module docstring); a base scenario file is found beside it.

    Parameters
    ----------
    path : path-like
        The sweep TOML file.
    base_string : DrillString, optional
        Parameters under the base scenario's own ``[string]`` table (``--string FILE``).

    Raises
    ------
    ScenarioError
        With one sentence naming the file, the key and the fix.
    """
    return sweep_from_dict(read_toml(path, ScenarioError), str(path), Path(path).parent, base_string)


# --------------------------------------------------------------------------------------------
# one point


def _label(values: Mapping[str, float]) -> str:
    return " ".join(f"{k}={v:g}" for k, v in values.items())


def point_scenario(spec: SweepSpec, index: int) -> Scenario:
    """The scenario of grid point ``index``: the base with the point's values and start.

    Raises
    ------
    ParameterError
        When the point's string is impossible (its message names the point).
    """
    values = spec.point(index)
    base = spec.base
    where = f"{spec.source}: point {index} ({_label(values)})"
    string = string_from_tables({k: v for k, v in values.items() if k in _STRING},
                                {k: v for k, v in values.items() if k in FRICTION_AXES}, base=base.string, source=where)
    controller = base.controller
    if "setpoint" in values:
        controller = replace(controller, setpoint=values["setpoint"])  # type: ignore[type-var]
    if spec.start == "steady":
        state = steady_state(string, controller.setpoint, base.rule)  # type: ignore[union-attr]
        settle_controller(state, string, controller)
    elif spec.start == "rest":
        state = initial_state()
    else:
        state = np.asarray(base.state0, dtype=float)
    return base.with_(name=f"{base.name} {_label(values)}", controller=controller, string=string,
                      state0=tuple(float(v) for v in state))
