"""A string geometry on the chunked path (drillscope.pipeline.longlog.alongdepth): rebuilt along
the bit depth, or at a fixed depth, it gives the whole-log analysis's results (issue 15's gap:
a geometry was refused with --chunk)."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import assert_same_document

from drillscope.cli import main
from drillscope.pipeline.run import AnalyzeJob, AnalyzeOptions, analyze_file
from drillscope.pipeline.settings import Settings
from drillscope.report.results import read_summary
from drillscope.sim.scenario import load_preset

# Summary figures: 1e-6 relative (as tests/test_longlog.py: the chunks' estimates equal the
# whole log's to rounding), 1e-12 absolute for values at rounding level. The estimates: the
# stretches of one string are 10 to 20 s long here, each estimated over its own span in both
# paths (measured: equal bit for bit, with the gap and the missing cells too); at a fixed
# depth a stretch runs from stop to stop, longer than a chunk, and the chunk's filter starts
# one overlap (60 s, 50 filter time constants) before its samples: measured 2e-11 to 4e-11
# of the column's largest value; 1e-8 allowed.
REL, ABS, EST = 1e-6, 1e-12, 1e-8


@pytest.fixture(scope="module")
def well_csv(tmp_path_factory):
    """The ``well`` preset (660 s at 100 Hz, 1000 to 3000 m, three connections), as written
    by drillscope simulate, with an 8 s gap (a restart), 0.5 s and 1 in 1000 random missing
    torque cells (held) and 0.3 s of missing speed (predicted through)."""
    folder = tmp_path_factory.mktemp("well")
    path = folder / "well.csv"
    assert main(["simulate", "--preset", "well", "--out", str(path), "--viewer", "none", "--quiet"]) == 0
    lines = path.read_text().splitlines()
    rng = np.random.default_rng(1)
    out = [lines[0]]
    for i, line in enumerate(lines[1:]):
        t = i * 0.01
        if 200 <= t < 208:
            continue
        cells = line.split(",")
        if 300 <= t < 300.5 or rng.random() < 0.001:
            cells[2] = ""
        if 400 <= t < 400.3:
            cells[1] = ""
        out.append(",".join(cells))
    path.write_text("\n".join(out) + "\n")
    return path


@pytest.mark.parametrize("depth", [None, 2000.0])
def test_geometry_on_the_chunked_path_equals_the_whole_log(well_csv, tmp_path, depth):
    geometry = load_preset("well").geometry
    outs = {}
    for chunk in (0.0, 120.0):
        out = tmp_path / f"out-{chunk:g}"
        options = AnalyzeOptions(Settings(string=geometry, string_source="well", depth=depth), chunk=chunk,
                                 report=False, viewer="none")
        analyze_file(AnalyzeJob(well_csv, out, options=options, source=str(well_csv)))
        outs[chunk] = out
    a, b = (read_summary(outs[c]) for c in (0.0, 120.0))
    # along the depth the chunks lie on the grid of the stages' own provisional windows
    # (detect.plan_stages; three stages here, their windows 26 to 41 s): 5 chunks; 6 at a
    # fixed depth (one string, one stage)
    chunks = 5 if depth is None else 6
    assert any(h.startswith(f"analysed in {chunks} chunks") for h in b["history"]), b["history"]
    segments = a["estimator"]["depth_segments"]
    assert (len(segments) > 50) if depth is None else {s["depth_m"] for s in segments} == {2000.0}
    counts = a["estimator"]["counts"]
    assert counts["restarts_at_stops"] == 6, counts  # both ends of the three connections
    assert counts["restarts"] == 1 and counts["torque_held"] > 50 and counts["speed_missing_predicted"] == 30, counts
    for key in set(a) | set(b):
        if key not in ("history", "source"):
            assert_same_document(a.get(key), b.get(key), REL, ABS, key)
    ta, tb = (pq.read_table(outs[c] / "estimates.parquet") for c in (0.0, 120.0))
    assert tb.column_names == ta.column_names and tb.num_rows == ta.num_rows
    for name in ta.column_names:
        if name == "rig_state":
            assert tb[name].to_pylist() == ta[name].to_pylist()
            continue
        x, y = ta[name].to_numpy(), tb[name].to_numpy()
        assert np.array_equal(np.isfinite(x), np.isfinite(y)), name
        ok = np.isfinite(x)
        assert np.max(np.abs(x[ok] - y[ok]), initial=0.0) <= EST * np.max(np.abs(x[ok]), initial=1.0), name
