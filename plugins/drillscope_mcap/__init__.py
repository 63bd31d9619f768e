"""MCAP format plugin: drillscope's own layout (bulk path) and other recordings.

drillscope's layout (written by :meth:`McapFormat.write`, documented in docs/formats.md):
topic ``/drillscope/surface`` with the surface channels and ``/drillscope/truth`` with the
simulator's ground truth, one message per sample, schema encoding ``ros2msg`` (a flat list of
``float64`` fields named by role, SI units), message encoding ``cdr``; a metadata record
``drillscope`` with the units, source, reader and processing history. Foxglove plots it as it
is (``/drillscope/surface.surface_speed``). Fixed-size payloads make the bulk read a gather.

Other recordings (JSON with jsonschema, ROS 2 CDR such as ``sensor_msgs/msg/JointState`` or
``std_msgs/msg/Float64``, protobuf) are read through mcap's decoders with a channel map whose
columns are ``/topic.field.path[index]`` (see ``drillscope_mcap.generic``).
"""

from __future__ import annotations

from pathlib import Path

from drillscope.io import CHUNK_ROWS, ChannelMap, ChunkedLog, FormatError, Log, qc

from .generic import read_generic
from .layout import is_drillscope_layout, layout_chunks, read_layout, read_metadata, write_layout

__all__ = ["McapFormat"]

MAGIC = b"\x89MCAP0\r\n"


class McapFormat:
    """Read and write MCAP recordings."""

    name = "mcap"
    version = "0.1.0"
    suffixes = (".mcap",)

    def sniff(self, path: Path) -> bool:
        try:
            with open(path, "rb") as handle:
                return handle.read(8) == MAGIC
        except OSError:
            return False

    def read(self, path: Path, channel_map: ChannelMap | None = None, policy: str = "strict") -> Log:
        """Read a recording: the bulk path for drillscope's layout, else mcap's decoders."""
        path = Path(path)
        qc.check_policy(policy, str(path))
        if not path.is_file():
            raise FormatError(f"{path}: no such file; check the path.")
        if not self.sniff(path):
            raise FormatError(f"{path}: does not start with the MCAP magic bytes: it is empty or not an MCAP file; "
                              "check that the right file was given.")
        if not channel_map:
            meta = read_metadata(path)
            if is_drillscope_layout(meta):
                return read_layout(path, meta, policy, version=self.version)
        return read_generic(path, channel_map or {}, policy, version=self.version)

    def chunks(self, path: Path, channel_map: ChannelMap | None = None, policy: str = "strict",
               rows: int = CHUNK_ROWS) -> ChunkedLog | None:
        """drillscope's layout in pieces of about ``rows`` messages (drillscope.io.chunks);
        ``None`` for other recordings (and with a channel map), which :meth:`read` reads."""
        path = Path(path)
        qc.check_policy(policy, str(path))
        if channel_map or not self.sniff(path):
            return None
        meta = read_metadata(path)
        return layout_chunks(path, meta, policy, self.version, rows) if is_drillscope_layout(meta) else None

    def write(self, log: Log, path: Path) -> None:
        """Write ``log`` in drillscope's layout, atomically."""
        write_layout(log, Path(path))
