"""Calling a compiled (numba) kernel past numba's dispatcher: :func:`entry_point`, for the loop's hot calls.

Its own module so that a kernel's module can use it without importing :mod:`sim.impedance.kernels` (which calls the
platform law of :mod:`sim.platform` from its compiled tail).
"""

from __future__ import annotations

import numba


def entry_point(kernel, *args):
    """The compiled function of ``kernel`` for ``args``' types, called without numba's type dispatch (the
    dispatcher types every argument at every call; its cost: docs/speed.md); compiles or loads it if needed. The
    caller must keep passing arguments of the same types."""
    sig = tuple(numba.typeof(a) for a in args)
    if sig not in kernel.overloads:
        kernel.compile(sig)
    return kernel.overloads[sig].entry_point
