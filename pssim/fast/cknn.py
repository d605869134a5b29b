"""Loads the fast path's compiled functions (``pssim/fast/_cknn.c``) for the numba loops.

The library is built at install (setup.py) and loaded into LLVM's symbol table here, so that
numba code calls its functions by name (``pssim_knn_brute``, ``pssim_h_update``, ``pssim_reward_all``,
``pssim_percept_all``, ``pssim_bin_states``, ``pssim_pick_all``, ``pssim_act_all`` and each one's ``_f32``
entry: :data:`knn_brute_c`, :data:`h_update_c`, ...); a call by name, unlike a
ctypes pointer, keeps numba's on-disk cache. :func:`set_isa` picks the path (the
tests run each).
"""

from __future__ import annotations

import ctypes
import importlib.util

import llvmlite.binding as llvm
import numpy as np
from numba import types
from numba.extending import intrinsic

from ..errors import PssimError


def _library_path() -> str:
    spec = importlib.util.find_spec("pssim.fast._cknn")
    if spec is None or not spec.origin:
        raise PssimError("pssim's compiled kNN (pssim/fast/_cknn.c) is not built: install pssim again with "
                         "`pip install -e .` (it needs a C compiler)")
    return spec.origin


#: the interface this module declares (pssim_knn_version in _cknn.c)
VERSION = 8


def _check_version(lib) -> None:
    lib.pssim_knn_version.restype = ctypes.c_int64
    built = int(lib.pssim_knn_version())
    if built != VERSION:
        raise PssimError(f"pssim's compiled kNN is out of date (built as version {built}, this code needs {VERSION}): "
                         "install pssim again with `pip install -e .`")


_PATH = _library_path()
_lib = ctypes.CDLL(_PATH)
_check_version(_lib)
llvm.load_library_permanently(_PATH)
_lib.pssim_knn_isa.restype = ctypes.c_int64
_lib.pssim_knn_isa.argtypes = [ctypes.c_int64]
_lib.pssim_knn_ws_size.restype = ctypes.c_int64
_lib.pssim_knn_ws_size.argtypes = [ctypes.c_int64, ctypes.c_int64]

_u64p = ctypes.POINTER(ctypes.c_uint64)
#: int64 pssim_pcg64_fill(st, count, out): numpy's PCG64 doubles (pssim.fast.rng), for Python code
pcg64_fill = _lib.pssim_pcg64_fill
pcg64_fill.restype = ctypes.c_int64
pcg64_fill.argtypes = [_u64p, ctypes.c_int64, ctypes.POINTER(ctypes.c_double)]
#: the same for float32 (numpy's random(dtype=float32))
pcg64_fill_f32 = _lib.pssim_pcg64_fill_f32
pcg64_fill_f32.restype = ctypes.c_int64
pcg64_fill_f32.argtypes = [_u64p, ctypes.c_int64, ctypes.POINTER(ctypes.c_float)]

_f64p = types.CPointer(types.float64)
_i64p = types.CPointer(types.int64)
#: void pssim_knn_brute(n, k, px, py, nbrs, have_prev, ws, nd2, want_d2), for numba code
knn_brute_c = types.ExternalFunction(
    "pssim_knn_brute", types.void(types.int64, types.int64, _f64p, _f64p, _i64p, types.int64, _f64p, _f64p, types.int64))

_f32p = types.CPointer(types.float32)
#: the same on float32 positions (float32 distances; ws and nd2 still double), for numba code
knn_brute_c_f32 = types.ExternalFunction(
    "pssim_knn_brute_f32",
    types.void(types.int64, types.int64, _f32p, _f32p, _i64p, types.int64, _f64p, _f64p, types.int64))

_hup_args = (types.int64, types.int64, types.int64, types.int64)
#: void pssim_h_update(n, P, ns, m, H, G, R, upd, cum, gamma, h_min, div_n, inv_c): the H update
#: (pssim.fast.step.h_update), for numba code
h_update_c = types.ExternalFunction(
    "pssim_h_update", types.void(*_hup_args, _f64p, _f64p, _f64p, _f64p, _f64p, types.float64, types.float64,
                                 types.float64, types.float64))
#: the same on float32 glow, rewards, upd and row sums (the sum over agents in float32); H, gamma and
#: h_min float64 (the H update's additions and the row sums' totals in float64)
h_update_c_f32 = types.ExternalFunction(
    "pssim_h_update_f32", types.void(*_hup_args, _f64p, _f32p, _f32p, _f32p, _f32p, types.float64, types.float64,
                                     types.float32, types.float32))

