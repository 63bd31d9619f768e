"""Simulator sweeps, the run: every grid point simulated and classified like a detector window
(one pool task per point), tabulated, and written atomically as ``sweep.csv``,
``sweep.json`` and the map ``map.png`` (docs/sweep.md; the specification is
drillscope.sim.sweep, the map drillscope.pipeline.sweepmap)."""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from .. import __version__
from ..detect.metrics import classify_bit_speed
from ..detect.windows import SEVERITIES, DetectorSettings
from ..sim.sweep import SweepSpec, axis_unit, point_scenario
from ..string.modes import natural_period
from .outputs import atomic_folder, check_folder
from .pool import Outcome, default_jobs, run
from .sweepmap import map_figure

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["SweepResult", "run_sweep", "write_sweep", "check_sweep_folder", "SWEEP_FILES", "RESULT_UNITS"]

#: Files :func:`write_sweep` writes.
SWEEP_FILES = ("sweep.csv", "sweep.json", "map.png")
SCHEMA = "drillscope.sim.sweep/1"
#: Per-point results: column -> unit.
RESULT_UNITS = {
    "status": "", "severity": "", "ssi": "-", "period_s": "s", "stick_fraction": "-",
    "bit_speed_min": "rad/s", "bit_speed_mean": "rad/s", "bit_speed_max": "rad/s",
    "max_surface_ratio": "-", "wall_contact_fraction": "-", "natural_period_s": "s", "steps": "", "error": "",
}


def _run_point(task: tuple[SweepSpec, int, DetectorSettings]) -> dict[str, Any]:
    """Simulate and classify one grid point (a pool task; module level so that it pickles)."""
    from ..sim.simulate import simulate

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
        """The ``sweep.json`` document (schema ``drillscope.sim.sweep/1``, SI units)."""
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
            "stick_share": self.settings.stick_share,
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
        Called with each point's :class:`drillscope.pipeline.pool.Outcome` as it completes
        (``outcome.index`` is the grid point, ``outcome.ok`` whether it simulated).

    Returns
    -------
    SweepResult
        Every point, failed ones included.
    """
    settings = settings or DetectorSettings()
    tasks = [(spec, i, settings) for i in range(spec.size)]
    t0 = time.perf_counter()
    outcomes = run(_run_point, tasks, jobs=jobs, scheduler=scheduler, preload=("drillscope.pipeline.sweeprun",),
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
    (:func:`drillscope.pipeline.outputs.check_folder`)."""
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
