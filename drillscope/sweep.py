"""Simulator sweeps: the stick-slip map of an operating envelope.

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
``nu``, ...: drillscope.params), in SI. One to three axes: the grid is their Cartesian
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
window with the detector's settings (drillscope.detect): the swing index
``SSI = (max − min)/(2·mean)`` and its class, the stick fraction, the period by the
detector's autocorrelation (:func:`drillscope.detect.dominant_period`, only where the
class is above ``none``), and the bit-speed minimum, mean and maximum. The simulation is
deterministic: sensor noise, the only random part of a scenario, is not used.

A point whose scenario is impossible (for instance a swept ``Rh`` below the collar radius)
or whose integration fails is kept in the table with ``status = "failed"`` and its error
sentence, and counted.
"""

from __future__ import annotations

import json
import math
import os
import time
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np

from . import __version__
from .controllers import LQG, PI
from .detect import SEVERITIES, DetectorSettings, dominant_period, natural_period, severity_of
from .errors import FormatError, ScenarioError
from .integrate import initial_state
from .outputs import atomic_folder, check_folder
from .params import PAPER_STRING, DrillString, Friction, string_from_tables
from .pool import Outcome, default_jobs, run
from .report import COLOURS
from .scenario import Scenario, settle_controller, load_preset, load_scenario, preset_names, steady_state
from .tomlio import read_toml

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

__all__ = ["SweepSpec", "SweepResult", "load_sweep", "sweep_from_dict", "run_sweep", "write_sweep",
           "point_scenario", "classify_bit_speed", "map_figure", "axis_names", "SEVERITY_COLOURS",
           "SWEEP_FILES", "STARTS", "MAX_PANELS", "DEFAULT_SKIP_FRACTION"]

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
#: Class colours of the map, from green (none) to dark red (critical): the report's.
SEVERITY_COLOURS = {s: COLOURS[s] for s in SEVERITIES}  # the report's palette
_FAILED_COLOUR = "#bdbdbd"
#: Files :func:`write_sweep` writes.
SWEEP_FILES = ("sweep.csv", "sweep.json", "map.png")
SCHEMA = "drillscope.sweep/1"
_RPM = 2.0 * math.pi / 60.0  # rad/s per rpm

_STRING = {f.name: f for f in fields(DrillString) if f.name != "friction"}
_FRICTION = {f.name: f for f in fields(Friction)}
#: Per-point results: column -> unit.
RESULT_UNITS = {
    "status": "", "severity": "", "ssi": "-", "period_s": "s", "stick_fraction": "-",
    "bit_speed_min": "rad/s", "bit_speed_mean": "rad/s", "bit_speed_max": "rad/s",
    "max_surface_ratio": "-", "wall_contact_fraction": "-", "natural_period_s": "s", "steps": "", "error": "",
}


def axis_names() -> list[str]:
    """Every key a sweep axis may have: ``setpoint`` and the string and friction symbols."""
    return ["setpoint", *_STRING, *_FRICTION]


def axis_unit(name: str) -> str:
    """SI unit of an axis."""
    if name == "setpoint":
        return "rad/s"
    return (_STRING.get(name) or _FRICTION[name]).metadata["unit"]


def _axis_doc(name: str) -> str:
    if name == "setpoint":
        return "top-drive speed set-point"
    return (_STRING.get(name) or _FRICTION[name]).metadata["doc"]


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
        rule = ">0" if name == "setpoint" else (_STRING.get(name) or _FRICTION[name]).metadata["rule"]
        low = float(values[0])
        if (rule in (">0", ">R") and not low > 0) or (rule == ">=0" and not low >= 0):
            need = "zero or positive" if rule == ">=0" else "positive"
            raise ScenarioError(f"{where} = {low:g} is impossible ({_axis_doc(name)} must be {need}); "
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
        base_doc = tomllib.loads((resources.files("drillscope") / "presets" / f"{base_name}.toml").read_text("utf-8"))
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
            key, values = "setpoint", values * _RPM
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
                                {k: v for k, v in values.items() if k in _FRICTION}, base=base.string, source=where)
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


