"""The estimates table in float64 or float32: ``python bench/precision.py [--hours H] [--repeat N]``.

Issue 19 asks for a documented choice on float32 estimates and on the table's columns that
copy the input. This bench measures what the choice is between, on the estimates of a
``--hours`` log at 100 Hz (bench/_daylog.py, analysed once): the parquet table as drillscope
writes it (float64, lz4; :func:`drillscope.pipeline.tables.table_writer`) against the same
table with every column but ``time_s`` cast to float32, each written ``--repeat`` times
(median wall time) to a temporary folder; and the three columns that copy the input
(``time_s``, ``surface_speed``, ``surface_torque``) as a share of the file. The precision
argument: float32's rounding error of each estimate against that estimate's own smallest
standard deviation in the log. The last line is one JSON object with ``bench``, ``baseline``
and ``ratio`` (the float32 table's write time over the float64 one's).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _daylog import day_surface, write_vendor_csv  # noqa: E402

#: Each estimate and the standard deviation its float32 rounding is measured against.
PAIRS = {"bit_speed": "bit_speed_std", "bit_speed_filtered": "bit_speed_std",
         "friction_torque": "friction_torque_std", "twist": "twist_std"}
INPUT_COPIES = ("time_s", "surface_speed", "surface_torque")


def main() -> dict[str, object]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=2.0, help="hours of the 100 Hz log")
    parser.add_argument("--repeat", type=int, default=3, help="writes of each table (median)")
    args = parser.parse_args()
    import pyarrow as pa
    import pyarrow.parquet as pq

    from drillscope.estimation.estimator import COLUMNS
    from drillscope.io.formats import reader_for
    from drillscope.pipeline.analysis import analyze
    from drillscope.pipeline.tables import table, table_writer

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="drillscope-precision-") as tmp:
        work = Path(tmp)
        csv = work / "log.csv"
        write_vendor_csv(csv, *day_surface(args.hours, 100.0))
        est = analyze(reader_for(csv).read(csv)).estimates
        columns = {name: np.asarray(est[name], dtype=float) for name in COLUMNS}
        wide = table(columns)
        narrow_schema = pa.schema([(f.name, f.type if f.name == "time_s" else pa.float32()) for f in wide.schema],
                                  metadata=wide.schema.metadata)
        narrow = wide.cast(narrow_schema)

        def write(tab: pa.Table, path: Path) -> float:
            start = time.perf_counter()
            writer = pq.ParquetWriter(path, tab.schema, compression="lz4", use_dictionary=False)
            writer.write_table(tab)
            writer.close()
            return time.perf_counter() - start

        with table_writer(work / "warm.parquet", "parquet") as writer:  # drillscope's own writer, once
            writer.write_table(wide)
        times: dict[str, list[float]] = {"float64": [], "float32": []}
        for i in range(args.repeat):
            times["float64"].append(write(wide, work / f"wide{i}.parquet"))
            times["float32"].append(write(narrow, work / f"narrow{i}.parquet"))
        same = (work / "wide0.parquet").read_bytes() == (work / "warm.parquet").read_bytes()
        sizes = {"float64": (work / "wide0.parquet").stat().st_size,
                 "float32": (work / "narrow0.parquet").stat().st_size}
        meta = pq.ParquetFile(work / "wide0.parquet").metadata.row_group(0)
        by_column = {meta.column(k).path_in_schema: meta.column(k).total_compressed_size
                     for k in range(meta.num_columns)}
    copies = sum(by_column[name] for name in INPUT_COPIES) / sum(by_column.values())
    rounding = {}
    for name, std in PAIRS.items():
        x = columns[name]
        ok = np.isfinite(x) & np.isfinite(columns[std])
        error = float(np.max(np.abs(x[ok].astype(np.float32).astype(float) - x[ok])))
        rounding[name] = {"float32_error": error, "smallest_std": float(np.min(columns[std][ok])),
                          "error_over_std": error / float(np.min(columns[std][ok]))}
    load_after = os.getloadavg()
    med = {name: statistics.median(v) for name, v in times.items()}
    print(f"{len(columns['time_s'])} samples ({args.hours:g} h at 100 Hz); drillscope's writer gives the float64 "
          f"file byte for byte: {same}")
    for name in ("float64", "float32"):
        print(f"{name} table {med[name]:6.3f} s, {sizes[name] / 1e6:7.1f} MB")
    print(f"columns copying the input ({', '.join(INPUT_COPIES)}): {100 * copies:.1f} % of the float64 file")
    for name, r in rounding.items():
        print(f"{name:20s} float32 error {r['float32_error']:.3g}, smallest std {r['smallest_std']:.3g} "
              f"({r['error_over_std']:.2g} of it)")
    print(f"load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after, on {os.cpu_count()} cores")
    out = {"bench": "precision", "baseline": "the float64 estimates table (drillscope's), same estimates and writer",
           "ratio": round(med["float32"] / med["float64"], 3), "float64_s": round(med["float64"], 3),
           "float32_s": round(med["float32"], 3), "float64_mb": round(sizes["float64"] / 1e6, 1),
           "float32_mb": round(sizes["float32"] / 1e6, 1), "input_copies_share": round(copies, 3),
           "worst_error_over_std": max(r["error_over_std"] for r in rounding.values()), "same_bytes": same,
           "load_1min": [round(load_before[0], 2), round(load_after[0], 2)], "cores": os.cpu_count()}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
