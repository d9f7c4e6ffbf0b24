"""Benchmarks: `python -m bench` runs them all; `python -m bench.bench_<area>` one.

They time what the commands run, so numpy's BLAS gets the command's thread count (set here,
before any benchmark loads numpy)."""

from __future__ import annotations

import os

from twin.cli import BLAS_THREADS

for _key, _value in BLAS_THREADS.items():
    os.environ.setdefault(_key, _value)
