"""Firmware in the loop: the exported C policy and the avoidance layer in C, compiled at run time
into a shared library (the system C compiler, ctypes), driving the PyBullet robots.

What runs in C, per robot and control period (integers, as on the robot):

- ``pssim_state(theta_n, theta_t)`` and ``pssim_action(state, u32)`` from the ``pssim_policy.h``
  that ``pssim export --format c`` wrote (the percept angles in, float32 as the header takes them;
  ``u32 = floor(u * 2**32)`` of the rollout's uniform draw), the turn ``pssim_turn_mrad[a]``;
- ``pssim_avoid`` from ``pssim_avoid.h`` (written here from the robot's [safety] geometry, the
  transcription of :func:`pssim.safety.avoid_int`): IR readings in mm, speed in mm/s and turn
  rate in mrad/s in, left and right wheel speeds in mrad/s out.

:class:`FirmwareController` is a controller (``m``, ``decide(obs, act_rng, noise)``) that
computes the percept angles in Python and lets the library pick the action;
:class:`FirmwareLayer` is a layer for :class:`robots.safety.SafePyBulletWorld` whose wheel
command is the library's, for every robot, acting or not. :func:`firmware_world` wires both.

Without a C compiler :func:`compile_firmware` raises :class:`FirmwareError` with one line
(exit status 2 on the command line).
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from pssim.errors import PssimError
from pssim.model.percept import knn_indices, neighbour_sum, signed_angle, wrap_angle
from pssim.perception import percept_of
from pssim.safety import SafetyGeometry, quantize_command, quantize_readings

POLICY_HEADER = "pssim_policy.h"
AVOID_HEADER = "pssim_avoid.h"


class FirmwareError(PssimError):
    """No C compiler, a folder without pssim_policy.h, or a compile error (one line)."""


def c_compiler() -> str | None:
    """The system C compiler ($CC, cc, gcc or clang), or None."""
    for name in filter(None, (os.environ.get("CC"), "cc", "gcc", "clang")):
        path = shutil.which(name)
        if path:
            return path
    return None


def avoid_header(geo: SafetyGeometry) -> str:
    """The text of ``pssim_avoid.h``: the avoidance law of :func:`pssim.safety.avoid_int` in C99 integers."""
    g = geo.ints
    s = g["S"]
    L = ["/* pssim_avoid.h: the pssim avoidance layer (pssim.safety.avoid_int), integers only. Generated. */",
         "#ifndef PSSIM_AVOID_H", "#define PSSIM_AVOID_H", "#include <stdint.h>",
         f"#define PSSIM_IR {s}", f"#define PSSIM_RANGE_MM {g['RANGE_MM']}", f"#define PSSIM_ACT_MM {g['ACT_MM']}",
         f"#define PSSIM_STOP_MM {g['STOP_MM']}", f"#define PSSIM_OMAX_MRAD_S {g['OMAX_MRAD_S']}",
         f"#define PSSIM_VW_MM_S {g['VW_MM_S']}", f"#define PSSIM_TRACK_UM {g['TRACK_UM']}LL",
         f"#define PSSIM_RL_UM {g['RL_UM']}LL", f"#define PSSIM_RR_UM {g['RR_UM']}LL",
         f"static const int32_t pssim_ir_cos_pm[PSSIM_IR] = {{{', '.join(map(str, g['COS_PM']))}}};",
         f"static const int32_t pssim_ir_sin_pm[PSSIM_IR] = {{{', '.join(map(str, g['SIN_PM']))}}};",
         """
static inline int64_t pssim_clamp64(int64_t x, int64_t lo, int64_t hi) { return x < lo ? lo : (x > hi ? hi : x); }

