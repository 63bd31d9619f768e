"""DLIS format plugin (RP66 v1, through dlisio).

A DLIS file holds one or more logical files, each with frames: a frame is a table of
channels sampled at its index (its first channel), which is time (``index_type`` TIME, or
a time unit) or depth (BOREHOLE-DEPTH, VERTICAL-DEPTH, or a length unit). drillscope reads
one frame into a log:

- a file with one frame: that frame;
- several frames: the one time-indexed frame, if exactly one is;
- otherwise the frame is picked by name through the channel map's ``time`` entry, which
  names the frame or its index channel (``--map time=60B`` or ``--map time=TIME``);
  the error lists the frames to choose from.

Channel units come from the channel objects; channels with more than one value per
sample (arrays, images) are left out and counted. The origin's well name, company and
producer go into the log's metadata. The frame's index is relative (DLIS stores no
absolute start in it), so ``start_time`` stays unknown.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from drillscope.io import (
    ChannelMap,
    ColumnSpec,
    FormatError,
    Log,
    build_log,
    normalise_name,
    qc,
    resolve_channels,
    si_factor,
)

__all__ = ["DlisFormat", "read_dlis", "REQUIRED"]

#: Roles a time log must have (as the CSV reader requires them).
REQUIRED = ("surface_speed", "surface_torque")
#: The storage unit label every DLIS file starts with holds this at byte 9 (RP66 v1 §2.3.2).
_SUL_VERSION = b"V1.00RECORD"
_DEPTH_TYPES = ("BOREHOLE-DEPTH", "VERTICAL-DEPTH")
logging.getLogger("dlisio").addHandler(logging.NullHandler())  # library code prints nothing


def _sniff(path: Path) -> bool:
    try:
        with open(path, "rb") as handle:
            head = handle.read(80)
    except OSError:
        return False
    return len(head) == 80 and _SUL_VERSION in head[4:24]


def _kind(frame: Any, where: str) -> tuple[str, float]:
    """``time`` or ``depth`` for a frame, and the factor of its index to s or m."""
    index = frame.channels[0]
    unit = (index.units or "").strip()
    declared = (frame.index_type or "").upper()
    kinds = [("depth", "m")] if declared in _DEPTH_TYPES else [("time", "s")] if declared == "TIME" else [
        ("time", "s"), ("depth", "m")]  # no or another type: by the index unit
    for kind, si in kinds:
        try:
            return kind, si_factor(unit or si, si, f"{where}: frame {frame.name!r}, index {index.name!r}")
        except FormatError:
            continue
    raise FormatError(f"{where}: frame {frame.name!r} has index {index.name!r} in {unit!r}, neither a time nor a "
                      "depth; pick another frame with --map time=FRAME.")


def _is_time(frame: Any, where: str) -> bool:
    try:
        return bool(frame.channels) and _kind(frame, where)[0] == "time"
    except FormatError:
        return False


def _pick(frames: list[Any], spec: ColumnSpec | None, where: str) -> Any:
    """The frame to read (module notes)."""
    listing = "; ".join(f"{f.name} (index {f.channels[0].name if f.channels else '-'}, {f.index_type or 'no type'}, "
                        f"{len(f.channels)} channels)" for f in frames)
    if spec is not None:
        want = normalise_name(str(spec.column))
        chosen = [f for f in frames if normalise_name(f.name) == want]
        chosen = chosen or [f for f in frames if f.channels and normalise_name(f.channels[0].name) == want]
        if len(chosen) != 1:
            raise FormatError(f"{where}: --map time={spec.column} names {'no' if not chosen else 'more than one'} "
                              f"frame or index channel; the frames are {listing}.")
        return chosen[0]
    if len(frames) == 1:
        return frames[0]
    timed = [f for f in frames if _is_time(f, where)]
    if len(timed) == 1:
        return timed[0]
    raise FormatError(f"{where}: holds {len(frames)} frames ({listing}); pick one with --map time=FRAME.")


def read_dlis(path: str | Path, channel_map: ChannelMap | None = None, policy: str = "strict",
              required: Sequence[str] = REQUIRED, reader: str = "dlis", version: str = "") -> Log:
    """Read one frame of a DLIS file into a :class:`~drillscope.io.log.Log`.

    Parameters
    ----------
    path : path-like
        The file.
    channel_map : dict of role to ColumnSpec, optional
        ``time`` names the frame (or its index channel); the other roles name channels
        (by name or 1-based position in the frame) with units.
    policy : str
        ``strict`` (default) or ``lenient``.
    required : sequence of str
        Roles a time log must have.

    Raises
    ------
    FormatError
        One sentence naming the file, the frame or channel, and the fix.
    """
    from dlisio import dlis

    path = Path(path)
    where = str(path)
    qc.check_policy(policy, where)
    if not path.is_file():
        raise FormatError(f"{path}: no such file; check the path.")
    if not _sniff(path):
        raise FormatError(f"{path}: does not start with a DLIS storage unit label; give a DLIS (RP66 v1) file.")
    channel_map = dict(channel_map or {})
    frame_spec = channel_map.pop("time", None)
    try:
        with dlis.load(str(path)) as files:
            frames = [f for lf in files for f in lf.frames]
            if not frames:
                raise FormatError(f"{path}: the file holds no frames (no channel data); export the log's frames.")
            frame = _pick(frames, frame_spec, where)
            origin = next((o for lf in files for o in lf.origins), None)
            curves = frame.curves()
            channels = list(frame.channels)
            units = [(c.units or "").strip() or None for c in channels]
            dims = [tuple(c.dimension or [1]) for c in channels]
    except FormatError:
        raise
    except Exception as exc:  # dlisio raises RuntimeError, IOError, ValueError ... for a broken file
        detail = (str(exc).strip().splitlines() or [type(exc).__name__])[0].rstrip(".")
        raise FormatError(f"{path}: dlisio cannot read it ({detail}); the file may be cut short or not DLIS: "
                          "export it again.") from None
    if curves.size == 0:
        raise FormatError(f"{path}: frame {frame.name!r} holds no samples; export it again with its data.")
    where_frame = f"{where} (frame {frame.name})"
    kind, factor = _kind(frame, where)
    names = [c.name for c in channels]
    index = np.asarray(curves[names[0]], np.float64) * factor
    arrays = [j for j, d in enumerate(dims) if int(np.prod(d)) != 1]
    warnings = [f"frame {frame.name}: {len(arrays)} array channels left out ({', '.join(names[j] for j in arrays)})"] \
        if arrays else []
    specs, table = resolve_channels(where_frame, names, units, channel_map, required if kind == "time" else (),
                                    exclude=[0, *arrays])
    meta = {"frame": frame.name, "frames": str(len(frames))}
    if table:
        meta["mnemonic_table"] = table
    if origin is not None:
        meta.update({k: str(v) for k, v in (("well", origin.well_name), ("company", origin.company),
                                            ("service_company", origin.producer_name)) if v})
    history = (f"DLIS frame {frame.name!r} of {len(frames)}, indexed by {kind} ({names[0]})"
               + (f", channels named by the {table} table" if table else ""))
    return build_log(where, index, specs, names, lambda j: np.asarray(curves[names[j]], np.float64), policy,
                     depth=kind == "depth", row="frame", reader=reader, version=version, metadata=meta,
                     history=history, warnings=warnings)


class DlisFormat:
    """Read DLIS files (one frame into a log)."""

    name = "dlis"
    version = "0.1.0"
    suffixes = (".dlis",)

    def sniff(self, path: Path) -> bool:
        """True for a file that opens with an RP66 v1 storage unit label."""
        return _sniff(Path(path))

    def read(self, path: Path, channel_map: ChannelMap | None = None, policy: str = "strict") -> Log:
        """Read one frame of a DLIS file (module notes: which frame)."""
        return read_dlis(path, channel_map, policy, reader=self.name, version=self.version)
