"""One compile per install: no log's shape, rate, layout or channel set makes numba compile a
second specialisation of a kernel (each would cost seconds on a user's first run of it)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"

# in a fresh interpreter: the test process has called kernels directly with other types
_SCRIPT = """
import sys, tempfile
from pathlib import Path
from numba.core.registry import CPUDispatcher
from drillscope.cli import main
out = Path(tempfile.mkdtemp())
runs = [
    ["stick_slip.mcap"],
    ["recorder_1hz.csv"],  # 1 Hz, jittered, nulls, one measured channel: another gain layout
    ["mild_oscillation.csv", "--causal"],
    ["no_stick_slip.mcap", "--model", "reduced"],
    ["lqg_suppressed.csv", "--chunk", "120"],
    ["pdc/SampleData1.csv", "--map", "time=1:s", "--map", "surface_speed=5:rpm", "--map", "surface_torque=9:ft.lbf"],
]
for i, (name, *options) in enumerate(runs):
    code = main(["analyze", str(Path(sys.argv[1]) / name), "--out", str(out / str(i)), "--viewer", "none",
                 "--no-report", "-q", *options])
    assert code == 0, (name, code)
for module, namespace in list(sys.modules.items()):
    if module.startswith("drillscope"):
        for attr, obj in list(vars(namespace).items()):
            if isinstance(obj, CPUDispatcher) and obj.__module__ == module and len(obj.signatures) > 1:
                print(f"{module}.{attr}: " + " | ".join(map(str, obj.signatures)))
"""


def test_every_kernel_compiles_once_for_every_sample_log():
    done = subprocess.run([sys.executable, "-c", _SCRIPT, str(SAMPLES)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout == "", "kernels with more than one specialisation:\n" + done.stdout
