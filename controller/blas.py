"""Limit the BLAS thread pools of numpy and scipy at run time.

The design works on small matrices (18 × 18 for two robots) thousands of times per evaluation; a multi-threaded
OpenBLAS spends more time waking its threads than multiplying (measured 4× slower on 2 cores). The environment
variable OPENBLAS_NUM_THREADS only acts before numpy is first imported, so the command-line tools call
:func:`limit_blas_threads` instead. It finds the OpenBLAS builds already loaded in the process (numpy and scipy ship
their own) and calls their ``*_set_num_threads`` entry points through ctypes; where that is not possible (another BLAS,
another OS) it does nothing and says so in its return value.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

_SETTERS = (
    "scipy_openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads",
    "openblas_set_num_threads64_",
    "openblas_set_num_threads",
)


def _loaded_openblas() -> list[str]:
    maps = Path("/proc/self/maps")
    if not maps.exists():
        return []
    libs = {line.split()[-1] for line in maps.read_text().splitlines() if "openblas" in line.lower()}
    return sorted(p for p in libs if p.startswith("/") and ".so" in p)


def limit_blas_threads(n_threads: int = 1) -> int:
    """Set every loaded OpenBLAS to ``n_threads`` threads; return how many libraries were changed (0: no effect)."""
    import numpy  # noqa: F401  (make sure numpy's and scipy's BLAS are loaded before we look for them)
    import scipy.linalg  # noqa: F401

    changed = 0
    for path in _loaded_openblas():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter(ctypes.c_int(int(n_threads)))
                changed += 1
                break
    return changed
