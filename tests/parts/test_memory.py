"""Large freed arrays go back to the system (twin.memory), so a 1 M-face run's peak is what it
holds, not what its heap kept."""

from __future__ import annotations

import platform
import subprocess
import sys

import pytest

# In a fresh process: a test worker's heap may hold freed blocks from earlier tests, which
# malloc serves from before it maps anything new.
CHECK = """
import numpy as np
from twin.memory import LARGE, return_large_frees

def rss():
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) * 1024 for line in status if line.startswith("VmRSS"))

{setup}
# A 30 MiB block freed would raise glibc's own threshold above the arrays below; a block after
# them keeps the heap from giving them back at its top.
big = np.ones(30 * 2**20 // 8)
del big
arrays = [np.ones(2 * LARGE // 8) for _ in range(8)]  # 64 MiB, touched
pin = np.ones(2**20 // 8)
held = rss()
del arrays
print(held - rss() > 48 * 2**20 and pin.all())
"""


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="glibc's malloc")
@pytest.mark.parametrize(("setup", "returned"), [("assert return_large_frees()", True),
                                                ("", False)], ids=["set", "glibc alone"])
def test_freed_large_arrays_leave_the_process(setup, returned):
    out = subprocess.run([sys.executable, "-c", CHECK.format(setup=setup)], capture_output=True,
                         text=True, check=True).stdout.strip()
    assert out == str(returned)
