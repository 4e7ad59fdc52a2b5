"""One BLAS thread for the command-line tools.

The design and the 1 kHz loop work on small matrices (18 × 18 for two robots, 7 × 7 per arm) thousands of times; a
multi-threaded OpenBLAS spends more time waking its threads than multiplying (measured 4× slower on 2 cores), and
``coopsim paper`` already runs one process per core. ``OPENBLAS_NUM_THREADS`` acts only before numpy is imported,
so the tools call :func:`limit_blas_threads` at start-up. It uses threadpoolctl (the maintained library scikit-learn
uses for this), which knows OpenBLAS, MKL, BLIS and OpenMP on every platform.
"""

from __future__ import annotations

from threadpoolctl import threadpool_info, threadpool_limits


def limit_blas_threads(n_threads: int = 1) -> int:
    """Limit every BLAS loaded in this process to ``n_threads`` threads; return how many libraries it found."""
    import numpy  # noqa: F401  (numpy's and scipy's BLAS must be loaded before they can be limited)
    import scipy.linalg  # noqa: F401

    threadpool_limits(limits=n_threads, user_api="blas")
    return sum(1 for lib in threadpool_info() if lib["user_api"] == "blas")