def classify_bit_speed(t: np.ndarray, bit_speed: np.ndarray, surface_speed: np.ndarray | None = None, *,
                       settings: DetectorSettings | None = None) -> dict[str, Any]:
    """Classify a bit-speed record as one detector window.

    Parameters
    ----------
    t : ndarray
        Time [s].
    bit_speed : ndarray
        Bit speed [rad/s].
    surface_speed : ndarray, optional
        Top-drive speed [rad/s], for the ratio of the bit's peak to the mean surface speed.
    settings : DetectorSettings, optional
        Thresholds and stick speed (default the detector's).

    Returns
    -------
    dict
        ``severity``, ``ssi`` [-] (infinite when the mean bit speed is not positive),
        ``period_s`` [s] (None for ``none`` or no clear oscillation), ``stick_fraction``
        [-], ``bit_speed_min``, ``bit_speed_mean``, ``bit_speed_max`` [rad/s] and
        ``max_surface_ratio`` [-] (None without a positive surface speed).
    """
    settings = settings or DetectorSettings()
    x = np.asarray(bit_speed, dtype=float)
    lo, mean, hi = float(x.min()), float(x.mean()), float(x.max())
    ssi = (hi - lo) / (2.0 * mean) if mean > 0 else math.inf
    severity = severity_of(ssi, settings.thresholds)
    surface = float(np.mean(surface_speed)) if surface_speed is not None else math.nan
    return {
        "severity": severity,
        "ssi": ssi,
        "period_s": dominant_period(np.asarray(t, dtype=float), x) if severity != "none" else None,
        "stick_fraction": float(np.mean(x < settings.stick_speed)),
        "bit_speed_min": lo,
        "bit_speed_mean": mean,
        "bit_speed_max": hi,
        "max_surface_ratio": hi / surface if surface > 0 else None,
    }


def _run_point(task: tuple[SweepSpec, int, DetectorSettings]) -> dict[str, Any]:
    """Simulate and classify one grid point (a pool task; module level so that it pickles)."""
    from .simulate import simulate

    spec, index, settings = task
    scenario = point_scenario(spec, index)
    tr = simulate(scenario).trajectory
    keep = tr.t >= spec.skip_s - 1e-9
    figures = classify_bit_speed(tr.t[keep], tr.states[keep, 7], tr.states[keep, 4], settings=settings)
    radius = np.hypot(tr.states[keep, 8], tr.states[keep, 9])
    return {**figures, "wall_contact_fraction": float(np.mean(radius > scenario.string.clearance)),
            "natural_period_s": natural_period(scenario.string), "steps": tr.steps}


# --------------------------------------------------------------------------------------------
# the sweep


@dataclass(frozen=True, eq=False)
class SweepResult:
    """A sweep's points and figures.

    Attributes
    ----------
    spec : SweepSpec
    table : pandas.DataFrame
        One row per grid point in grid order: the axis values [SI], ``status`` (``ok`` or
        ``failed``), the figures of :func:`classify_bit_speed`, ``wall_contact_fraction``
        [-] (share of the classified time with the collar against the borehole wall: the
        whirl that bounds the window at high speed), ``natural_period_s`` [s] of the
        point's string, integration ``steps`` and ``error`` (the failure's sentence, empty
        when ok). Failed points have no figures (NaN, None) and ``steps`` -1.
    natural_period_s : float
        First torsional natural period of the base scenario's string [s].
    settings : DetectorSettings
        Thresholds and stick speed used.
    elapsed_s : float
        Wall time of the run [s].
    workers : str
        Where it ran: ``serial``, ``<n> local processes`` or the scheduler address.
    """

    spec: SweepSpec
    table: "pd.DataFrame"
    natural_period_s: float
    settings: DetectorSettings
    elapsed_s: float = 0.0
    workers: str = "serial"

    @property
    def failed(self) -> int:
        """Number of points whose simulation failed."""
        return int((self.table["status"] == "failed").sum())

    def grid(self, column: str) -> np.ndarray:
        """One column of the table shaped as the grid (``spec.shape``, axes in order)."""
        return self.table[column].to_numpy().reshape(self.spec.shape)

    def severity_count(self) -> dict[str, int]:
        """Points per class (and ``failed``)."""
        counts = self.table["severity"].value_counts()
        return {**{s: int(counts.get(s, 0)) for s in SEVERITIES}, "failed": self.failed}

    def summary(self) -> dict[str, Any]:
        """The ``sweep.json`` document (schema ``drillscope.sweep/1``, SI units)."""
        spec, base = self.spec, self.spec.base
        rows = [{k: _plain(v) for k, v in row.items()} for row in self.table.to_dict(orient="records")]
        return {
            "schema": SCHEMA,
            "drillscope": __version__,
            "name": spec.name,
            "source": spec.source,
            "base": {"name": base.name, "description": base.description,
                     "controller": type(base.controller).__name__.lower(),
                     "setpoint": getattr(base.controller, "setpoint", None), "wob": base.string.wob},
            "duration_s": base.duration,
            "output_rate_hz": base.output_rate,
            "skip_s": spec.skip_s,
            "start": spec.start,
            "axes": [{"name": k, "unit": axis_unit(k), "values": v.tolist()} for k, v in spec.axes.items()],
            "points": spec.size,
            "failed": self.failed,
            "severity_count": self.severity_count(),
            "thresholds": dict(zip(SEVERITIES[1:], self.settings.thresholds)),
            "stick_speed": self.settings.stick_speed,
            "natural_period_s": self.natural_period_s,
            "elapsed_s": self.elapsed_s,
            "workers": self.workers,
            "units": {**{k: axis_unit(k) for k in spec.axes}, **RESULT_UNITS},
            "rows": rows,
        }