/* readings d[PSSIM_IR] mm, v mm/s, om mrad/s -> wheel speeds mrad/s; returns 1 when it acted */
static inline int pssim_avoid(const int32_t *d, int32_t v_in, int32_t om_in, int32_t *wl, int32_t *wr)
{
    int64_t v = v_in < 0 ? 0 : v_in, om = om_in, rl, rr, half, push = 0, wmax = 0, dfront = PSSIM_ACT_MM;
    int active = 0, i;
    const int64_t A = PSSIM_ACT_MM, S = PSSIM_STOP_MM;
    for (i = 0; i < PSSIM_IR; ++i) {
        if (pssim_ir_cos_pm[i] >= %d && d[i] < dfront) dfront = d[i];
        if (pssim_ir_cos_pm[i] >= %d && d[i] < A) {
            int64_t w = A - d[i];
            active = 1;
            push += w * pssim_ir_sin_pm[i];
            if (w > wmax) wmax = w;
        }
    }
    if (!active) {
        int64_t peak;
        half = om * PSSIM_TRACK_UM / 2000000;
        rl = v - half; rr = v + half;
        peak = (rl < 0 ? -rl : rl) > (rr < 0 ? -rr : rr) ? (rl < 0 ? -rl : rl) : (rr < 0 ? -rr : rr);
        if (peak > PSSIM_VW_MM_S) { rl = rl * PSSIM_VW_MM_S / peak; rr = rr * PSSIM_VW_MM_S / peak; }
    } else {
        int64_t k = pssim_clamp64((dfront - S) * 1000 / (A - S), 0, 1000);
        int64_t v1 = v * k / 1000, away, c, om1, lim;
        if (v1 > PSSIM_VW_MM_S) v1 = PSSIM_VW_MM_S;
        away = push > 0 ? -PSSIM_OMAX_MRAD_S : (push < 0 ? PSSIM_OMAX_MRAD_S : (dfront < A ? -PSSIM_OMAX_MRAD_S : 0));
        c = pssim_clamp64(wmax * 1000 / (A - S), 0, 1000);
        om1 = (om * (1000 - c) + away * c) / 1000;
        lim = 2000000LL * (PSSIM_VW_MM_S - v1 > 0 ? PSSIM_VW_MM_S - v1 : 0) / PSSIM_TRACK_UM;
        om1 = pssim_clamp64(om1, -lim, lim);
        half = om1 * PSSIM_TRACK_UM / 2000000;
        rl = v1 - half; rr = v1 + half;
    }
    *wl = (int32_t)(rl * 1000000 / PSSIM_RL_UM);
    *wr = (int32_t)(rr * 1000000 / PSSIM_RR_UM);
    return active;
}
#endif
""" % (500, -100)]
    return "\n".join(L) + "\n"


_GLUE = r"""
#include "pssim_policy.h"
#include "pssim_avoid.h"
/* batch entry points for ctypes: one call per control period for all robots */
void pssim_fw_decide(int n, const float *tn, const float *tt, const uint32_t *u, int32_t *state, int32_t *action,
                     int32_t *turn_mrad)
{
    int i;
    for (i = 0; i < n; ++i) {
        state[i] = pssim_state(tn[i], tt[i]);
        action[i] = pssim_action(state[i], u[i]);
        turn_mrad[i] = pssim_turn_mrad[action[i]];
    }
}
void pssim_fw_avoid(int n, const int32_t *d, const int32_t *v, const int32_t *om, int32_t *wl, int32_t *wr,
                    int32_t *active)
{
    int i;
    for (i = 0; i < n; ++i) active[i] = pssim_avoid(d + (long)i * PSSIM_IR, v[i], om[i], wl + i, wr + i);
}
int pssim_fw_m(void) { return PSSIM_M; }
int pssim_fw_ir(void) { return PSSIM_IR; }
"""


class Firmware:
    """The compiled library (``lib``) with numpy wrappers :meth:`decide` and :meth:`avoid`."""

    def __init__(self, lib_path: Path, geo: SafetyGeometry, build_dir: Path):
        self.path, self.geo, self.build_dir = lib_path, geo, build_dir
        self.lib = ctypes.CDLL(str(lib_path))
        i32p = np.ctypeslib.ndpointer(np.int32, flags="C_CONTIGUOUS")
        self.lib.pssim_fw_decide.argtypes = [ctypes.c_int, np.ctypeslib.ndpointer(np.float32, flags="C_CONTIGUOUS"),
                                             np.ctypeslib.ndpointer(np.float32, flags="C_CONTIGUOUS"),
                                             np.ctypeslib.ndpointer(np.uint32, flags="C_CONTIGUOUS"), i32p, i32p, i32p]
        self.lib.pssim_fw_avoid.argtypes = [ctypes.c_int, i32p, i32p, i32p, i32p, i32p, i32p]
        self.m = int(self.lib.pssim_fw_m())
        if int(self.lib.pssim_fw_ir()) != geo.n_sensors:
            raise FirmwareError(f"firmware has {self.lib.pssim_fw_ir()} IR sensors, the robot {geo.n_sensors}")

    def decide(self, theta_n: np.ndarray, theta_t: np.ndarray, u32: np.ndarray):
        n = theta_n.shape[0]
        st, ac, tm = (np.empty(n, dtype=np.int32) for _ in range(3))
        self.lib.pssim_fw_decide(n, np.ascontiguousarray(theta_n, dtype=np.float32),
                                 np.ascontiguousarray(theta_t, dtype=np.float32),
                                 np.ascontiguousarray(u32, dtype=np.uint32), st, ac, tm)
        return st.astype(np.int64), ac.astype(np.int64), tm.astype(np.int64)

    def avoid(self, d_mm: np.ndarray, v_mm: np.ndarray, om_mrad: np.ndarray):
        n = d_mm.shape[0]
        wl, wr, act = (np.empty(n, dtype=np.int32) for _ in range(3))
        self.lib.pssim_fw_avoid(n, np.ascontiguousarray(d_mm, dtype=np.int32),
                                np.ascontiguousarray(v_mm, dtype=np.int32),
                                np.ascontiguousarray(om_mrad, dtype=np.int32), wl, wr, act)
        return act.astype(bool), wl.astype(np.int64), wr.astype(np.int64)


def compile_firmware(firmware_dir: str | Path, geo: SafetyGeometry, build_dir: str | Path | None = None) -> Firmware:
    """Compile ``firmware_dir/pssim_policy.h`` (what ``pssim export --format c`` wrote) with the
    avoidance layer of ``geo`` into a shared library and load it."""
    src = Path(firmware_dir) / POLICY_HEADER
    if not src.is_file():
        raise FirmwareError(f"{firmware_dir}: no {POLICY_HEADER} (write it with `pssim export POLICY --format c --out DIR`)")
    cc = c_compiler()
    if cc is None:
        raise FirmwareError("firmware in the loop needs a C compiler (cc, gcc or clang, or $CC): none found")
    text = src.read_text(encoding="utf-8") + avoid_header(geo) + _GLUE
    tag = hashlib.sha256(text.encode()).hexdigest()[:16]
    out = Path(build_dir) if build_dir is not None else Path(tempfile.gettempdir()) / f"pssim_fw_{os.getuid()}"
    out.mkdir(parents=True, exist_ok=True)
    lib = out / f"pssim_fw_{tag}.so"
    if not lib.exists():
        work = Path(tempfile.mkdtemp(dir=out))
        shutil.copy(src, work / POLICY_HEADER)
        (work / AVOID_HEADER).write_text(avoid_header(geo), encoding="utf-8")
        (work / "pssim_fw.c").write_text(_GLUE, encoding="utf-8")
        tmp = work / "lib.so"
        res = subprocess.run([cc, "-std=c99", "-O2", "-shared", "-fPIC", "-Wall", "-Werror", "-o", str(tmp),
                              str(work / "pssim_fw.c")], capture_output=True, text=True, cwd=work)
        if res.returncode != 0:
            first = (res.stderr.strip().splitlines() or ["(no message)"])[0]
            raise FirmwareError(f"compiling the firmware failed: {first}")
        os.replace(tmp, lib)
        shutil.rmtree(work, ignore_errors=True)
    return Firmware(lib, geo, out)


def percept_angles(obs, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(theta_n, theta_t), radians in (-pi, pi], of every agent (the exact percept: the k nearest
    neighbours' heading sum, the target; or the world's perception model's vectors)."""
    pc = percept_of(obs, k)
    h = np.asarray(obs.headings, dtype=np.float64)
    if pc is not None:
        h, u, w = pc.heading, pc.neighbour, pc.target
    else:
        p = np.asarray(obs.positions, dtype=np.float64)
        u = neighbour_sum(h, knn_indices(p, k))
        w = np.asarray(obs.target, dtype=np.float64)[None, :] - p
    return signed_angle(h, u), signed_angle(h, w)


