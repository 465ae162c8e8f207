"""Process-level settings for running controllers fast.

The controller's matrices are small (tens of rows); OpenBLAS nevertheless
starts worker threads for them, which then spin on the other cores and cost
time (docs/benchmarks.md). Applications (the CLI, benchmarks, batch workers)
call `single_threaded_blas()` once; the library never changes process-wide
settings by itself.
"""

from __future__ import annotations

from threadpoolctl import threadpool_limits


def single_threaded_blas():
    """Limit BLAS to one thread for the rest of the process (or a `with` block)."""
    return threadpool_limits(limits=1, user_api="blas")
