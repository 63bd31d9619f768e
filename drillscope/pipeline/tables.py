"""The estimates table: its columns and schema (pyarrow), its writers and its rewriting.

:func:`table` builds the table of :data:`drillscope.estimation.estimator.COLUMNS` (and
:data:`RIG_COLUMNS` for a log with rig states); :func:`table_writer` writes it whole or a
piece at a time, :func:`start_table` on a background thread beside detection, and
:func:`rescale_table` widens its standard deviations in place (the chunked path, which
writes the table before the model-fit check is known).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..detect.rigstate import STATES, RigStates
from ..errors import FormatError
from ..estimation.estimator import COLUMNS, STD_COLUMNS, Estimates
from ..io.log import Log
from .outputs import BackgroundFile

__all__ = ["TABLE_FORMATS", "RIG_COLUMNS", "table", "table_schema", "state_names", "table_formats", "table_writer",
           "rescale_table", "write_table", "start_table"]

TABLE_FORMATS = ("parquet", "csv")


#: Columns the estimates table gains when the log has rig states, and their units: the state
#: name (:data:`drillscope.detect.rigstate.STATES`) and the bit and hole depth.
RIG_COLUMNS = {"rig_state": "-", "bit_depth": "m", "hole_depth": "m"}


def table(columns: dict[str, Any], rig: bool = False):  # type: ignore[no-untyped-def]
    """The estimates table (:data:`drillscope.estimation.estimator.COLUMNS`, float64, units in the
    schema's metadata) as a pyarrow table; with ``rig``, then :data:`RIG_COLUMNS` too
    (``rig_state`` a string, the depths float64, NaN where unknown). A column may be given as
    a numpy array or as a pyarrow array (:func:`state_names`). float64 columns are wrapped
    without a copy and without pandas (``pa.table`` of numpy arrays imports pandas: 0.4 s)."""
    import pyarrow as pa

    schema = table_schema(rig)
    return pa.Table.from_arrays([_arrow(columns[field.name], field.type) for field in schema], schema=schema)


def table_schema(rig: bool = False):  # type: ignore[no-untyped-def]
    """The pyarrow schema of :func:`table` (the columns, their types and the units metadata)."""
    import pyarrow as pa

    units = {**COLUMNS, **(RIG_COLUMNS if rig else {})}
    return pa.schema([(name, pa.string() if name == "rig_state" else pa.float64()) for name in units],
                     metadata={"units": json.dumps(units, ensure_ascii=False)})


def _arrow(values: Any, kind: Any) -> Any:
    """``values`` as a pyarrow array of type ``kind``: a float64 numpy array wrapped as it is
    (NaN stays a value, as ``pa.array`` keeps it), anything else by ``pa.array``."""
    import pyarrow as pa

    if isinstance(values, (pa.Array, pa.ChunkedArray)):
        return values
    if kind == pa.float64() and isinstance(values, np.ndarray) and values.dtype == np.float64 and values.ndim == 1:
        data = np.ascontiguousarray(values)
        return pa.Array.from_buffers(pa.float64(), data.size, [None, pa.py_buffer(data)])
    return pa.array(values, type=kind)


def state_names(codes: np.ndarray):  # type: ignore[no-untyped-def]
    """The rig-state name (:data:`drillscope.detect.rigstate.STATES`) of each code, as a pyarrow
    string array built from buffers (as :meth:`RigStates.names` through ``pa.array``, without
    pandas)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    encoded = [name.encode() for name in STATES]
    offsets = np.concatenate(([0], np.cumsum([len(b) for b in encoded]))).astype(np.int32)
    names = pa.Array.from_buffers(pa.string(), len(encoded), [None, pa.py_buffer(offsets),
                                                              pa.py_buffer(b"".join(encoded))])
    index = np.ascontiguousarray(codes, dtype=np.int64)
    return pc.take(names, pa.Array.from_buffers(pa.int64(), index.size, [None, pa.py_buffer(index)]))


def table_formats() -> tuple[str, ...]:
    """:data:`TABLE_FORMATS` and the installed format plugins that write a table
    (a ``write_table(path, schema)`` returning a writer with ``write_table`` and ``close``)."""
    from ..io.formats import capabilities, plugins

    return TABLE_FORMATS + tuple(name for name, plugin in plugins().items()
                                 if name not in TABLE_FORMATS and "write_table" in capabilities(plugin))


def table_writer(path: Path, fmt: str, rig: bool = False):  # type: ignore[no-untyped-def]
    """A writer of the estimates table at ``path``, one :func:`table` or piece of it at a
    time (``write_table``, then ``close``); a format of :func:`table_formats` beyond
    parquet and csv is its plugin's writer."""
    schema = table_schema(rig)
    if fmt not in TABLE_FORMATS:
        from ..io.formats import plugins

        return plugins()[fmt].write_table(path, schema)
    if fmt == "parquet":
        import pyarrow.parquet as pq

        # lz4 without dictionary pages: float channels do not repeat, and this is the fastest
        # writer that still compresses (24 h at 100 Hz: 1.0 s and 431 MB, against 2.0 s for zstd);
        # the rig-state names repeat and take a dictionary
        return pq.ParquetWriter(path, schema, compression="lz4", use_dictionary=["rig_state"] if rig else False)
    import pyarrow.csv as pacsv

    return pacsv.CSVWriter(path, schema)


def rescale_table(path: Path, fmt: str, factor: float) -> bool:
    """Multiply the standard deviations (drillscope.estimation.estimator.STD_COLUMNS) of the
    estimates table at ``path`` by ``factor`` [-] in place, a row group (or a block of text)
    at a time through a file beside it: a table written in chunks before the model-fit
    check was known (drillscope.pipeline.longlog). False, and the table left as it is, for
    a plugin's format, which drillscope cannot read back."""
    import os

    import pyarrow as pa

    if fmt not in TABLE_FORMATS:
        return False
    if fmt == "parquet":
        import pyarrow.parquet as pq

        source = pq.ParquetFile(path)
        names = source.schema_arrow.names
        pieces = (source.read_row_group(i) for i in range(source.num_row_groups))
    else:
        import pyarrow.csv as pacsv

        with path.open("rb") as f:
            names = f.readline().decode("utf-8").strip().replace('"', "").split(",")
        types = {name: pa.string() if name == "rig_state" else pa.float64() for name in names}
        pieces = pacsv.open_csv(path, convert_options=pacsv.ConvertOptions(column_types=types))
    rig = "rig_state" in names
    scratch = path.with_name(path.name + ".scaling")
    writer = table_writer(scratch, fmt, rig)
    try:
        for piece in pieces:
            columns = {name: piece.column(name).to_numpy(zero_copy_only=False) for name in names}
            columns.update({name: columns[name] * factor for name in STD_COLUMNS})
            writer.write_table(table(columns, rig))
    finally:
        writer.close()
    os.replace(scratch, path)
    return True


def write_table(log: Log, estimates: Estimates, rig: RigStates | None, path: Path, fmt: str) -> None:
    """The estimates table of ``log`` (:func:`table`, with the rig-state columns where ``rig``
    is available) into the file ``path`` in the format ``fmt``."""
    rig = rig if rig is not None and rig.available else None
    columns = dict(estimates.columns)
    if rig is not None:
        nan = np.full(len(log), np.nan)
        depths = rig.depths
        columns.update(rig_state=state_names(rig.codes), bit_depth=depths.bit_depth if depths is not None else nan,
                       hole_depth=depths.hole_depth if depths is not None else nan)
    writer = table_writer(path, fmt, rig is not None)
    try:
        writer.write_table(table(columns, rig is not None))
    finally:
        writer.close()


def start_table(out: Path, fmt: str, log: Log, estimates: Estimates, rig: RigStates | None) -> BackgroundFile:
    """Start writing ``estimates.<fmt>`` of the result folder ``out`` on a background thread
    (:class:`drillscope.pipeline.outputs.BackgroundFile`, :func:`write_table`); give it to
    :func:`write_outputs` as ``table``. Check the folder first (:func:`check_output_folder`).

    The thread only reads the estimates' columns (no stage changes them after the
    estimator), and pyarrow's writer releases the GIL, so it runs beside detection."""
    if fmt not in table_formats():
        raise FormatError(f"--format {fmt!r} is unknown; use one of {', '.join(table_formats())}.")
    return BackgroundFile(out, f"estimates.{fmt}", lambda path: write_table(log, estimates, rig, path, fmt))

