"""glibc's allocator in worker processes: freed large blocks are kept for reuse.

An optimisation or a tilt sweep allocates and frees arrays of several MB in every call (a sweep's
index grids are 41 × 2,601 cells each). By default glibc serves blocks that large with ``mmap``
and returns them on ``free``, so the next call touches fresh pages again: on this kind of virtual
machine a page fault costs microseconds, and the 41-offset sweep spent about a third of its time
in them (docs/validation.md, "Hip optimisation"). Raising the ``mmap`` and trim thresholds keeps
freed blocks in the heap, to be reused; a worker process then holds at most
``TRIM_THRESHOLD_BYTES`` of freed memory beyond what it uses. Applied in every worker process
(``worker/warmup.py``) and in ``make bench`` (``bench/run.py``), as the workers run.
"""

from __future__ import annotations

import ctypes
import ctypes.util

#: glibc's ``mallopt`` parameters (malloc.h)
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
#: blocks up to this size come from the heap, not from their own mapping
MMAP_THRESHOLD_BYTES = 64 * 1024 * 1024
#: freed memory at the top of the heap is returned to the system only beyond this
TRIM_THRESHOLD_BYTES = 256 * 1024 * 1024


def keep_freed_memory() -> bool:
    """Set the thresholds for this process; ``False`` where the C library is not glibc."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1 and mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1
