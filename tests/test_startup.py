"""Start-up (issue 19): what an analysis imports, the kernels' cache loads overlapped with
the parse, the binomial interval without scipy.stats, and the estimates table written on a
background thread while detection runs."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import assert_cli_error

from drillscope.cli import main

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"
PDC = SAMPLES / "pdc" / "SampleData1.csv"
PDC_MAP = ["--map", "time=1:s", "--map", "surface_speed=5:rpm", "--map", "surface_torque=9:ft.lbf",
           "--map", "hook_load=4:klbf", "--map", "bit_depth=2:ft"]
#: Packages the analysis of a CSV log must not import (each costs 0.3-1 s of start-up).
HEAVY = ("pandas", "pint", "dask", "scipy.stats", "scipy.optimize", "drillscope.sim")


def _run(code: str) -> list[str]:
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()


def test_a_csv_analysis_imports_no_pandas_pint_scipy_stats_or_simulator(tmp_path):
    lines = _run(f"""
        import sys
        from pathlib import Path
        from drillscope.io.formats import reader_for
        heavy = {HEAVY!r}
        def loaded():
            return sorted(h for h in heavy if any(m == h or m.startswith(h + ".") for m in sys.modules))
        for name in ("stick_slip.csv", "recorder_1hz.csv"):  # SI units; rpm and kft.lbf
            path = Path({str(SAMPLES)!r}) / name
            reader_for(path).read(path)
        print("read", loaded())
        from drillscope.cli import main
        code = main(["analyze", {str(SAMPLES / 'recorder_1hz.csv')!r}, "--out", {str(tmp_path / 'out')!r},
                     "--viewer", "none", "--no-report", "-q"])
        print("analyze", code, loaded())
        code = main(["analyze", {str(PDC)!r}, *{PDC_MAP!r}, "--out", {str(tmp_path / 'rig')!r},  # rig states
                     "--viewer", "none", "--no-report", "-q"])
        print("analyze", code, loaded())
    """)
    assert lines == ["read []", "analyze 0 []", "analyze 0 []"]
    assert (tmp_path / "rig" / "stands.csv").exists()  # the rig-state columns were written


def test_the_preloaded_kernels_are_those_an_analysis_calls_and_load_from_the_cache(tmp_path):
    from drillscope.pipeline.analysis import analysis_kernels

    ANALYSIS_KERNELS = analysis_kernels()

    # a first process analyses a log (compiling or loading its kernels) and lists the kernels
    # it called from Python; a second loads the list on the background thread alone
    called = _run(f"""
        import sys
        from numba.core.registry import CPUDispatcher
        from drillscope.cli import main
        assert main(["analyze", {str(SAMPLES / 'stick_slip.csv')!r}, "--out", {str(tmp_path / 'out')!r},
                     "--viewer", "none", "--no-report", "-q"]) == 0
        for name, module in sorted(sys.modules.items()):
            if name.startswith("drillscope") and module is not None:
                for attr, obj in vars(module).items():
                    if isinstance(obj, CPUDispatcher) and obj.overloads and obj.py_func.__module__ == name:
                        print(f"{{name}}:{{attr}}")
    """)
    assert called and set(called) <= set(ANALYSIS_KERNELS)
    loaded = json.loads(_run("""
        import json
        from drillscope.pipeline.analysis import analysis_kernels, preload_kernels
        ANALYSIS_KERNELS = analysis_kernels()
        from importlib import import_module
        preload_kernels().join()
        out = {}
        for name in ANALYSIS_KERNELS:
            module, _, attr = name.partition(":")
            kernel = getattr(import_module(module), attr)
            out[name] = [len(kernel.overloads), sum(kernel.stats.cache_hits.values()), len(kernel.stats.cache_misses)]
        print(json.dumps(out))
    """)[-1])
    for name in called:  # loaded from the cache the first process left, nothing compiled
        assert loaded[name][0] >= 1 and loaded[name][1] >= 1 and loaded[name][2] == 0, (name, loaded[name])


def test_the_binomial_interval_equals_scipys():
    from scipy.stats import binom

    from drillscope.estimation import fit

    for p in (fit.NORMAL_COVERAGE, 0.5, 0.1, 0.99):
        for n in (*range(1, 400), 997, 2500, 9999):
            want = binom.ppf([0.0005, 0.9995], n, p)
            assert fit.binomial_interval(n, p, 0.999) == (int(want[0]), int(want[1])), (p, n)
    # from WIDE_SAMPLES on the bounds are the fixed ones without the sum (Hoeffding's bound,
    # drillscope.estimation.fit.WIDE_SAMPLES); scipy agrees at and well beyond it
    for n in (fit.WIDE_SAMPLES - 1, fit.WIDE_SAMPLES, 54_321, 1_000_000, 8_640_000):
        lo, hi = binom.ppf([0.0005, 0.9995], n, fit.NORMAL_COVERAGE) / n
        assert fit._coverage_bounds(n) == (min(fit.COVERAGE_LOW, lo), max(fit.COVERAGE_HIGH, hi))


def test_state_names_are_the_rig_states_names():
    import pyarrow as pa

    from drillscope.detect.rigstate import STATES, RigStates
    from drillscope.pipeline.tables import state_names

    codes = np.random.default_rng(3).integers(0, len(STATES), 1000).astype(np.int8)
    want = pa.array(np.asarray(STATES, dtype=object)[codes], type=pa.string())
    assert state_names(codes).equals(want)
    # what the table was made of before: the names RigStates gives its codes, sample by sample
    before = RigStates.names(SimpleNamespace(codes=codes))  # type: ignore[arg-type]
    assert state_names(codes).to_pylist() == list(before)
    assert state_names(codes[:0]).to_pylist() == [] and state_names(np.arange(len(STATES))).to_pylist() == list(STATES)


def test_the_table_written_beside_detection_equals_the_one_written_after(tmp_path):
    import pyarrow.parquet as pq

    from drillscope.io.formats import reader_for
    from drillscope.io.mnemonics import parse_map_option
    from drillscope.pipeline.analysis import analyze
    from drillscope.pipeline.folder import check_output_folder, write_outputs
    from drillscope.pipeline.tables import start_table

    log = reader_for(PDC).read(PDC, channel_map=parse_map_option(PDC_MAP[1::2]))  # with rig states
    for fmt in ("parquet", "csv"):
        background, after = tmp_path / f"bg-{fmt}", tmp_path / f"after-{fmt}"
        check_output_folder(background, False)
        started = []
        analysis = analyze(log, on_estimates=lambda lg, est, rig: started.append(start_table(background, fmt, lg, est,
                                                                                             rig)))
        assert len(started) == 1 and analysis.rig.available
        write_outputs(analysis, background, fmt=fmt, table=started[0])
        write_outputs(analysis, after, fmt=fmt)
        name = f"estimates.{fmt}"
        assert (background / name).read_bytes() == (after / name).read_bytes()
        assert sorted(p.name for p in background.iterdir()) == sorted(p.name for p in after.iterdir())
    table = pq.read_table(tmp_path / "bg-parquet" / "estimates.parquet")
    assert "rig_state" in table.column_names and table.num_rows == len(log)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["after-csv", "after-parquet", "bg-csv", "bg-parquet"]


def test_a_failure_during_detection_leaves_no_table_beside_the_output(tmp_path, monkeypatch, capsys):
    from drillscope.errors import ParameterError
    from drillscope.pipeline import analysis, tables

    started = []
    real = tables.start_table

    def start(*args, **kwargs):  # type: ignore[no-untyped-def]
        started.append(real(*args, **kwargs))
        return started[-1]

    def detect(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise ParameterError("the detector fails for this test.")

    monkeypatch.setattr(tables, "start_table", start)
    monkeypatch.setattr(analysis, "detect", detect)
    out = tmp_path / "res"
    assert main(["analyze", str(SAMPLES / "no_stick_slip.csv"), "--out", str(out), "--viewer", "none",
                 "--no-report", "-q"]) == 2
    assert_cli_error(capsys.readouterr().err)
    assert len(started) == 1  # the table was being written when detection failed
    assert list(tmp_path.iterdir()) == []  # and nothing of it, nor a claim, is left


def test_an_existing_folder_is_refused_before_the_table_starts(tmp_path, monkeypatch, capsys):
    from drillscope.pipeline import tables

    monkeypatch.setattr(tables, "start_table", lambda *a, **k: pytest.fail("the table started"))
    out = tmp_path / "res"
    out.mkdir()
    (out / "mine.txt").write_text("x")
    assert main(["analyze", str(SAMPLES / "no_stick_slip.csv"), "--out", str(out), "--viewer", "none",
                 "--no-report", "-q"]) == 2
    assert "already exists" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"] and (out / "mine.txt").read_text() == "x"