def _plain(value: Any) -> Any:
    """A JSON-safe scalar: NaN and infinities become None, numpy scalars Python ones."""
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def _table(spec: SweepSpec, outcomes: Sequence[Outcome[dict[str, Any]]]) -> "pd.DataFrame":
    import pandas as pd

    grid = np.meshgrid(*spec.axes.values(), indexing="ij")
    columns: dict[str, Any] = {k: g.ravel() for k, g in zip(spec.axes, grid)}
    empty = {"severity": None, "ssi": math.nan, "period_s": None, "stick_fraction": math.nan,
             "bit_speed_min": math.nan, "bit_speed_mean": math.nan, "bit_speed_max": math.nan,
             "max_surface_ratio": None, "wall_contact_fraction": math.nan, "natural_period_s": math.nan,
             "steps": -1}
    rows = []
    for o in outcomes:
        value = o.value if o.ok and o.value is not None else empty
        rows.append({"status": "ok" if o.ok else "failed", **value, "error": o.error or ""})
    for key in RESULT_UNITS:
        columns[key] = [r[key] for r in rows]
    table = pd.DataFrame(columns)
    for key in ("ssi", "period_s", "stick_fraction", "bit_speed_min", "bit_speed_mean", "bit_speed_max",
                "max_surface_ratio", "wall_contact_fraction", "natural_period_s"):
        table[key] = pd.to_numeric(table[key], errors="coerce").astype(float)
    table["steps"] = table["steps"].astype(np.int64)
    return table


def run_sweep(spec: SweepSpec, *, jobs: int | None = None, scheduler: str | None = None,
              settings: DetectorSettings | None = None,
              on_done: Callable[[Outcome[dict[str, Any]]], None] | None = None) -> SweepResult:
    """Simulate and classify every grid point, one task per point.

    Parameters
    ----------
    spec : SweepSpec
    jobs : int, optional
        Local worker processes (default: the usable cores; 1 runs in this process).
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``): run on its cluster instead.
    settings : DetectorSettings, optional
        Class thresholds and stick speed (default the detector's).
    on_done : callable, optional
        Called with each point's :class:`drillscope.pool.Outcome` as it completes
        (``outcome.index`` is the grid point, ``outcome.ok`` whether it simulated).

    Returns
    -------
    SweepResult
        Every point, failed ones included.
    """
    settings = settings or DetectorSettings()
    tasks = [(spec, i, settings) for i in range(spec.size)]
    t0 = time.perf_counter()
    outcomes = run(_run_point, tasks, jobs=jobs, scheduler=scheduler, preload=("drillscope.sweep",),
                   on_done=on_done)
    elapsed = time.perf_counter() - t0
    n = jobs or default_jobs()
    workers = scheduler or ("serial" if n == 1 or spec.size <= 1 else f"{min(n, spec.size)} local processes")
    return SweepResult(spec=spec, table=_table(spec, outcomes), natural_period_s=natural_period(spec.base.string),
                       settings=settings, elapsed_s=elapsed, workers=workers)


# --------------------------------------------------------------------------------------------
# output


def check_sweep_folder(out: Path, force: bool) -> None:
    """Refuse a sweep output folder that cannot or must not be written
    (:func:`drillscope.outputs.check_folder`)."""
    check_folder(Path(out), force, lambda name: name in SWEEP_FILES, "sweep result")


