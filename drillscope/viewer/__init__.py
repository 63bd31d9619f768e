"""Stream an analysis or a simulation to rerun (rerun-sdk 0.46).

:func:`open_stream` picks a sink and returns a recording and one sentence saying where it
goes; :func:`log_analysis` and :func:`log_simulation` send whole columns to it; and
:func:`close_stream` flushes and closes it, so that a saved file is complete when it
returns. With ``mode="none"`` the recording is ``None`` and the other calls do nothing.
docs/rerun.md has the same in short.

Modules
-------
``sinks``
    Where a recording goes (:data:`SINKS`: ``save``, ``spawn``, ``connect``, ``serve``,
    ``none``, ``auto``): choosing, checking, opening, serving and closing it.
``paths``
    The timeline and the entity paths of a recording.
``entities``
    :func:`log_analysis`, :func:`log_simulation`: what is sent to each entity, and how
    (chunked columns, breaks at gaps).
``blueprint``
    The default layout of the viewer.

Imports: :mod:`drillscope.report` (its palette), :mod:`drillscope.detect` and the stages below
it; never the pipeline.
"""

from __future__ import annotations

from .blueprint import plot_range
from .entities import (  # noqa: F401
                       CHUNK_ROWS,
                       LABEL_COLORS,
                       Column,
                       log_analysis,
                       log_estimates,
                       log_results,
                       log_simulation,
                       series_rows,
                       wall_circle,
)
from .paths import (  # noqa: F401
                       ANGLE_SURFACE,
                       COLLAR_CENTRE,
                       COLLAR_PATH,
                       COLLAR_WALL,
                       EVENTS,
                       GAPS,
                       SEVERITY_CLASS,
                       SEVERITY_SSI,
                       SEVERITY_THRESHOLDS,
                       SPEED_BIT,
                       SPEED_DOWNHOLE,
                       SPEED_SURFACE,
                       TIMELINE,
                       TORQUE_FRICTION,
                       TORQUE_SURFACE,
                       TRUTH_GROUPS,
                       truth_path,
)
from .sinks import (  # noqa: F401
                       DEFAULT_PORT,
                       DEFAULT_URL,
                       SERVE_MEMORY,
                       SINKS,
                       choose_sink,
                       close_stream,
                       has_display,
                       keep_serving,
                       open_stream,
                       parse_url,
                       preflight,
                       serve_port,
                       viewer_executable,
)

__all__ = ["SINKS", "TIMELINE", "CHUNK_ROWS", "SERVE_MEMORY", "DEFAULT_URL", "open_stream", "preflight", "log_analysis",
           "log_estimates", "log_results",
           "log_simulation", "close_stream", "keep_serving", "has_display", "viewer_executable", "parse_url",
           "choose_sink",
           "series_rows", "plot_range", "truth_path", "wall_circle"]
