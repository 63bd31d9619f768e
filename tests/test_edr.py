"""EDR (Pason-style) CSV exports read with no channel map (issue 26, item 1): the header as
such exports write it (date and time of day in two columns, units in parentheses spelled
Pason's way, 30-odd channels), -999.25 nulls, the rig's On Bottom and In Slip flags; units
converted once to SI; the flags as rig-state evidence; the refusals in one sentence. Every
export here is written by the test itself."""

from __future__ import annotations

import json
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_cli_error, assert_one_sentence

from drillscope.cli import main
from drillscope.detect.rigstate import STATES, classify_rig_states
from drillscope.errors import FormatError
from drillscope.io.formats import reader_for
from drillscope.io.log import ROLES, role_unit
from drillscope.io.mnemonics import is_plain_unit, vendor_tables
from drillscope.io.units import si_factor

KLBF = 4448.2216152605  # [N]
KFT_LBF = 1355.8179483314004  # [N·m]
FT = 0.3048  # [m]
GPM = 3.785411784e-3 / 60  # [m³/s]
RPM = 2 * np.pi / 60  # [rad/s]

#: Channels a Pason export carries that drillscope leaves out.
EXTRA = ["Gamma (api)", "Rig Gas (percent)", "Total Gas (percent)", "H2S (ppm)", "Pit Volume Active (bbl)",
         "Trip Tank Volume (bbl)", "Mud Temperature In (degF)", "Mud Temperature Out (degF)", "Mud Density In (ppg)",
         "Pump 1 SPM (SPM)", "Pump 2 SPM (SPM)", "Pump 3 SPM (SPM)", "Casing Pressure (psi)",
         "Differential Pressure (psi)", "Line Wear (ton_miles)", "Overpull (klbs)", "Tool Face (degrees)",
         "Inclination (degrees)"]


