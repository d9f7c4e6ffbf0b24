"""Large freed arrays go back to the system (twin.memory), so a 1 M-face run's peak is what it
holds, not what its heap kept."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from twin.memory import LARGE, return_large_frees


def _rss() -> int:
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) * 1024 for line in status
                    if line.startswith("VmRSS"))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc")
def test_freed_large_arrays_leave_the_process():
    assert return_large_frees()
    # A 30 MiB block freed would raise glibc's own threshold above the arrays below; a block
    # after them keeps a heap from giving them back at its top.
    big = np.ones(30 * 2**20 // 8)
    del big
    arrays = [np.ones(2 * LARGE // 8) for _ in range(8)]  # 64 MiB, touched
    pin = np.ones(2**20 // 8)
    held = _rss()
    del arrays
    assert held - _rss() > 48 * 2**20
    assert pin.all()
