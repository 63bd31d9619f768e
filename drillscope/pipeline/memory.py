"""The C library's allocator, set by the program itself (glibc on Linux; elsewhere nothing).

glibc maps every allocation above its mmap threshold on its own and unmaps it when freed,
and returns the top of its heap to the system once more than its trim threshold is free
there: the next array of that size is then fresh memory, and its first touch costs one
page fault per 4 kB page (numpy's huge-page advice is off under the ``drillscope`` command,
drillscope.cli.main). An analysis allocates and frees arrays of the same sizes over and over
(a chunked analysis, chunk after chunk; the estimator's passes), so at start the command
fixes (``mallopt``):

* ``M_MMAP_THRESHOLD`` at :data:`MMAP_THRESHOLD` (glibc's largest, 32 MiB on 64-bit):
  arrays below it come from the heap and are reused once freed; larger ones (a day's
  columns) are still mapped on their own. Fixing it also stops glibc's adaptive threshold
  (which rises to the largest block freed), under which same-sized arrays came from the heap
  one chunk and were mapped the next, and fragmented it (docs/performance.md, "Long logs").
* ``M_TRIM_THRESHOLD`` at :data:`TRIM_THRESHOLD`: freed heap memory is kept for the next
  allocation rather than returned and faulted in again; the resident memory stays at the
  heap's high-water mark, which the peak already counts. (A 64 MB ``M_TOP_PAD`` as well
  saved a tenth of the remaining faults of a chunked day for 36 MB more peak: not set.)

A user's ``GLIBC_TUNABLES`` naming ``glibc.malloc`` settings is left alone. Measured in
docs/performance.md ("Long logs in bounded memory").
"""

from __future__ import annotations

import os
import sys

__all__ = ["MMAP_THRESHOLD", "TRIM_THRESHOLD", "tune_allocator"]

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: Allocations above this are mapped on their own [bytes] (glibc's largest on 64-bit).
MMAP_THRESHOLD = 32 << 20
#: Free memory at the heap's top kept rather than returned to the system [bytes].
TRIM_THRESHOLD = 1 << 30

_done: list[bool] = []


def tune_allocator() -> bool:
    """Set glibc's allocator as the module notes say, once per process; return whether it
    is set (``False`` off Linux, with another C library, or where the user's
    ``GLIBC_TUNABLES`` sets malloc)."""
    if _done:
        return _done[0]
    _done.append(_set())
    return _done[0]


def _set() -> bool:
    if not sys.platform.startswith("linux") or "glibc.malloc" in os.environ.get("GLIBC_TUNABLES", ""):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.gnu_get_libc_version  # glibc's: musl and others have no such symbol  # noqa: B018
        return all(libc.mallopt(option, value) == 1 for option, value in (
            (_M_MMAP_THRESHOLD, MMAP_THRESHOLD), (_M_TRIM_THRESHOLD, TRIM_THRESHOLD)))
    except (OSError, AttributeError):
        return False