def _schedule(n: int, seed: int = 3) -> dict[str, np.ndarray]:
    """1 s channels of a rig drilling, then a connection in slips (hook load at the block's
    weight, the In Slip flag set), then drilling again; in export units."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    slips = (k >= n // 2) & (k < n // 2 + 60)
    hanging_off = ((k >= n // 2 - 40) & (k < n // 2)) | ((k >= n // 2 + 60) & (k < n // 2 + 100))
    drilling = ~slips & ~hanging_off
    return {
        "hook": np.where(slips, 60.0, np.where(drilling, 230.0, 250.0)) + rng.normal(0, 0.5, n),  # [klbf]
        "wob": np.where(drilling, 20.0, 0.0) + rng.normal(0, 0.2, n),
        "torque": np.where(drilling, 14.0 + 2 * np.sin(2 * np.pi * k / 6), 0.0) + rng.normal(0, 0.1, n),  # [kft.lbf]
        "rpm": np.where(drilling, 120.0 + 40 * np.sin(2 * np.pi * k / 6), 0.0),
        "rop": np.where(drilling, 60.0, 0.0),  # [ft/h]
        "flow": np.where(slips, 0.0, 600.0),  # [gpm]
        "spm": np.where(slips, 0.0, 120.0),
        "block": np.where(slips, np.linspace(5, 95, n), np.linspace(95, 5, n)),  # [ft]
        "depth": 5000.0 + np.cumsum(np.where(drilling, 60.0 / 3600, 0.0)),  # [ft]
        "on_bottom": drilling.astype(float),
        "in_slip": slips.astype(float),
    }


def write_export(path: Path, n: int = 600, *, layout: str = "pason", metric: bool = False,
                 torque_unit: str | None = None, nulls: int = 5, start: datetime = datetime(2021, 3, 4, 22, 0, 0),
                 extra: list[str] = EXTRA) -> dict[str, np.ndarray]:
    """A Pason-style export of ``n`` 1 s rows; returns the channels written (export units).

    ``layout``: ``pason`` (``YYYY/MM/DD``, ``HH:MM:SS`` first), ``date_time`` (``Date``,
    ``Time``, month first), ``time_first`` (``Time`` before ``Date``), ``one`` (one ``Date
    Time`` column), ``iso_offset`` (one column of stamps with a ``-06:00`` offset)."""
    ch = _schedule(n)
    rng = np.random.default_rng(7)
    stamps = [start + timedelta(seconds=int(s)) for s in range(n)]
    if metric:
        units = {"depth": "meters", "hook": "kN", "torque": torque_unit or "kN_m", "rpm": "RPM", "rop": "m_per_hr",
                 "flow": "m3_per_min"}
        ch["depth"], ch["block"] = ch["depth"] * FT, ch["block"] * FT
        ch["hook"], ch["wob"] = ch["hook"] * KLBF / 1e3, ch["wob"] * KLBF / 1e3
        ch["torque"], ch["rop"], ch["flow"] = ch["torque"] * KFT_LBF / 1e3, ch["rop"] * FT, ch["flow"] * GPM * 60
    else:
        units = {"depth": "feet", "hook": "klbs", "torque": torque_unit or "kft_lb", "rpm": "RPM", "rop": "ft_per_hr",
                 "flow": "gal_per_min"}
    named = [
        (f"Hole Depth ({units['depth']})", ch["depth"]), (f"Bit Depth ({units['depth']})", ch["depth"] - 0.1),
        (f"Block Height ({units['depth']})", ch["block"]), (f"Hook Load ({units['hook']})", ch["hook"]),
        (f"Weight on Bit ({units['hook']})", ch["wob"]),
        (f"{'Top Drive Torque' if metric else 'Convertible Torque'} ({units['torque']})", ch["torque"]),
        (f"{'Top Drive Rotary' if metric else 'Top Drive RPM'} ({units['rpm']})", ch["rpm"]),
        (f"Rate Of Penetration ({units['rop']})", ch["rop"]), (f"Total Pump Output ({units['flow']})", ch["flow"]),
        ("Pump Total Strokes Rate (SPM)", ch["spm"]), ("Flow (flow_percent)", ch["flow"] / 600 * 45),
        ("On Bottom (unitless)", ch["on_bottom"]), ("In Slip (unitless)", ch["in_slip"]),
    ]
    values = np.column_stack([v for _, v in named] + [rng.normal(50, 5, n) for _ in extra])
    values[rng.integers(0, n, nulls), 3] = -999.25  # hook-load nulls
    values[rng.integers(0, n, nulls), len(named)] = -999.25  # gamma nulls
    ch["null_rows"] = np.flatnonzero(values[:, 3] == -999.25)
    if layout == "pason":
        head, cells = ["YYYY/MM/DD", "HH:MM:SS"], [[s.strftime("%Y/%m/%d"), s.strftime("%H:%M:%S")] for s in stamps]
    elif layout == "date_time":
        head, cells = ["Date", "Time"], [[s.strftime("%m/%d/%Y"), s.strftime("%H:%M:%S")] for s in stamps]
    elif layout == "time_first":
        head, cells = ["Time", "Date"], [[s.strftime("%H:%M:%S"), s.strftime("%Y-%m-%d")] for s in stamps]
    elif layout == "one":
        head, cells = ["Date Time"], [[s.strftime("%Y/%m/%d %H:%M:%S")] for s in stamps]
    elif layout == "iso_offset":
        head, cells = ["Date Time"], [[s.strftime("%Y-%m-%dT%H:%M:%S-06:00")] for s in stamps]
    else:
        raise ValueError(layout)
    lines = [",".join(head + [name for name, _ in named] + extra)]
    lines += [",".join(c + [f"{x:.6g}" for x in row]) for c, row in zip(cells, values)]
    path.write_text("\n".join(lines) + "\n")
    return ch


def read(path: Path, **kw):  # type: ignore[no-untyped-def]
    return reader_for(path).read(path, **kw)


def test_imperial_export_read_with_no_map_units_right(tmp_path):
    path = tmp_path / "edr.csv"
    ch = write_export(path)
    log = read(path)
    assert log.metadata["mnemonic_table"] == "Pason EDR"
    names = {role: c.source_name for role, c in log.channels.items()}
    assert names["surface_torque"] == "Convertible Torque" and names["surface_speed"] == "Top Drive RPM"
    assert names["on_bottom"] == "On Bottom" and names["in_slips"] == "In Slip"
    ok = np.ones(len(log), bool)
    ok[ch["null_rows"]] = False
    # klbs -> N, kft_lb -> N·m, ft_per_hr -> m/s, gal_per_min -> m³/s, feet -> m, RPM -> rad/s (6 digits written)
    np.testing.assert_allclose(log["hook_load"][ok], ch["hook"][ok] * KLBF, rtol=1e-5)
    np.testing.assert_allclose(log["surface_torque"], ch["torque"] * KFT_LBF, rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(log["rop"], ch["rop"] * FT / 3600, rtol=1e-12)
    np.testing.assert_allclose(log["flow_in"], ch["flow"] * GPM, rtol=1e-12)
    np.testing.assert_allclose(log["hole_depth"], ch["depth"] * FT, rtol=1e-5)
    np.testing.assert_allclose(log["surface_speed"], ch["rpm"] * RPM, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(log["pump_strokes"], ch["spm"] / 60, rtol=1e-12)
    assert log.channels["flow_out"].unit == "%" and log.channels["hook_load"].source_unit == "klbs"
    assert {log.channels[r].unit for r in ("on_bottom", "in_slips")} == {"-"}
    # -999.25 nulls set missing and counted
    assert np.isnan(log["hook_load"][ch["null_rows"]]).all()
    assert f"hook_load: {len(ch['null_rows'])} null values (-999.25) set missing" in log.warnings
    # time: two columns, naive, read as UTC and said so
    assert log.start_time == datetime(2021, 3, 4, 22, 0, 0, tzinfo=timezone.utc)
    np.testing.assert_array_equal(log.time, np.arange(600.0))
    assert any("carry no time zone and are read as UTC" in w for w in log.warnings)


def test_metric_export(tmp_path):
    path = tmp_path / "edr.csv"
    ch = write_export(path, metric=True)
    log = read(path)
    assert log.channels["surface_speed"].source_name == "Top Drive Rotary"
    np.testing.assert_allclose(log["surface_torque"], ch["torque"] * 1e3, rtol=1e-5, atol=1e-3)  # kN_m
    np.testing.assert_allclose(log["rop"], ch["rop"] / 3600, rtol=1e-12)  # m_per_hr
    np.testing.assert_allclose(log["hole_depth"], ch["depth"], rtol=1e-5)  # meters
    np.testing.assert_allclose(log["flow_in"], ch["flow"] / 60, rtol=1e-5)  # m3_per_min


@pytest.mark.parametrize("layout", ["date_time", "time_first", "one"])
def test_date_and_time_layouts(tmp_path, layout):
    path = tmp_path / "edr.csv"
    write_export(path, layout=layout, start=datetime(2021, 12, 31, 23, 59, 0))  # across midnight and a year
    log = read(path)
    assert log.start_time == datetime(2021, 12, 31, 23, 59, 0, tzinfo=timezone.utc)
    np.testing.assert_array_equal(log.time, np.arange(600.0))


def test_offset_in_the_stamps_converted_and_not_warned(tmp_path):
    path = tmp_path / "edr.csv"
    write_export(path, layout="iso_offset")
    log = read(path)
    assert log.start_time == datetime(2021, 3, 5, 4, 0, 0, tzinfo=timezone.utc)
    assert not any("time zone" in w for w in log.warnings)


@pytest.mark.parametrize(("zone", "hours"), [("UTC-06:00", 6), ("CST", 6), ("America/Denver", 7), ("UTC", 0)])
def test_zone_of_naive_stamps_from_the_time_column_unit(tmp_path, zone, hours):
    path = tmp_path / "edr.csv"
    write_export(path)
    text = path.read_text().replace("HH:MM:SS", f"HH:MM:SS ({zone})", 1)
    path.write_text(text)
    log = read(path)
    assert log.start_time == datetime(2021, 3, 4, 22, 0, 0, tzinfo=timezone.utc) + timedelta(hours=hours)
    assert not any("read as UTC" in w for w in log.warnings)


def test_zone_from_the_map(tmp_path):
    path = tmp_path / "edr.csv"
    write_export(path)
    from drillscope.io.mnemonics import parse_map_option

    log = read(path, channel_map=parse_map_option(["time=2:UTC+02:00"]))
    assert log.start_time == datetime(2021, 3, 4, 20, 0, 0, tzinfo=timezone.utc)


def test_ambiguous_dates_read_month_first_and_said_so(tmp_path):
    path = tmp_path / "edr.csv"
    write_export(path, layout="date_time", start=datetime(2021, 3, 4, 0, 0, 0))
    log = read(path)
    assert log.start_time.date().isoformat() == "2021-03-04"
    assert any("read month first" in w for w in log.warnings)
    text = path.read_text()
    day_first = text.replace("03/04/2021", "04/03/2021").replace("Date,Time", "DD/MM/YYYY,Time", 1)
    path.write_text(day_first)
    log = read(path)
    assert log.start_time.date().isoformat() == "2021-03-04"
    assert not any("month first" in w for w in log.warnings)


def test_unitless_torque_refused_in_one_sentence(tmp_path, capsys):
    path = tmp_path / "edr.csv"
    write_export(path, torque_unit="unitless")
    with pytest.raises(FormatError) as err:
        read(path)
    message = str(err.value)
    assert "'Convertible Torque' (surface_torque) is logged 'unitless'" in message
    assert "--map surface_torque=" in message
    assert_one_sentence(message, path)
    assert main(["inspect", str(path)]) == 2
    assert_cli_error(capsys.readouterr().err, path)
    # mapped with its unit, it reads
    from drillscope.io.mnemonics import parse_map_option

    log = read(path, channel_map=parse_map_option(["surface_torque=8:kft.lbf"]))
    assert log.channels["surface_torque"].source_unit == "kft.lbf"


def test_a_torque_with_a_unit_preferred_to_a_unitless_one(tmp_path):
    path = tmp_path / "edr.csv"
    write_export(path, extra=EXTRA + ["Top Drive Torque (unitless)"])
    log = read(path)
    assert log.channels["surface_torque"].source_name == "Convertible Torque"
    assert "Top Drive Torque" in log.metadata["unmapped_columns"]


def test_unmapped_channels_named_by_inspect(tmp_path, capsys):
    path = tmp_path / "edr.csv"
    write_export(path)
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "mnemonic table: Pason EDR" in out
    assert f"unmapped columns: {len(EXTRA)} left out: " + ", ".join(e.split(" (")[0] for e in EXTRA) in out
    assert main(["inspect", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["metadata"]["unmapped_columns"].startswith(f"{len(EXTRA)} left out: Gamma, Rig Gas")
    assert len(doc["channels"]) == 13 and 30 <= 2 + 13 + len(EXTRA) <= 60


def test_flags_as_rig_state_evidence(tmp_path):
    """The In Slip flag puts the connection in slips; with the hook load made useless (all
    at one level), the flag alone still shows it, and the On Bottom flag the drilling."""
    path = tmp_path / "edr.csv"
    ch = write_export(path, nulls=0)
    log = read(path)
    rig = classify_rig_states(log)
    slips = ch["in_slip"] > 0
    assert (rig.codes[slips] == STATES.index("in_slips")).all()
    assert len(rig.connections()) == 1
    # a hook load that cannot show the slips: the flag decides
    flat = read(path)
    flat.channels["hook_load"].values[:] = 1e6
    rig = classify_rig_states(flat)
    assert (rig.codes[slips] == STATES.index("in_slips")).all() and rig.hook_load
    assert any("In Slip flag says where the string sits in the slips" in note for note in rig.notes)
    # the flag overrides the hook load where they disagree, counted
    wrong = read(path)
    wrong.channels["in_slips"].values[:] = 0.0
    rig = classify_rig_states(wrong)
    assert not (rig.codes == STATES.index("in_slips")).any()
    assert any("In Slip flag decided 60 of 600 flagged samples against the hook-load threshold" in note
               for note in rig.notes)
    # where the flag is missing, the hook load decides
    gappy = read(path)
    gappy.channels["in_slips"].values[:] = np.nan
    rig = classify_rig_states(gappy)
    assert (rig.codes[slips][5:-5] == STATES.index("in_slips")).all()
    # the on-bottom flag: off bottom where it says so, even with the bit at the hole depth
    off = read(path)
    off.channels["on_bottom"].values[:] = 0.0
    rig = classify_rig_states(off)
    assert not np.isin(rig.codes, [STATES.index("drilling"), STATES.index("sliding")]).any()
    assert any("On Bottom flag decided" in note for note in rig.notes)


def test_all_missing_hook_load_said_in_words(tmp_path):
    path = tmp_path / "edr.csv"
    write_export(path)
    log = read(path)
    log.channels["hook_load"].values[:] = np.nan
    del log.channels["in_slips"]
    rig = classify_rig_states(log)
    assert any(note.startswith("the hook load is missing in every sample") for note in rig.notes)
    assert not any("nan" in note for note in rig.notes)
    del log.channels["bit_depth"]
    rig = classify_rig_states(log)
    assert any(note.startswith("the hook load is missing in every sample") for note in rig.notes)
    assert not any("nan" in note for note in rig.notes) and not rig.available


@pytest.mark.parametrize("table", [t for t in vendor_tables() if t.units], ids=lambda t: t.key)
def test_every_vendor_unit_spelling_converts(table):
    """Each spelling of a vendor's [units] names an ordinary unit that drillscope.io.units
    converts to some role's SI unit (or a plain number or a share)."""
    sis = sorted({role_unit(role) for role in ROLES} | {"%", "s"})  # s: the time axis
    for spelling, unit in table.units.items():
        if is_plain_unit(unit):
            assert si_factor(unit, "-", spelling) == 1.0
            continue
        converts = []
        for si in sis:
            try:
                converts.append(si_factor(unit, si, spelling))
            except FormatError:
                pass
        assert converts, f"{spelling} -> {unit} converts to no SI unit"
    expect = {"klbs": ("N", 4448.2216152605), "kftlb": ("N·m", 1355.8179483314), "ftperhr": ("m/s", FT / 3600),
              "galpermin": ("m³/s", GPM), "feet": ("m", FT), "knm": ("N·m", 1000.0), "mperhr": ("m/s", 1 / 3600)}
    for spelling, (si, factor) in expect.items():
        if spelling in table.units:
            assert si_factor(table.units[spelling], si, spelling) == pytest.approx(factor, rel=1e-12)


@pytest.mark.parametrize(("date", "clock"), [("03/14/2021", "1:05:09 PM"), ("2021/03/14", "2021/03/14 13:05:09"),
                                             ("14-Mar-2021", "13:05:09.000")])
def test_other_date_and_time_spellings(tmp_path, date, clock):
    path = tmp_path / "edr.csv"
    path.write_text("Date,Time,Top Drive RPM (RPM),Convertible Torque (kft_lb),Hook Load (klbs)\n"
                    + "".join(f"{date},{clock},120,14,250\n" if k == 0 else
                              f"{date},{clock.replace(':09', f':{9 + k:02d}')},120,14,250\n" for k in range(5)))
    log = read(path)
    assert log.start_time == datetime(2021, 3, 14, 13, 5, 9, tzinfo=timezone.utc)
    np.testing.assert_array_equal(log.time, np.arange(5.0))