_i = types.int64
#: void pssim_reward_all(n, px, py, hx, hy, dprev, dotb, R, live, tx, ty, w_d, w_o, step, cos_th, cos_before,
#: sign_dist, cone): the training rewards after a move (pssim.fast.step.reward_all), for numba code
reward_all_c = types.ExternalFunction(
    "pssim_reward_all", types.void(_i, _f64p, _f64p, _f64p, _f64p, _f64p, _f64p, _f64p, _i64p, *(types.float64,) * 6,
                                   _i, _i, _i))
#: the same on float32 state (every operation rounded to float32)
reward_all_c_f32 = types.ExternalFunction(
    "pssim_reward_all_f32", types.void(_i, _f32p, _f32p, _f32p, _f32p, _f32p, _f32p, _f32p, _i64p,
                                       *(types.float32,) * 6, _i, _i, _i))


def _step_fns(suffix: str, f, fp):
    """The four entries of _cknn.c's percept, draw and move section for one float type."""
    percept = types.ExternalFunction(f"pssim_percept_all{suffix}",
                                     types.void(_i, _i, _i64p, fp, fp, fp, fp, f, f, f, _i64p))
    bins = types.ExternalFunction(f"pssim_bin_states{suffix}", types.void(_i, _i, fp, fp, fp, fp, fp, fp, f, _i64p))
    pick = types.ExternalFunction(f"pssim_pick_all{suffix}", types.void(_i, _i, fp, _i64p, fp, _i64p))
    act = types.ExternalFunction(f"pssim_act_all{suffix}",
                                 types.void(_i, _i, _i, _i64p, fp, fp, fp, fp, f, f, f, _i, _i64p, fp, fp, fp, fp,
                                            _i64p, _i64p, _i64p, _i64p, fp, f, _i))
    return percept, bins, pick, act


#: void pssim_percept_all(n, k, nbrs, px, py, hx, hy, tx, ty, cos_th, states): the exact percept
#: (pssim.fast.step.percept_all without noise); pssim_bin_states(n, stride, h0, h1, ux, uy, wx, wy, cos_th,
#: states): the states of perceived vectors (pssim.fast.step.bin_states); pssim_pick_all(n, m, cum, states, U,
#: acts): the action draw (pssim.fast.step.pick_all); pssim_act_all(n, k, m, nbrs, px, py, hx, hy, tx0, ty0,
#: cos_th, do_percept, states, cum, U, cos_a, sin_a, live, acts, scount, acount, dotb, step, cos_before): one
#: step's passes before the reward (pssim.fast.step.act_all); for numba code
percept_all_c, bin_states_c, pick_all_c, act_all_c = _step_fns("", types.float64, _f64p)
#: the same four on float32 state (every operation rounded to float32)
percept_all_c_f32, bin_states_c_f32, pick_all_c_f32, act_all_c_f32 = _step_fns("_f32", types.float32, _f32p)


@intrinsic
def ptr(typingctx, arr):
    """The data pointer of a numba array, for the calls into the C functions above: unlike
    ``arr.ctypes`` it takes no reference (``.ctypes`` increments and decrements the array's
    reference count atomically, a few ns per array and call: 7% of a training step at N = 20 with
    a dozen arrays per step, docs/speed.md). The caller keeps the array alive across the call."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data

    return types.CPointer(arr.dtype)(arr), codegen


def c_entry(arr, f64, f32):
    """(the C entry, its float scalar type) for a numba array type: ``f32`` and np.float32 for
    float32 data, else ``f64`` and np.float64 (the typing-time choice of the dtype overloads in
    pssim.fast.step and pssim.fast.knn)."""
    return (f32, np.float32) if arr.dtype == types.float32 else (f64, np.float64)


#: int64 pssim_knn_ws_size(n, k): doubles of workspace pssim_knn_brute needs
knn_ws_c = types.ExternalFunction("pssim_knn_ws_size", types.int64(types.int64, types.int64))

#: the kernel's paths (_cknn.c's header): "avx2" is SIMD across agents (k <= 12; above, avx2-rank's
#: code), "avx2-rank" the per-agent search bounded by the previous set. float32 positions: "avx2" is
#: SIMD across 8 agents (k <= 12, N <= 256), every other case the portable search
ISA_NAMES = {0: "portable", 1: "avx2-rank", 2: "avx2"}


def set_isa(name: str | None = None) -> str:
    """Use the path ``name`` ("portable", "avx2-rank", "avx2"; None: the best this CPU has, "avx2"
    where it has AVX2) and return the one in use (both AVX2 paths fall back to portable on a CPU
    without it)."""
    want = {None: -1, "portable": 0, "avx2-rank": 1, "avx2": 2}[name]
    return ISA_NAMES[int(_lib.pssim_knn_isa(want))]


def ws_size(n: int, k: int) -> int:
    """Doubles of workspace the compiled kNN needs at n agents and k neighbours."""
    return int(_lib.pssim_knn_ws_size(n, k))
