"""The public entry points: read a log, analyze it (``drillscope.read_log``, ``drillscope.analyze``).

>>> import drillscope
>>> log = drillscope.read_log("sample_logs/stick_slip.mcap")          # doctest: +SKIP
>>> result = drillscope.analyze(log, drillscope.Settings(model="chain"))  # doctest: +SKIP
>>> drillscope.summary(result)["overall"]["severity"]                  # doctest: +SKIP
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

from ..io.log import Log
from .analysis import Analysis
from .analysis import analyze as analyze_log
from .run import ReadOptions
from .run import read_log as _read
from .settings import Settings

__all__ = ["read_log", "analyze"]


def read_log(path: str | os.PathLike[str], *, channel_map: Mapping[str, Any] | None = None, policy: str = "strict",
             reader: str | None = None) -> Log:
    """Read a rig log into the canonical log (SI units) through the installed reader plugins.

    Parameters
    ----------
    path : path-like
        The log file (CSV, MCAP, WITSML, LAS, DLIS, or a format a plugin reads).
    channel_map : mapping, optional
        Roles to columns, each as ``--map`` takes it after the ``=`` (``{"surface_torque":
        "9:ft.lbf", "time": "Time"}``: a header name or a 1-based number, then the unit) or
        a :class:`drillscope.io.ColumnSpec`; by default the readers map columns by their names.
    policy : {"strict", "lenient"}
        ``lenient`` drops backward time steps and reads bad cells as missing (each one
        counted in the log's warnings); ``strict`` refuses them.
    reader : str, optional
        The reader plugin's name (default: by suffix, then by sniffing the file).

    Returns
    -------
    Log
        Time [s] from the first sample, channels in SI units, the reader's warnings and history.

    Raises
    ------
    drillscope.DrillscopeError
        A file that cannot be read, in one sentence naming the file, the place and the fix.
    """
    from ..io.mnemonics import ColumnSpec, parse_map_option

    specs: dict[str, Any] = {}
    for role, value in (channel_map or {}).items():
        specs.update({role: value} if isinstance(value, ColumnSpec) else parse_map_option([f"{role}={value}"]))
    return _read(Path(path), ReadOptions(specs or None, policy, reader))


def analyze(source: str | os.PathLike[str] | Log, settings: Settings | None = None, *,
            channel_map: Mapping[str, Any] | None = None, policy: str = "strict", reader: str | None = None,
            **options: Any) -> Analysis:
    """Analyze one log whole: estimate bit speed and friction torque, classify stick-slip,
    tell the rig states.

    Parameters
    ----------
    source : path-like or Log
        A log file (read with :func:`read_log` and ``channel_map``, ``policy``, ``reader``),
        or a log already read.
    settings : Settings, optional
        How to analyse (:class:`drillscope.pipeline.settings.Settings`; default: the paper's
        string, noise levels measured on the log). ``options`` are its fields as keywords
        (``string=``, ``model=``, ``detector=``, ``states=``, ...), checked as
        ``drillscope analyze`` checks its options, with the same sentence.

    Returns
    -------
    Analysis
        The log, its estimates [SI] and detection; ``drillscope.summary(result)`` gives the
        ``drillscope.summary/2`` document.
    """
    log = source if isinstance(source, Log) else read_log(source, channel_map=channel_map, policy=policy,
                                                          reader=reader)
    return analyze_log(log, settings=settings, **options)
