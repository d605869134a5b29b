"""The PyBullet world's numba kernels: poses from the bodies' state rows, and the motor targets.

:func:`read_poses` turns the (N, 10) rows PyBullet gives (centre of mass, orientation, linear
velocity) into the root links' positions, headings, speeds and tilt, and says when the physics
blew up; :func:`motor_targets` writes the per-joint wheel targets and lists the robots whose
targets changed (only those get a new motor command). Both are called by
:class:`robots.world.PyBulletWorld` every control step.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["motor_targets", "read_poses"]


@njit(cache=True)
def read_poses(st, lp, lq_inv, rotate, lim_d, lim_v2, pos, head, speeds, up):
    """Poses from the (N, 10) state rows [centre of mass 3, quaternion 4 (x, y, z, w), linear
    velocity 3] of :class:`robots.world.PyBulletWorld`'s bodies.

    The root link's frame is the inertial frame times the inverse local inertial transform
    (lp: local inertial position, lq_inv: the inverse of its rotation, applied when ``rotate``):
    origin = com - R lp. Writes positions (N, 2), unit headings (N, 2: the body x axis in the
    plane), speeds along them (N,) and up (N,: the z component of the body z axis).

    Returns (0, -1) or, on a physics blow-up, (kind, robot): kind 1 = a non-finite value,
    2 = a body beyond ``lim_d`` on some axis, 3 = faster than sqrt(lim_v2); the outputs are
    then incomplete.
    """
    n = st.shape[0]
    for i in range(n):
        for j in range(10):
            if not math.isfinite(st[i, j]):
                return 1, i
    for i in range(n):
        if abs(st[i, 0]) > lim_d or abs(st[i, 1]) > lim_d or abs(st[i, 2]) > lim_d:
            return 2, i
    for i in range(n):
        vx, vy, vz = st[i, 7], st[i, 8], st[i, 9]
        if vx * vx + vy * vy + vz * vz > lim_v2:
            return 3, i
    for i in range(n):
        x, y, z, w = st[i, 3], st[i, 4], st[i, 5], st[i, 6]
        if rotate:  # link frame rotation = inertial rotation * inverse(local inertial rotation)
            x2, y2, z2, w2 = lq_inv[0], lq_inv[1], lq_inv[2], lq_inv[3]
            x, y, z, w = (w * x2 + x * w2 + y * z2 - z * y2, w * y2 - x * z2 + y * w2 + z * x2,
                          w * z2 + x * y2 - y * x2 + z * w2, w * w2 - x * x2 - y * y2 - z * z2)
        # the columns of the rotation matrix: body x, y and z axes
        xa0 = 1 - 2 * (y * y + z * z)
        xa1 = 2 * (x * y + w * z)
        ya0 = 2 * (x * y - w * z)
        ya1 = 1 - 2 * (x * x + z * z)
        za0 = 2 * (x * z + w * y)
        za1 = 2 * (y * z - w * x)
        pos[i, 0] = st[i, 0] - xa0 * lp[0] - ya0 * lp[1] - za0 * lp[2]
        pos[i, 1] = st[i, 1] - xa1 * lp[0] - ya1 * lp[1] - za1 * lp[2]
        up[i] = 1 - 2 * (x * x + y * y)
        norm = math.sqrt(xa0 * xa0 + xa1 * xa1)
        if norm < 1e-12:
            norm = 1.0
        hx = xa0 / norm
        hy = xa1 / norm
        head[i, 0] = hx
        head[i, 1] = hy
        speeds[i] = st[i, 7] * hx + st[i, 8] * hy
    return 0, -1


@njit(cache=True)
def motor_targets(wl, wr, signs, nl, sent, changed):
    """The per-joint motor targets (N, 2 nl): left wheel speeds times the left joints' signs,
    then the right ones, written into ``sent`` (the targets last sent). ``changed`` gets the
    robots whose targets differ bit for bit from the previous ones (NaN: none sent yet);
    returns their count."""
    nch = 0
    for i in range(wl.shape[0]):
        same = True
        for j in range(2 * nl):
            x = (wl[i] if j < nl else wr[i]) * signs[j]
            y = sent[i, j]
            if not (x == y and math.copysign(1.0, x) == math.copysign(1.0, y)):
                same = False
            sent[i, j] = x
        if not same:
            changed[nch] = i
            nch += 1
    return nch