class FirmwareController:
    """A controller whose actions the compiled policy picks: ``decide(obs, act_rng, noise)``
    draws ``u = act_rng.random(N)`` (the same stream as :class:`pssim.rollout.PSController`),
    passes ``floor(u * 2**32)`` and the float32 percept angles (noise added and wrapped) to C,
    and returns the turns ``pssim_turn_mrad[a] / 1000``."""

    def __init__(self, firmware: Firmware, k: int):
        self.fw, self.k, self.m = firmware, int(k), firmware.m

    def decide(self, obs, act_rng, noise):
        tn, tt = percept_angles(obs, self.k)
        u = act_rng.random(obs.n)
        if noise is not None:
            tn, tt = wrap_angle(tn + noise[:, 0]), wrap_angle(tt + noise[:, 1])
        u32 = np.minimum(np.floor(u * 2.0**32), 2.0**32 - 1).astype(np.uint32)
        states, actions, turn_mrad = self.fw.decide(tn, tt, u32)
        return turn_mrad.astype(np.float64) / 1000.0, states, actions

    def describe(self) -> dict:
        return {"controller": "firmware", "library": str(self.fw.path)}


class FirmwareLayer:
    """The avoidance layer in C for :class:`robots.safety.SafePyBulletWorld`: every robot's wheel
    command is the library's (integer mrad/s), sent as the speed and turn that give it."""

    name = "firmware"

    def __init__(self, firmware: Firmware, dt: float):
        self.fw, self.geo, self.dt = firmware, firmware.geo, float(dt)
        self.acted = 0
        self.wheels: tuple[np.ndarray, np.ndarray] | None = None

    def command(self, readings_m, v_m_s, turns):
        d = quantize_readings(readings_m, self.geo)
        v_mm, om = quantize_command(v_m_s, turns, self.dt)
        active, wl, wr = self.fw.avoid(d, v_mm, om)
        self.wheels = (wl, wr)
        self.acted += int(active.sum())
        a = wl.astype(np.float64) * 1e-3 * self.geo.wheel_radius_left_m
        b = wr.astype(np.float64) * 1e-3 * self.geo.wheel_radius_right_m
        return 0.5 * (a + b), (b - a) / self.geo.track_m * self.dt, active