def write_sweep(result: SweepResult, folder: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Write ``sweep.csv``, ``sweep.json`` and ``map.png`` into ``folder``, atomically.

    The files are written into a temporary folder beside ``folder``, which then takes its
    place: the folder appears complete or not at all, and a replaced one is never left half
    overwritten.

    Parameters
    ----------
    result : SweepResult
    folder : path-like
        The output folder; it must not exist unless ``force``.
    force : bool
        Replace an existing folder that holds only sweep results.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    FormatError
        When the folder exists (without ``force``) or holds other files.
    """
    out = Path(folder)
    check_sweep_folder(out, force)
    with atomic_folder(out, force, lambda name: name in SWEEP_FILES) as tmp:
        result.table.to_csv(tmp / "sweep.csv", index=False)
        doc = result.summary()
        (tmp / "sweep.json").write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
        map_figure(result).savefig(tmp / "map.png", dpi=110)
    return out


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around increasing centres (half-way between neighbours)."""
    if values.size == 1:
        half = 0.5 * abs(values[0]) or 0.5
        return np.array([values[0] - half, values[0] + half])
    mid = 0.5 * (values[1:] + values[:-1])
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])


def _axis_text(name: str) -> tuple[str, str, float]:
    """What an axis is, its displayed unit ("" for none) and the factor from SI to that unit."""
    if name == "setpoint":
        return "top-drive set-point", "rad/s", 1.0
    if name == "wob":
        return "weight on bit", "kN", 1e-3
    unit = axis_unit(name)
    return f"{_axis_doc(name)} {name}", "" if unit == "-" else unit, 1.0


def _axis_label(name: str) -> tuple[str, float]:
    """Axis label with its unit, and the factor from SI to the displayed unit."""
    what, unit, factor = _axis_text(name)
    return (f"{what} [{unit}]" if unit else what), factor


def _base_value(spec: SweepSpec, name: str) -> float | None:
    if name == "setpoint":
        return getattr(spec.base.controller, "setpoint", None)
    if name in _FRICTION:
        return float(getattr(spec.base.string.friction, name))
    return float(getattr(spec.base.string, name))


def _cells(result: SweepResult) -> tuple[np.ndarray, np.ndarray]:
    """Class codes (-1 failed, else the index in SEVERITIES) and periods [s], shaped
    (x, y, panel) whatever the number of axes."""
    spec = result.spec
    code = np.full(spec.size, -1.0)
    sev = result.table["severity"].to_numpy()
    for i, s in enumerate(SEVERITIES):
        code[sev == s] = i
    period = result.table["period_s"].to_numpy(dtype=float)
    shape = spec.shape + (1,) * (3 - len(spec.shape))
    return code.reshape(shape), period.reshape(shape)


def _draw_panel(ax: Any, result: SweepResult, code: np.ndarray, period: np.ndarray, font: float,
                ring: bool) -> None:
    """One map: coloured cells, the periods written in them, the base point ringed (when
    ``ring`` and it lies on the map)."""
    from matplotlib.colors import BoundaryNorm, ListedColormap

    spec = result.spec
    names = list(spec.axes)
    _, xf = _axis_label(names[0])
    yf = _axis_label(names[1])[1] if len(names) > 1 else 1.0
    xs = spec.axes[names[0]] * xf
    ys = spec.axes[names[1]] * yf if len(names) > 1 else np.array([0.0])
    ex, ey = _edges(xs), _edges(ys)
    cmap = ListedColormap([_FAILED_COLOUR, *SEVERITY_COLOURS.values()])
    norm = BoundaryNorm(np.arange(-1.5, len(SEVERITIES)), cmap.N)
    ax.pcolormesh(ex, ey, code.T, cmap=cmap, norm=norm, edgecolors="white", linewidth=0.6)
    for (i, j), c in np.ndenumerate(code):
        if c < 0:
            ax.text(xs[i], ys[j], "×", ha="center", va="center", fontsize=font, zorder=4)
        elif c > 0 and math.isfinite(period[i, j]):
            ax.text(xs[i], ys[j], f"{period[i, j]:.1f}", ha="center", va="center", fontsize=font,
                    color="white" if c >= SEVERITIES.index("severe") else "black", zorder=4)
    bx = _base_value(spec, names[0])
    by = _base_value(spec, names[1]) if len(names) > 1 else 0.0
    if ring and bx is not None and by is not None:
        bx, by = bx * xf, by * yf
        if ex[0] <= bx <= ex[-1] and ey[0] <= by <= ey[-1]:
            for colour, edge in (("white", 3.5), ("black", 1.6)):  # under the numbers
                ax.plot([bx], [by], marker="o", markersize=10, markerfacecolor="none", markeredgecolor=colour,
                        markeredgewidth=edge, linestyle="none", zorder=3)
    ax.set_xlim(ex[0], ex[-1])
    ax.set_ylim(ey[0], ey[-1])


