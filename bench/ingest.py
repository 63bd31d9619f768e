"""Benchmark: reading a 24 h, 100 Hz log (8.64 million rows or messages per channel).

The log is the pi preset run for 24 h at 100 Hz (bench/_daylog.py). CSV: a vendor-style export
(``TIME (s),TD_RPM (rpm),TQ (kft.lbf),HKLD (klbf)``), read by drillscope's reader (units,
quality control included) against plain ``pandas.read_csv`` with the pyarrow engine (and the
C engine, for information). MCAP: drillscope's layout (surface topic), read by the bulk path
against the mcap library's ``iter_decoded_messages`` with the ROS 2 decoder, timed on the
first 300 000 messages and scaled per message (the whole file would take minutes). Each
reader runs in its own process (imports done, and drillscope's compiled kernels loaded by
reading two sample logs, before the clock starts) and reports its own peak resident memory
(VmHWM). The CSV readers run ``CSV_REPEATS`` times each, taking turns, and each one's best
time counts (the machine is shared: a single run can be slowed by someone else's work).

Field formats (``python bench/ingest.py --field [ROWS]``, also run by the plain command):
a WITSML 1.4.1.1 time log and a LAS 2.0 time log of ``ROWS`` rows (default 200 000, 2 s
steps: 4.6 days of a 0.5 Hz rig log) and the 21 curves of a Volve-like surface log (ISO
time index, SURF_RPM, TORQUE_AVG, HKLD_AVG ... and 13 curves no role uses), made from the
same seeded values. WITSML: drillscope's reader against the standard library's
``xml.etree.ElementTree.iterparse`` taking every ``<data>`` row's text apart into cells
(clearing each element; no conversion to numbers: the floor of any reader on that
parser). LAS: drillscope's reader (on lasio, with units and quality control) against
``lasio.read`` alone. Each reader runs in its own process as above, best of
``CSV_REPEATS``.

Run: ``python bench/ingest.py [HOURS]``. The last line is one JSON object.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _daylog import make_day_logs

FIELD = sys.argv[1:2] == ["--field"]
FIELD_ROWS = int(sys.argv[2]) if FIELD and len(sys.argv) > 2 else 200_000
HOURS = float(sys.argv[1]) if len(sys.argv) > 1 and not FIELD else 24.0
RATE = 100.0
BASELINE_MESSAGES = 300_000
CSV_REPEATS = 3

_CHILD = r"""
import json, sys, time
import pandas as pd
from drillscope.io.formats import plugins, reader_for
from drillscope.io.units import si_factor
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
plugins(); si_factor("rpm", "rad/s", "warm-up")  # imports and registries outside the timing
kind, path = sys.argv[1], sys.argv[2]
if kind == "drillscope":  # load the compiled kernels from numba's cache outside the timing
    from pathlib import Path
    warm = Path(sys.argv[3])  # the sample logs' folder, or a small file of the format timed
    for sample in [warm] if warm.is_file() else [warm / "recorder_1hz.csv", warm / "stick_slip.mcap"]:
        reader_for(sample).read(sample)
t0 = time.perf_counter()
if kind == "drillscope":
    n = len(reader_for(path).read(path))
elif kind == "pandas-pyarrow":
    n = len(pd.read_csv(path, engine="pyarrow"))
elif kind == "pandas-c":
    n = len(pd.read_csv(path, engine="c"))
elif kind == "etree-iterparse":
    import xml.etree.ElementTree as ET
    n = 0
    for _, elem in ET.iterparse(path):
        if elem.tag.endswith("}data"):
            elem.text.split(",")
            n += 1
        elem.clear()
elif kind == "lasio":
    import lasio
    n = len(lasio.read(path).index)
elif kind == "mcap-decoded":
    limit = int(sys.argv[3]); n = 0
    with open(path, "rb") as f:
        for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            n += 1
            if n >= limit:
                break
