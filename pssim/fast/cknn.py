"""Loads the compiled brute-force kNN and H update (``pssim/fast/_cknn.c``) for the numba loops.

The library is built at install (setup.py) and loaded into LLVM's symbol table here, so that
numba code calls ``pssim_knn_brute``, ``pssim_knn_brute_f32``, ``pssim_h_update`` and
``pssim_h_update_f32``, ``pssim_reward_all`` and ``pssim_reward_all_f32`` by name (:data:`knn_brute_c`, :data:`knn_brute_c_f32`, :data:`h_update_c`,
:data:`h_update_c_f32`); a call by name, unlike a
ctypes pointer, keeps numba's on-disk cache. :func:`set_isa` picks the path (the
tests run each).
"""

from __future__ import annotations

import ctypes
import importlib.util

import llvmlite.binding as llvm
from numba import types

from ..errors import PssimError


def _library_path() -> str:
    spec = importlib.util.find_spec("pssim.fast._cknn")
    if spec is None or not spec.origin:
        raise PssimError("pssim's compiled kNN (pssim/fast/_cknn.c) is not built: install pssim again with "
                         "`pip install -e .` (it needs a C compiler)")
    return spec.origin


#: the interface this module declares (pssim_knn_version in _cknn.c)
VERSION = 5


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
#: the same on float32 H, glow and rewards (every operation rounded to float32)
h_update_c_f32 = types.ExternalFunction(
    "pssim_h_update_f32", types.void(*_hup_args, _f32p, _f32p, _f32p, _f32p, _f32p, types.float32, types.float32,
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
