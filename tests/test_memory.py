"""The allocator settings the command sets itself (drillscope.pipeline.memory): arrays of the
same size allocated chunk after chunk are reused, not faulted in again."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

# a chunked analysis in small: 3 MB arrays (an hour at 100 Hz is 2.9 MB a column), written
# whole, freed, allocated again, 40 times; the minor page faults of the loop alone
_LOOP = """
import resource, sys
import numpy as np
from drillscope.pipeline.memory import tune_allocator
set_ = tune_allocator()
a = np.ones(375_000); del a  # the first one is fresh memory either way
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(40):
    a = np.ones(375_000)
    del a
print(int(set_), resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults(tunables: str | None) -> tuple[bool, int]:
    env = {k: v for k, v in os.environ.items() if k != "GLIBC_TUNABLES"}
    env["NUMPY_MADVISE_HUGEPAGE"] = "0"  # as under the command: 4 kB pages, one fault each
    if tunables:
        env["GLIBC_TUNABLES"] = tunables
    out = subprocess.run([sys.executable, "-c", _LOOP], capture_output=True, text=True, env=env, check=True)
    was_set, faults = out.stdout.split()
    return was_set == "1", int(faults)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator (Linux) only")
def test_same_sized_arrays_are_reused_not_faulted_in_again() -> None:
    tuned, ours = _faults(None)
    if not tuned:
        pytest.skip("the C library is not glibc: nothing is set")
    # the fixed 128 kB threshold the chunked path set before: every array mapped afresh, 733
    # pages of 4 kB each time (29,320 faults over the loop, measured); the user's tunables respected
    untouched, before = _faults("glibc.malloc.mmap_threshold=131072")
    assert not untouched
    assert before > 40 * 700  # each array faulted in whole: the measurement sees them
    assert ours < 100  # reused from the heap (0 measured; a few of Python's own pages allowed)
