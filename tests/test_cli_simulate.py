"""``drillscope simulate``: the log it writes, read back through the CSV plugin."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import preset_simulation

from drillscope.cli import main
from drillscope.io.formats import reader_for
from drillscope.io.log import ROLES


def test_simulate_preset_writes_readable_log(tmp_path, capsys):
    out = tmp_path / "pi.csv"
    assert main(["simulate", "--preset", "pi", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    log = reader_for(out).read(out)
    expected = preset_simulation("pi").log()
    assert len(log) == 15001 and log.time[-1] == pytest.approx(150.0)
    assert set(log.channels) == set(expected.channels)
    for role in ("surface_speed", "surface_torque", "truth_bit_speed", "truth_friction_torque",
                 "truth_collar_x", "truth_wall_force"):
        assert log.channels[role].unit == ROLES[role][0]
        assert np.array_equal(log[role], expected[role])  # exact round trip
    assert {"truth_bit_speed", "truth_bit_torque", "truth_friction_torque", "truth_collar_x",
            "truth_collar_y"} <= set(log.truth_roles)


def test_noise_is_seeded_and_sized():
    log = preset_simulation("pi").log()
    again = preset_simulation("pi").log()
    assert np.array_equal(log["surface_speed"], again["surface_speed"])
    resid = log["surface_speed"] - log["truth_surface_speed"]
    assert resid.std() == pytest.approx(0.05236, rel=0.03)  # 15001 samples: 1.2 % standard error
    other = preset_simulation("pi").scenario.with_(seed=99)
    from drillscope.sim.simulate import to_log

    assert not np.array_equal(to_log(other, preset_simulation("pi").trajectory)["surface_speed"], log["surface_speed"])


def test_overrides_and_refusal_to_overwrite(tmp_path, capsys):
    out = tmp_path / "short.csv"
    assert main(["simulate", "--preset", "smooth", "--out", str(out), "--duration", "5", "--rate", "10", "-q"]) == 0
    assert capsys.readouterr().out == ""
    before = out.read_bytes()
    assert len(reader_for(out).read(out)) == 51
    assert main(["simulate", "--preset", "smooth", "--out", str(out), "--duration", "6"]) == 2
    assert "already exists; pass --force" in capsys.readouterr().err
    assert out.read_bytes() == before
    assert main(["simulate", "--preset", "smooth", "--out", str(out), "--duration", "6", "--force", "-q"]) == 0
    assert len(reader_for(out).read(out)) == 601


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--preset", "pi", "--duration", "-1"], "--duration = -1 must be positive"),
        (["--preset", "nope"], "no preset named 'nope'"),
        ([], "give either a scenario file or --preset"),
        (["--preset", "pi", "--string", "/nonexistent.toml"], "no such file"),
    ],
)
def test_bad_usage_exit_2(tmp_path, capsys, args, fragment):
    out = tmp_path / "x.csv"
    assert main(["simulate", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err
    assert not out.exists()


def test_unknown_output_suffix(tmp_path, capsys):
    assert main(["simulate", "--preset", "pi", "--out", str(tmp_path / "x.xyz")]) == 2
    assert "no installed format writes .xyz" in capsys.readouterr().err


def test_string_file_applies(tmp_path, capsys):
    string = tmp_path / "s.toml"
    string.write_text("[string]\nwob = 1e5\n")
    out = tmp_path / "x.csv"
    assert main(["simulate", "--preset", "pi", "--string", str(string), "--out", str(out), "--duration", "60"]) == 0
    wb = reader_for(out).read(out)["truth_bit_speed"]
    assert wb[-1000:].min() > 5.0  # 100 kN on the bit: no stick-slip


def test_console_script_exit_codes(tmp_path):
    """The installed command, as a user runs it: exit 2 and one line, no traceback."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario]\nduration = -1\n")
    env = dict(os.environ)
    run = subprocess.run([sys.executable, "-m", "drillscope.cli", "simulate", str(bad),
                          "--out", str(tmp_path / "o.csv")],
                         capture_output=True, text=True, env=env, timeout=120)
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0 and "Traceback" not in run.stderr
