"""CPython's floating-point functions in compiled (numba) code, where numba's own give other last bits:
:func:`python_hypot` (``math.hypot``), so that a kernel replacing plain-Python code keeps its numbers bit for bit."""

from __future__ import annotations

import math

import numba


@numba.njit(cache=True, inline="always")
def _mul(x, y):
    """x y as an unevaluated sum hi + lo (Dekker's product with Veltkamp's split)."""
    t = x * 134217729.0
    xh = t - (t - x)
    xl = x - xh
    t = y * 134217729.0
    yh = t - (t - y)
    yl = y - yh
    p = xh * yh
    q = xh * yl + xl * yh
    z = p + q
    return z, p - z + q + xl * yl


@numba.njit(cache=True)
def python_hypot(x, y):
    """CPython 3.11's ``math.hypot(x, y)``, the same bits (numba's hypot is libm's, which differs from it in the last
    bit for some arguments: tests/test_localisation.py): scaled by a power of two, the squares summed losslessly, one differential correction.
    Subnormal maxima (< 2⁻¹⁰²²) take CPython's fallback."""
    x, y = abs(x), abs(y)
    mx = max(x, y)
    if math.isinf(mx):
        return mx
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if mx == 0.0:
        return mx
    _, e = math.frexp(mx)
    if e < -1023:
        csum, frac = 1.0, 0.0
        for a in (x, y):
            a /= mx
            a = a * a
            old = csum
            csum += a
            frac += (old - csum) + a
        return mx * math.sqrt(csum - 1.0 + frac)
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for a in (x, y):
        hi, lo = _mul(a * scale, a * scale)
        s = csum + hi
        frac2 += (csum - s) + hi
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _mul(-h, h)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    return (h + (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)) / scale
