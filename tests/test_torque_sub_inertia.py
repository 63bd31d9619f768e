"""Found in review (issue 27): a torque sub's chain takes ``Jr − top_drive_inertia`` by subtraction
(drillscope.string.geometry.reduce), which cancels to zero for a large top-drive inertia:
the string's own top inertia does not depend on the drive's (the periods are the top-held
chain's), so it must stay the same; with Jr = 0 ``drillscope analyze`` fails with an
internal error (exit 1) instead of an estimate or a plain error."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from drillscope.cli import main
from drillscope.string.geometry import geometry_from_doc, reduce

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

from distributed_string import geometry_toml

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "stick_slip.mcap"


@pytest.mark.parametrize("inertia", [1e16, 1e18])
def test_string_top_inertia_does_not_cancel(inertia: float) -> None:
    geometry = geometry_from_doc(tomllib.loads(geometry_toml("string")), "g.toml")
    own = reduce(geometry, 1500.0).string.Jr  # 31.2 kg·m² with the 2900 kg·m² drive
    big = reduce(replace(geometry, top_drive_inertia=inertia), 1500.0).string.Jr
    assert big == pytest.approx(own, rel=1e-6)


def test_analyze_with_a_huge_drive_inertia_is_no_internal_error(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "g.toml"
    path.write_text(geometry_toml("string").replace("top_drive_inertia = 2900.0", "top_drive_inertia = 1e18"))
    code = main(["analyze", str(SAMPLE), "--string", str(path), "--depth", "1500",
                                      "--out", str(tmp_path / "out"), "--viewer", "none", "--no-report", "-q",
                                      "--force", "-j", "1"])
    err = capsys.readouterr().err
    assert code in (0, 2), err
    assert "internal error" not in err
