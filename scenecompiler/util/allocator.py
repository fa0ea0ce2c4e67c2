"""The process's memory allocator, set for the float64 reference's large temporaries.

- :func:`keep_freed_memory` -- on glibc, keep memory that numpy frees for the next array instead of
  handing it back to the system; the command line calls it once at start.

Why: the reference (:mod:`scenecompiler.reference`) makes and drops numpy arrays of 0.1-2 MB per light
and per batch of shadow rays.  glibc's malloc serves such sizes with ``mmap``, or hands the top of its
heap back to the system when they are freed (its thresholds adapt, up to 32 MB), so the next array of
the same size is page-faulted in again.  Measured on the 512-light bench scene
(``scenecompiler bench --lights``; AMD EPYC, 2 threads, four alternating processes each way, five
references each): with glibc's defaults a physical reference took 106,000-127,000 minor page faults
and 0.43-0.61 s of system time, wall medians 1.19-1.74 s; with the thresholds below 1,800-2,200 faults,
0.21-0.26 s, 1.10-1.27 s.  The bench's validations (three alternating runs): physical, 512 lights
3.92/3.32, 3.52/3.21, 3.28/2.88 s, 8 lights 0.36/0.32, 0.36/0.29, 0.34/0.32 s.  The price: the process
keeps up to :data:`TRIM_THRESHOLD` of freed memory until it exits.  Dask worker processes keep
glibc's defaults unless their environment sets glibc's own variables (below).

It changes nothing where the user set glibc's own ``MALLOC_MMAP_THRESHOLD_``,
``MALLOC_TRIM_THRESHOLD_`` or ``MALLOC_TOP_PAD_`` (theirs stand), where
``SCENECOMPILER_KEEP_FREED_MEMORY=0``, or off glibc (macOS, musl): the values computed are the same
either way, only their cost differs.
"""
from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["keep_freed_memory", "ENV", "MMAP_THRESHOLD", "TRIM_THRESHOLD", "TOP_PAD"]

#: set to 0 to leave the allocator as glibc sets it
ENV = "SCENECOMPILER_KEEP_FREED_MEMORY"
#: allocations below this come from malloc's heap, not from their own mmap (glibc's default adapts
#: between 128 KiB and 32 MiB)
MMAP_THRESHOLD = 256 << 20
#: free memory at the top of the heap is handed back to the system only beyond this
TRIM_THRESHOLD = 1 << 30
#: the heap grows by at least this much at a time
TOP_PAD = 64 << 20

# mallopt's parameters (glibc's malloc.h)
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3
_GLIBC_ENV = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_")


def keep_freed_memory() -> bool:
    """Set glibc's malloc to keep freed memory (module docstring); True where it did.

    >>> isinstance(keep_freed_memory(), bool)
    True
    """
    if os.environ.get(ENV, "1").strip() == "0" or any(k in os.environ for k in _GLIBC_ENV):
        return False
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None)
        libc.gnu_get_libc_version   # glibc only: musl's mallopt does nothing
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    done = [mallopt(p, v) == 1 for p, v in ((_M_MMAP_THRESHOLD, MMAP_THRESHOLD),
                                            (_M_TRIM_THRESHOLD, TRIM_THRESHOLD), (_M_TOP_PAD, TOP_PAD))]
    return all(done)
