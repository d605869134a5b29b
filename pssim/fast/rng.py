"""numpy's PCG64 uniforms, drawn by the compiled library: the same numbers, faster.

The fused loops draw one uniform per agent and step a chunk of steps at a time
(:mod:`pssim.episode`, :mod:`pssim.rollout`) from a ``numpy.random.Generator`` on PCG64.
:func:`uniforms` gives exactly what ``rng.random(shape, dtype)`` gives and leaves the generator
in the state numpy would (so later draws, by numpy or by this, continue the same stream), from
``pssim_pcg64_fill`` in ``pssim/fast/_cknn.c``: numpy took 6.6 ns per double on this machine
(a call through its bit generator's function pointer per number, one serial 128-bit chain), the C
loop about 1 ns (four chains in flight; docs/speed.md).

Other bit generators, and a build without 128-bit integers, fall back to numpy. The generator's
state is read and written through ``bit_generator.state`` (numpy's public interface); like numpy's
own draws this is not meant for one generator shared by threads.
"""

from __future__ import annotations

import ctypes

import numpy as np

from .cknn import pcg64_fill, pcg64_fill_f32

_u64p = ctypes.POINTER(ctypes.c_uint64)

_M64 = (1 << 64) - 1


def uniforms(rng: np.random.Generator, shape, dtype=np.float64) -> np.ndarray:
    """``rng.random(shape, dtype=dtype)``, bit for bit and with the same final generator state;
    compiled for PCG64 (float64 or float32), numpy's own draw otherwise."""
    dt = np.dtype(dtype)
    bg = rng.bit_generator
    if type(bg) is not np.random.PCG64 or dt not in (np.float64, np.float32):
        return rng.random(shape, dtype=dt)
    out = np.empty(shape, dtype=dt)
    count = out.size
    if count == 0:
        return out
    state = bg.state
    s, inc = state["state"]["state"], state["state"]["inc"]
    st = np.array([s >> 64, s & _M64, inc >> 64, inc & _M64, state["has_uint32"], state["uinteger"]],
                  dtype=np.uint64)
    stp = st.ctypes.data_as(_u64p)
    if dt == np.float64:
        rc = pcg64_fill(stp, count, out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
    else:
        rc = pcg64_fill_f32(stp, count, out.ctypes.data_as(ctypes.POINTER(ctypes.c_float)))
    if rc != 0:  # no 128-bit integers in this build
        return rng.random(shape, dtype=dt)
    state["state"]["state"] = (int(st[0]) << 64) | int(st[1])
    state["has_uint32"] = int(st[4])
    state["uinteger"] = int(st[5])
    bg.state = state
    return out