def _legend_handles(result: SweepResult) -> list[Any]:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    thr = result.settings.thresholds
    ranges = [f"< {thr[0]:g}", *(f"{a:g}–{b:g}" for a, b in zip(thr, thr[1:])), f"≥ {thr[-1]:g}"]
    handles: list[Any] = [Patch(facecolor=SEVERITY_COLOURS[s], label=f"{s} (SSI {r})")
                          for s, r in zip(SEVERITIES, ranges)]
    if result.failed:
        handles.append(Patch(facecolor=_FAILED_COLOUR, label=f"× failed ({result.failed})"))
    handles.append(Line2D([], [], marker="o", markersize=10, markerfacecolor="none", markeredgecolor="black",
                          markeredgewidth=1.6, linestyle="none", label=f"base scenario ({result.spec.base.name})"))
    return handles


def _title(result: SweepResult) -> str:
    spec, base = result.spec, result.spec.base
    nat = result.table["natural_period_s"].to_numpy(dtype=float)
    nat = nat[np.isfinite(nat)]
    natural = (f"{result.natural_period_s:.2f} s" if nat.size == 0 or np.ptp(nat) < 0.005
               else f"{nat.min():.2f} to {nat.max():.2f} s")
    panels = f"one panel per {_axis_text(list(spec.axes)[2])[0]}\n" if len(spec.axes) > 2 else ""
    return (f"Stick-slip map: {spec.name} (base {base.name}, {base.duration:g} s from {_start_words(spec)}, "
            f"classified after {spec.skip_s:g} s)\n{panels}"
            f"numbers: stick-slip period of the bit [s]; first natural period of the string {natural}")


def map_figure(result: SweepResult) -> "Figure":
    """The stick-slip map.

    The severity class of every grid cell over the first two axes in the detector's
    colours, the stick-slip period [s] written in each oscillating cell, one panel per
    value of a third axis, the base scenario's operating point ringed, the start, the
    skip and the first natural period in the title. Set-point axes carry an rpm scale too;
    WOB is shown in kN.
    """
    from matplotlib.figure import Figure

    spec = result.spec
    names = list(spec.axes)
    code, period = _cells(result)
    nx, ny, npanel = code.shape
    cols = min(npanel, 3)
    rows = math.ceil(npanel / cols)
    cell = min(0.5, 9.0 / nx)  # [in]
    width = max(6.5, min(15.0, cols * (1.6 + nx * cell)))
    height = max(3.2, min(12.0, rows * (1.5 + (ny if len(names) > 1 else 1.5) * cell * 0.9))) + 1.2
    fig = Figure(figsize=(width, height), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
    font = float(np.clip(cell * 72.0 / 4.5, 5.0, 10.0))  # four characters ("16.4") to a cell
    to_rpm = (lambda v: v / _RPM, lambda v: v * _RPM)
    for p, ax in enumerate(axes.flat):
        if p >= npanel:
            ax.set_visible(False)
            continue
        _draw_panel(ax, result, code[:, :, p], period[:, :, p], font, _base_in_panel(spec, p))
        if npanel > 1:
            _, unit, factor = _axis_text(names[2])
            ax.set_title(f"{names[2]} = {spec.axes[names[2]][p] * factor:g}" + (f" {unit}" if unit else ""),
                         fontsize=10)
        if p + cols >= npanel:  # the lowest panel of its column
            ax.set_xlabel(_axis_label(names[0])[0])
            ax.tick_params(labelbottom=True)
        if len(names) == 1:
            ax.set_yticks([])
        elif p % cols == 0:
            ax.set_ylabel(_axis_label(names[1])[0])
        if names[0] == "setpoint" and p < cols:
            ax.secondary_xaxis("top", functions=to_rpm).set_xlabel("set-point [rpm]", fontsize=9)
        elif len(names) > 1 and names[1] == "setpoint" and (p % cols == cols - 1 or p == npanel - 1):
            ax.secondary_yaxis("right", functions=to_rpm).set_ylabel("set-point [rpm]", fontsize=9)
    handles = _legend_handles(result)
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles) if width >= 10 else 3, fontsize=9,
               frameon=False)
    fig.suptitle(_title(result), fontsize=11)
    return fig


def _base_in_panel(spec: SweepSpec, panel: int) -> bool:
    """Whether the base scenario's value of a third axis lies in that panel's cell."""
    names = list(spec.axes)
    if len(names) < 3:
        return True
    edges = _edges(spec.axes[names[2]])
    value = _base_value(spec, names[2])
    return value is not None and edges[panel] <= value < edges[panel + 1]


def _start_words(spec: SweepSpec) -> str:
    if spec.start == "steady":
        return "steady rotation"
    if spec.start == "rest" or np.array_equal(np.asarray(spec.base.state0), initial_state()):
        return "rest"
    return "the base's initial state"
