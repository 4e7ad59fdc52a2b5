"""The run's random generator drawn from compiled (numba) code: the same stream, the same numbers, in the same order
as the generator's own methods, so that a piece's kernel and the pieces that draw in Python share one generator.

numba accepts a ``numpy.random.Generator`` argument, but it unboxes it at every call through its ``ctypes``
interface, in Python (slower than the rest of a piece's step). Here the generator's bit-generator addresses — its
state and its ``next_*`` functions, fixed for the generator's life — are read once (:func:`read_generator_addresses`)
into a uint64 array; a kernel rebuilds numba's bit generator from them (:func:`bit_generator`) and draws with numba's
own implementation of NumPy's algorithms (:func:`standard_normal`: the ziggurat of ``Generator.standard_normal``;
:func:`uniform`: ``Generator.random``'s double). Kernels taking the array are cached on disk like any other.

The caller keeps the generator alive while a kernel may draw from its addresses (a piece holds it).
"""

from __future__ import annotations

import ctypes

import numba
import numpy as np
from numba.core import cgutils, types
from numba.core.extending import intrinsic
from numba.np.random.distributions import random_standard_normal
from numba.np.random.generator_core import next_double

#: what :func:`read_generator_addresses` holds, in order: the bit generator's state, next_uint64, next_uint32,
#: next_double (numba's bit-generator model reads these four)
ADDRESS_NAMES = ("state", "next_uint64", "next_uint32", "next_double")

_BIT_GENERATOR = types.NumPyRandomBitGeneratorType("bit_generator")


def read_generator_addresses(rng: np.random.Generator) -> np.ndarray:
    """(4,) uint64: the addresses of ``rng``'s bit-generator state and functions (:data:`ADDRESS_NAMES`)."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"read_generator_addresses: expected a numpy.random.Generator; received {type(rng).__name__}")
    c = rng.bit_generator.ctypes
    functions = [ctypes.cast(getattr(c, name), ctypes.c_void_p).value for name in ADDRESS_NAMES[1:]]
    return np.array([c.state_address, *functions], dtype=np.uint64)


@intrinsic
def bit_generator(typingctx, addresses):
    """numba's bit generator (the struct its ``Generator`` methods draw from) from the (4,) ``addresses`` of
    :func:`read_generator_addresses` (uint64, or the same bits as int64: a kernel may keep them in one int64 array
    with its indices)."""
    if not (isinstance(addresses, types.Array) and addresses.dtype in (types.uint64, types.int64)
            and addresses.ndim == 1):
        raise numba.errors.TypingError(f"bit_generator: expected a uint64 or int64 vector; received {addresses}")

    def codegen(context, builder, sig, args):
        arr = context.make_array(sig.args[0])(context, builder, args[0])
        state, next_u64, next_u32, next_dbl = (builder.load(cgutils.gep_inbounds(builder, arr.data, i))
                                               for i in range(4))
        gen = cgutils.create_struct_proxy(_BIT_GENERATOR)(context, builder)
        gen.state_address, gen.state = state, state
        gen.fnptr_next_uint64, gen.fnptr_next_uint32, gen.fnptr_next_double = next_u64, next_u32, next_dbl
        return gen._getvalue()

    return _BIT_GENERATOR(addresses), codegen


@numba.njit(inline="always")
def standard_normal(gen):
    """One N(0, 1) draw from ``gen`` (:func:`bit_generator`): ``Generator.standard_normal()``'s next number."""
    return random_standard_normal(gen)


@numba.njit(inline="always")
def uniform(gen):
    """One U[0, 1) draw from ``gen`` (:func:`bit_generator`): ``Generator.random()``'s next number."""
    return next_double(gen)