seconds = time.perf_counter() - t0
peak = [int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM")][0] / 1024
print(json.dumps({"n": n, "seconds": seconds, "peak_mb": peak}))
"""


def _run(*args: str) -> dict[str, float]:
    out = subprocess.run([sys.executable, "-c", _CHILD, *args], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _best_csv_runs(csv: Path, samples: str) -> dict[str, dict[str, float]]:
    """Each CSV reader's fastest of :data:`CSV_REPEATS` runs, the readers taking turns."""
    return _best_runs({"drillscope": (str(csv), samples), "pandas-pyarrow": (str(csv),), "pandas-c": (str(csv),)})


def _best_runs(kinds: dict[str, tuple[str, ...]]) -> dict[str, dict[str, float]]:
    """Each reader's fastest of :data:`CSV_REPEATS` runs (``kind -> arguments``), the
    readers taking turns."""
    runs: dict[str, list[dict[str, float]]] = {kind: [] for kind in kinds}
    for _ in range(CSV_REPEATS):
        for kind, args in kinds.items():
            runs[kind].append(_run(kind, *args))
    for kind, results in runs.items():
        print(f"{kind}: " + ", ".join(f"{r['seconds']:.2f}" for r in results) + " s")
    return {kind: min(results, key=lambda r: r["seconds"]) for kind, results in runs.items()}


#: The Volve-like curves of the field-format logs: mnemonic, unit, scale of the values.
_FIELD_CURVES = [("SURF_RPM", "c/s", 2.0), ("TORQUE_AVG", "N.m", 2e4), ("TORQUE_MIN", "N.m", 2e4),
                 ("TORQUE_MAX", "N.m", 2e4), ("HKLD_AVG", "N", 1e6), ("WOB_AVG", "N", 1e5), ("BITDEP", "m", 3e3),
                 ("Depth", "m", 3e3), ("BLOCKCOMP", "m", 30.0), ("ROP_AVG", "m/s", 0.01), ("FLOWIN", "m3/s", 0.05),
                 ("FLOWOUT", "m3/s", 0.05), ("PUMP", "Pa", 2e7), ("RigActivityCode", "unitless", 0.0)] + [
                 (f"AUX{k}", "unitless", 1.0) for k in range(7)]


def write_field_logs(folder: Path, rows: int) -> tuple[Path, Path]:
    """The WITSML and LAS logs of the field-format rows (module notes), from one seeded
    table of values (6 significant digits, as rig logs write them)."""
    import numpy as np
    import pandas as pd

    from drillscope.io.formats import writer_for
    from drillscope.io.log import Channel, Log

    rng = np.random.default_rng(18)
    stamps = pd.date_range("2016-10-07T05:23:24Z", periods=rows, freq="2s").strftime("%Y-%m-%dT%H:%M:%S.000Z")
    values = {m: np.round(scale * rng.random(rows), 4) if scale else np.full(rows, 114.0)
              for m, _, scale in _FIELD_CURVES}
    frame = pd.DataFrame({"Time": stamps, **values})
    lines = frame.to_csv(index=False, header=False, float_format="%.6g").splitlines()
    names = ",".join(frame.columns)
    units = ",".join(["unitless"] + [u for _, u, _ in _FIELD_CURVES])
    witsml = folder / "field.xml"
    with open(witsml, "w", encoding="utf-8") as out:
        out.write("<?xml version='1.0' encoding='UTF-8'?><logs xmlns='http://www.witsml.org/schemas/1series' "
                  "version='1.4.1.1'><log uidWell='w' uidWellbore='b' uid='l'><nameWell>Bench</nameWell>"
                  "<nameWellbore>Bench</nameWellbore><name>GenTime</name><serviceCompany>Baker Hughes"
                  "</serviceCompany><indexType>date time</indexType><indexCurve>Time</indexCurve>"
                  f"<nullValue>-999.25</nullValue><logData><mnemonicList>{names}</mnemonicList>"
                  f"<unitList>{units}</unitList>\n")
        out.writelines(f"<data>{line}</data>\n" for line in lines)
        out.write("</logData></log></logs>\n")
    t = np.arange(rows) * 2.0
    las = folder / "field.las"
    channels = {m: Channel(values[m], u, m, u) for m, u, _ in _FIELD_CURVES}
    writer_for(las).write(Log(t, channels), las)  # TIME [s] then the curves, as LAS 2.0
    return witsml, las


def field_formats(rows: int) -> dict[str, object]:
    """The WITSML and LAS rows (module notes)."""
    with tempfile.TemporaryDirectory() as tmp:
        witsml, las = write_field_logs(Path(tmp), rows)
        (Path(tmp) / "warm").mkdir()
        warm_x, warm_l = (str(p) for p in write_field_logs(Path(tmp) / "warm", 100))  # warm-up files
        print(f"field logs, {rows} rows x {len(_FIELD_CURVES) + 1} curves: "
              f"WITSML {witsml.stat().st_size / 1e6:.0f} MB, "
              f"LAS {las.stat().st_size / 1e6:.0f} MB")
        _run("drillscope", str(witsml), warm_x)  # compile and cache numba kernels outside the timing
        best_x = _best_runs({"drillscope": (str(witsml), warm_x), "etree-iterparse": (str(witsml),)})
        best_l = _best_runs({"drillscope": (str(las), warm_l), "lasio": (str(las),)})
    table = [("WITSML drillscope reader (units + QC)", best_x["drillscope"]),
             ("WITSML ElementTree.iterparse, rows split", best_x["etree-iterparse"]),
             ("LAS drillscope reader (lasio + units + QC)", best_l["drillscope"]),
             ("LAS lasio.read", best_l["lasio"])]
    print(f"{'reader':48s} {'seconds':>9s} {'rows/s':>10s} {'peak MB':>9s}")
    for name, r in table:
        print(f"{name:48s} {r['seconds']:9.2f} {r['n'] / r['seconds']:10.3g} {r['peak_mb']:9.0f}")
    rate = {k: r["n"] / r["seconds"] for k, r in (("witsml", best_x["drillscope"]),
                                                   ("etree", best_x["etree-iterparse"]),
                                                   ("las", best_l["drillscope"]), ("lasio", best_l["lasio"]))}
    return {"field_rows": rows, "witsml_rows_per_s": round(rate["witsml"]), "etree_rows_per_s": round(rate["etree"]),
            "witsml_ratio_vs_etree": round(rate["witsml"] / rate["etree"], 2),
            "las_rows_per_s": round(rate["las"]), "lasio_rows_per_s": round(rate["lasio"]),
            "las_ratio_vs_lasio": round(rate["las"] / rate["lasio"], 2),
            "witsml_peak_mb": round(best_x["drillscope"]["peak_mb"]),
            "las_peak_mb": round(best_l["drillscope"]["peak_mb"])}


def main() -> dict[str, object]:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        csv, mcap, n = make_day_logs(Path(tmp), HOURS, RATE)
        made = time.perf_counter() - t0
        print(f"{HOURS:g} h at {RATE:g} Hz: {n} rows; CSV {csv.stat().st_size / 1e6:.0f} MB, "
              f"MCAP {mcap.stat().st_size / 1e6:.0f} MB (made in {made:.0f} s)")
        samples = str(Path(__file__).resolve().parents[1] / "sample_logs")
        _run("drillscope", str(csv), samples)  # compile and cache numba kernels outside the timing
        best = _best_csv_runs(csv, samples)
        csv_ours, csv_pa, csv_c = best["drillscope"], best["pandas-pyarrow"], best["pandas-c"]
        mcap_ours = _run("drillscope", str(mcap), samples)
        mcap_base = _run("mcap-decoded", str(mcap), str(BASELINE_MESSAGES))
    rate = {k: v["n"] / v["seconds"] for k, v in
            {"csv_ours": csv_ours, "csv_pa": csv_pa, "csv_c": csv_c, "mcap_ours": mcap_ours,
             "mcap_base": mcap_base}.items()}
    rows = [
        (f"CSV drillscope reader (units + QC), best of {CSV_REPEATS}", csv_ours, rate["csv_ours"], "rows/s"),
        (f"CSV pandas.read_csv engine=pyarrow, best of {CSV_REPEATS}", csv_pa, rate["csv_pa"], "rows/s"),
        (f"CSV pandas.read_csv engine=c, best of {CSV_REPEATS}", csv_c, rate["csv_c"], "rows/s"),
        ("MCAP drillscope bulk path", mcap_ours, rate["mcap_ours"], "msg/s"),
        (f"MCAP iter_decoded_messages (first {BASELINE_MESSAGES})", mcap_base, rate["mcap_base"], "msg/s"),
    ]
    print(f"{'reader':48s} {'seconds':>9s} {'rate':>14s} {'peak MB':>9s}")
    for name, r, v, unit in rows:
        print(f"{name:48s} {r['seconds']:9.2f} {v:10.3g} {unit:6s} {r['peak_mb']:7.0f}")
    result = {
        "bench": "ingest",
        "baseline": "pandas.read_csv(engine='pyarrow') for CSV; mcap iter_decoded_messages (ROS 2 decoder) for MCAP",
        "ratio": round(rate["csv_ours"] / rate["csv_pa"], 2),
        "csv_ratio_vs_pandas_pyarrow": round(rate["csv_ours"] / rate["csv_pa"], 2),
        "mcap_ratio_vs_iter_decoded": round(rate["mcap_ours"] / rate["mcap_base"], 1),
        "rows": n,
        "csv_best_of": CSV_REPEATS,
        "csv_rows_per_s": round(rate["csv_ours"]),
        "pandas_pyarrow_rows_per_s": round(rate["csv_pa"]),
        "mcap_messages_per_s": round(rate["mcap_ours"]),
        "iter_decoded_messages_per_s": round(rate["mcap_base"]),
        "csv_peak_mb": round(csv_ours["peak_mb"]),
        "mcap_peak_mb": round(mcap_ours["peak_mb"]),
        **field_formats(FIELD_ROWS),
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    if FIELD:
        print(json.dumps({"bench": "ingest-field", **field_formats(FIELD_ROWS)}))
    else:
        main()