__all__ = ["Firmware", "FirmwareController", "FirmwareLayer", "FirmwareError", "compile_firmware", "avoid_header",
           "c_compiler", "percept_angles", "ShadowController", "POLICY_HEADER", "AVOID_HEADER"]


class ShadowController:
    """The Python controller drives; the firmware decides on the same observation and the same
    uniform draws alongside (``act_rng``'s state is replayed), and every disagreement is counted:
    ``steps``, ``decisions``, ``action_mismatches``, ``state_mismatches``, ``first_mismatch``."""

    def __init__(self, python_controller, firmware_controller):
        self.py, self.fw = python_controller, firmware_controller
        self.m = python_controller.m
        self.k = getattr(python_controller, "k", None)
        self.steps = self.decisions = self.action_mismatches = self.state_mismatches = 0
        self.first_mismatch: int | None = None

    def decide(self, obs, act_rng, noise):
        state = act_rng.bit_generator.state
        turns, states, actions = self.py.decide(obs, act_rng, noise)
        replay = np.random.Generator(type(act_rng.bit_generator)())
        replay.bit_generator.state = state
        _, fs, fa = self.fw.decide(obs, replay, noise)
        bad_a = int(np.sum(fa != actions))
        self.state_mismatches += int(np.sum(fs != states))
        self.action_mismatches += bad_a
        if bad_a and self.first_mismatch is None:
            self.first_mismatch = int(obs.t)
        self.steps += 1
        self.decisions += int(obs.n)
        return turns, states, actions

    def result(self) -> dict:
        return {"steps": self.steps, "decisions": self.decisions, "action_mismatches": self.action_mismatches,
                "state_mismatches": self.state_mismatches, "first_mismatch": self.first_mismatch}
