"""The estimates table written beside detection: ``python bench/table.py [--hours H] [--repeat N]``.

Reads a vendor CSV of ``--hours`` at 100 Hz (bench/_daylog.py) once, then times, in this
process and alternating, the analysis followed by :func:`drillscope.pipeline.analysis.write_outputs`
two ways: the baseline writes the estimates table after detection (as before issue 19), the
other starts it on a background thread once the estimates are known
(:func:`drillscope.pipeline.analysis.start_table`) and detection runs beside it. No report,
no recording. Each figure is the median wall time of ``--repeat`` runs; the outputs of the
two are checked to be the same bytes. The last line is one JSON object with ``bench``,
``baseline`` and ``ratio`` (background over baseline wall time).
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

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _daylog import day_surface, write_vendor_csv  # noqa: E402


def main() -> dict[str, object]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=2.0, help="hours of the 100 Hz log")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each way (median)")
    args = parser.parse_args()
    from drillscope.io.formats import reader_for
    from drillscope.pipeline.analysis import analyze
    from drillscope.pipeline.folder import check_output_folder, write_outputs
    from drillscope.pipeline.tables import start_table

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="drillscope-table-") as tmp:
        work = Path(tmp)
        csv = work / "log.csv"
        write_vendor_csv(csv, *day_surface(args.hours, 100.0))
        log = reader_for(csv).read(csv)

        def after(out: Path) -> None:
            write_outputs(analyze(log), out)

        def beside(out: Path) -> None:
            check_output_folder(out, False)
            started = []
            analysis = analyze(log, on_estimates=lambda lg, est, rig: started.append(start_table(out, "parquet", lg,
                                                                                                 est, rig)))
            write_outputs(analysis, out, table=started[0])

        after(work / "warm")  # kernels loaded, first-touch costs paid
        times: dict[str, list[float]] = {"after": [], "beside": []}
        for i in range(args.repeat):
            for name, run in (("after", after), ("beside", beside)):
                start = time.perf_counter()
                run(work / f"{name}{i}")
                times[name].append(time.perf_counter() - start)
        same = ((work / "after0" / "estimates.parquet").read_bytes()
                == (work / "beside0" / "estimates.parquet").read_bytes())
        size = (work / "after0" / "estimates.parquet").stat().st_size
    load_after = os.getloadavg()
    med = {name: statistics.median(v) for name, v in times.items()}
    print(f"{len(log)} samples ({args.hours:g} h at 100 Hz), table {size / 1e6:.1f} MB, same bytes: {same}")
    print(f"analyze, then write the table (baseline) {med['after']:6.2f} s wall")
    print(f"the table written beside detection      {med['beside']:6.2f} s wall")
    print(f"load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after, on {os.cpu_count()} cores")
    out = {"bench": "table", "baseline": "the estimates table written after detection, same process and log",
           "ratio": round(med["beside"] / med["after"], 3), "after_s": round(med["after"], 3),
           "beside_s": round(med["beside"], 3), "samples": len(log), "table_mb": round(size / 1e6, 1),
           "same_bytes": same, "load_1min": [round(load_before[0], 2), round(load_after[0], 2)],
           "cores": os.cpu_count()}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
