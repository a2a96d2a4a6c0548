"""Keep the memory a planning process has freed, instead of handing it back to the kernel after every call.

Every planning call allocates its batch's frames afresh: 200 × 11 frames are 108 MB as floats, the slide's 800 × 11
are 432 MB, and the costs take as much again. glibc serves every block over 32 MB with its own mapping and unmaps it
when freed. Mapping fresh pages is cheap on most machines, but in a VM that reports free pages to its host (our
Firecracker VM: ``page_reporting`` on its kernel command line) memory freed for a few seconds goes back to the host,
and touching it again cost ~50 µs a page: 5-10 s of a 50-s slide call. Serving every block from the heap and never
trimming it keeps the pages: the process holds on to its peak memory, which its next call needs again anyway.
"""
from __future__ import annotations

import ctypes
import sys

M_TRIM_THRESHOLD = -1  # glibc's mallopt parameters (malloc.h)
M_MMAP_MAX = -4
TRIM_THRESHOLD_BYTES = 2**31 - 1  # the largest the int parameter takes: free heap above 2 GB is still given back


def keep_freed_memory() -> bool:
    """Serve large blocks from the heap and do not trim it (glibc on Linux; elsewhere nothing to change).
    Returns whether glibc took both settings."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc (e.g. musl has no mallopt)
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_MMAP_MAX, 0)) and bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES))
