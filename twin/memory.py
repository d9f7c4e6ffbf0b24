"""Memory a process gives back: large arrays returned to the system as soon as they are freed.

glibc's malloc serves a block above its mmap threshold (128 KiB at start) with a mapping of its
own, unmapped on free; but each time such a block is freed, it raises the threshold to that
block's size (up to 32 MiB: glibc's manual, "Memory Allocation Tunables", M_MMAP_THRESHOLD). A
large mesh's stages make and free arrays of 8-72 MB one after another, so after the first
few every array of that size comes from the heap, and the heap keeps what is freed wherever a
live block lies above it: measured on `twin simulate` of a 1 M-face STL (mallinfo2), 260 MB
free in the heap at its peak and 370-430 MB after it; the peak was 1.08-1.13 GiB, and with
this 0.89-0.92 GiB (the same report and cloud).

A fixed threshold stops the raising (setting it turns the dynamic adjustment off, same manual):
every block of LARGE bytes or more is its own mapping and goes back to the system when freed,
at the cost of the page faults of touching fresh pages (at 1 M faces 2.2x as many in
`twin simulate`, 1.35x in `twin plan`, within the noise of their 9-12 CPU seconds on a
shared machine; none where no array is that large). Smaller blocks stay in the heap, as
before, and the heap keeps KEPT bytes free at its top.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

LARGE = 4 * 2**20
"""Blocks from this size on are mapped on their own. At the 1 M-face peak 128 KiB and 1 MiB
gave 0.90 and 0.95 GiB for 1.4 and 1.1x the page faults of this, 8 MiB 0.95, 16 MiB 0.99
(the heap's top then trimmed at 128 KiB)."""
KEPT = 32 * 2**20
"""Free bytes the heap keeps at its top: the threshold fixed, the trim threshold is fixed too
(at 128 KiB unless set), and a section of a 1 M-face mesh, whose 4 MB temporaries then went
back to the system and were faulted in again each time, took twice as long (25 -> 13 ms).
8 MiB: 0.01 GiB less at the 1 M-face peak, 1.1x the faults in `twin plan`."""
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # malloc.h


def return_large_frees() -> bool:
    """Have large freed blocks go back to the system from now on (module docstring), in this
    process and the children it forks later; False where the C library is not glibc."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl has no mallopt
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, LARGE) and mallopt(_M_TRIM_THRESHOLD, KEPT))
