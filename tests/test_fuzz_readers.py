"""Structure-aware fuzz of the WITSML and LAS readers (issue 24), beside the MCAP one in
tests/test_hostile_mcap.py: well-formed documents whose parts (units, column indices,
stamps, cells, encodings, curve counts) are drawn from hostile choices. Every read ends in a
log whose time is finite and increasing, or in drillscope's own one-sentence error: never
another exception, a hang or a silent shift. Bounded: derandomised, a fixed number of
examples, small files."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drillscope.errors import DrillscopeError
from drillscope_las.reader import read_las
from drillscope_witsml.reader import read_witsml

UNITS = st.sampled_from(["rpm", "c/s", "rad/s", "kN.m", "N·m", "ft.lbf", "m", "ft", "Gm", "9**9**9**9*m", "10**400*m",
                         "m/0", "0*ft", "nan*ft", "1e400 ft", "1000 ft", "m^3/min", "²", "", "x" * 80, "kg m-3",
                         "furlongs", "s-1", "/min", "m//s", "__import__('os')"])
STAMP = st.one_of(
    st.integers(0, 10_000).map(lambda s: f"2016-10-07T05:{s // 60 % 60:02d}:{s % 60:02d}.000Z"),
    st.sampled_from(["2300-01-01T00:00:00Z", "1600-01-01T00:00:00Z", "2200-10-07T08:11:35.000Z", "noon", "",
                     "2016-13-40T99:99:99Z", '"2016-10-07T05:23:24Z', "9999-12-31T23:59:59Z"]))
CELL = st.one_of(st.floats(-1e6, 1e6, allow_nan=False).map(repr),
                 st.sampled_from(["", "-999.25", "nan", "inf", "1e400", '"', '"1"', "x", "1,2", "²", " "]))
COLUMN_INDEX = st.sampled_from(["1", "2", "3", "4", "2.0", "²", "0", "-1", "", "999999999999", "٣"])
ENCODING = st.sampled_from(["UTF-8", "utf-8", "ISO-8859-1", "x-unknown-9", "UTF-16"])


def _witsml(data, version: str) -> bytes:
    n_curves = data.draw(st.integers(2, 4), label="curves")
    mnems = ["Time"] + [f"C{k}" for k in range(1, n_curves)]
    units = ["unitless"] + [data.draw(UNITS, label="unit") for _ in mnems[1:]]
    # the vendor table needs its names: the first two channels as a Baker Hughes export names them
    mnems[1:3] = ["SURF_RPM", "TORQUE_AVG"][: len(mnems) - 1]
    curves = "".join(
        f"<logCurveInfo uid='{m}'><mnemonic>{m}</mnemonic><unit>{u}</unit>"
        + (f"<columnIndex>{data.draw(COLUMN_INDEX, label='columnIndex') if data.draw(st.booleans()) else k + 1}"
           "</columnIndex>" if version == "1.3.1" else "") + "</logCurveInfo>"
        for k, (m, u) in enumerate(zip(mnems, units)))
    rows = []
    for i in range(data.draw(st.integers(0, 30), label="rows")):
        if data.draw(st.integers(0, 9)) == 0:
            cells = [data.draw(STAMP, label="stamp")]
        else:
            cells = [f"2016-10-07T05:{i // 60:02d}:{i % 60:02d}.000Z"]
        width = len(mnems) + data.draw(st.sampled_from([0, 0, 0, 0, -1, 1]), label="ragged")
        cells += [data.draw(CELL, label="cell") if data.draw(st.integers(0, 4)) == 0 else f"{60 + i % 7:.1f}"
                  for _ in range(max(0, width - 1))]
        rows.append("<data>" + ",".join(cells) + "</data>")
    wrap = data.draw(st.sampled_from(["", "", "", "<x>", "<data>"]), label="wrap")
    if wrap and rows:
        rows[0] = wrap + rows[0] + "</" + wrap[1:]
    lists = ("" if version == "1.3.1" else
             f"<mnemonicList>{','.join(mnems)}</mnemonicList><unitList>{','.join(units)}</unitList>")
    ns = "http://www.witsml.org/schemas/131" if version == "1.3.1" else "http://www.witsml.org/schemas/1series"
    encoding = data.draw(ENCODING, label="encoding")
    text = (f"<?xml version='1.0' encoding='{encoding}'?><logs xmlns='{ns}' version='{version}'>"
            "<log uidWell='w' uidWellbore='b' uid='l'><nameWell>W</nameWell><nameWellbore>B</nameWellbore>"
            "<name>GenTime</name><serviceCompany>Baker Hughes</serviceCompany><indexType>date time</indexType>"
            f"<indexCurve>Time</indexCurve><nullValue>-999.25</nullValue>{curves}<logData>{lists}{''.join(rows)}"
            "</logData></log></logs>\n")
    codec = "utf-8" if encoding in ("x-unknown-9",) else encoding
    return text.encode(codec, errors="replace")


def _check(read, path, policy: str) -> None:
    try:
        log = read(path, policy=policy)
    except DrillscopeError as exc:
        message = str(exc)
        assert "\n" not in message and message.endswith("."), message
        return
    t = log.time
    assert t.size and np.isfinite(t).all() and (np.diff(t) > 0).all()
    for ch in log.channels.values():
        assert ch.values.shape == t.shape


@pytest.mark.parametrize("version", ["1.4.1.1", "1.3.1"])
@settings(max_examples=40, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data(), policy=st.sampled_from(["strict", "lenient"]))
def test_witsml_structure_aware_fuzz(tmp_path, version, data, policy):
    path = tmp_path / "log.xml"
    path.write_bytes(_witsml(data, version))
    _check(read_witsml, path, policy)


@settings(max_examples=40, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data(), policy=st.sampled_from(["strict", "lenient"]))
def test_las_structure_aware_fuzz(tmp_path, data, policy):
    curves = ["TIME", "RPM", "TQ"] + (["HKL"] if data.draw(st.booleans()) else [])
    units = [data.draw(st.sampled_from(["s", "ms", "h", "", "9**9*s", "Gs"]), label="time unit")]
    units += [data.draw(UNITS, label="unit") for _ in curves[1:]]
    head = ("~Version\nVERS. 2.0 :\nWRAP. NO :\n~Well\nNULL. -999.25 :\n~Curve\n"
            + "".join(f"{c}.{u} : {c}\n" for c, u in zip(curves, units)) + "~ASCII\n")
    rows = []
    extra = data.draw(st.sampled_from([0, 0, 0, 1, -1]), label="columns off")
    for i in range(data.draw(st.integers(1, 30), label="rows")):
        time = str(i) if data.draw(st.integers(0, 9)) else data.draw(st.sampled_from(["1e300", "-1", "nan", "x",
                                                                                       "2300-01-01T00:00:00Z"]))
        cells = [time] + [data.draw(CELL.filter(lambda c: c.strip() and "," not in c and '"' not in c), label="cell")
                          if data.draw(st.integers(0, 4)) == 0 else f"{60 + i % 7:.1f}"
                          for _ in range(len(curves) - 1 + extra)]
        rows.append(" ".join(cells) + "\n")
    path = tmp_path / "log.las"
    path.write_text(head + "".join(rows), encoding="latin-1", errors="replace")
    _check(read_las, path, policy)
