"""Benchmarks: `python -m bench` runs them all; `python -m bench.bench_<area>` one.

They time what the commands run, so numpy's BLAS gets the commands' thread count (set here,
before any benchmark loads numpy)."""

from __future__ import annotations

from twin.parallel import one_blas_thread

one_blas_thread()
