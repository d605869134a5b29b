"""Calibration driving: the robots alone in PyBullet, one command per segment, what they did.

:func:`measure_segments` runs :data:`HEADINGS` robots through the same loading and physics path
as a validation (:class:`~robots.world.PyBulletWorld` with a :func:`~robots.world.robot_scenario`,
the world's own drive conversion and motor commands), on a ring :data:`SEPARATION` metres apart
or more, at evenly spaced start headings, with the same commands: the straight run, the spins
and the arcs of :func:`segments`. Each segment starts with a settling time that is not measured.
Per segment and robot it records the wheel joints' rotation (``getJointStates``, so slip
shows), the commanded wheel angle, the heading change, the path of the axle midpoint (the wheel
link frames, on the wheel axis), each wheel's share of the weight and the body's tilt; the
figures come from :func:`robots.calibration_figures.derive`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .calibration_figures import derive, drive_track, plain
from .errors import RobotError
from .physics import PhysicsConfig
from .spec import RobotSpec

__all__ = ["ARC_FRACTIONS", "HEADINGS", "SEPARATION", "measure_segments", "segments"]

#: robots driven at once, at evenly spaced start headings (drift depends on the heading)
HEADINGS = 8

#: arcs at these fractions of the largest feasible turn per control period
ARC_FRACTIONS = (0.25, 0.5, 1.0)

SEPARATION = 40.0  # m between the robots


def segments(spec: RobotSpec, v: float, dt: float, dur: dict[str, float]) -> list[dict[str, Any]]:
    """(name, speed, turn per period) of each segment, in order."""
    b = drive_track(spec)
    spin = 2.0 * v / b * dt  # wheel rims at +/- v
    tmax = spec.max_turn_per_period(v, dt)
    segs = [{"name": "straight", "kind": "straight", "v": v, "turn": 0.0, "seconds": dur["straight_s"]},
            {"name": "spin_left", "kind": "spin", "v": 0.0, "turn": spin, "seconds": dur["spin_s"]},
            {"name": "spin_right", "kind": "spin", "v": 0.0, "turn": -spin, "seconds": dur["spin_s"]}]
    for f in ARC_FRACTIONS:
        for side, sgn in (("left", 1.0), ("right", -1.0)):
            segs.append({"name": f"arc_{int(round(f * 100))}_{side}", "kind": "arc", "fraction": f, "v": v,
                         "turn": sgn * f * tmax, "seconds": dur["arc_s"]})
    return segs


def measure_segments(spec: RobotSpec, physics: PhysicsConfig, v: float, dt: float,
                     dur: dict[str, float]) -> dict[str, Any]:
    """Drive :data:`HEADINGS` robots through :func:`segments` and derive the measured figures
    (:func:`robots.calibration_figures.derive`), with the engine's ``contacts`` and the
    ``wheels``' joint names."""
    from .world import PyBulletWorld, robot_scenario

    n = HEADINGS
    sc = robot_scenario(spec, n, v=v, dt=dt, steps=10 ** 7, R0=5 * SEPARATION, min_separation=0.75 * SEPARATION,
                        target=(10 * SEPARATION, 0.0))
    world = PyBulletWorld(sc, spec, physics, monitors=())
    try:
        world.reset(0)
        if np.shape(world.speed_command) != (n,):
            raise RobotError("robots.world.PyBulletWorld has no per-robot speed command: cannot spin in place")
        _place_on_ring(world, n)
        probe = _Probe(world, n)
        settle = max(0, round(dur["settle_s"] / dt))
        segs = [_drive_segment(world, probe, seg, settle, dt) for seg in segments(spec, v, dt, dur)]
        contacts = world.contacts
    finally:
        world.close()
    out = derive(segs, spec.skid_steer, v, dt)
    out["contacts"] = plain(contacts)
    out["wheels"] = list(spec.left_joints) + list(spec.right_joints)
    return out


def _place_on_ring(world, n: int) -> None:
    """The robots on a circle :data:`SEPARATION` apart or more, at evenly spaced headings (offset
    so that none is axis-aligned: the drift depends on the heading), driving straight."""
    ring = SEPARATION / (2 * math.sin(math.pi / n)) + 1.0
    angles = [2 * math.pi * k / n for k in range(n)]
    world.place_robots([(ring * math.cos(a), ring * math.sin(a)) for a in angles],
                       [a + math.pi / (2 * n) for a in angles])
    world.apply_turns(np.zeros(n))
    world.command = None


class _Probe:
    """What the robots of a world are doing now: axle midpoints, headings, wheel angles, loads."""

    def __init__(self, world, n: int):
        from ._pb import pb  # pybullet only when measuring

        self.pb = pb
        left, right = world.wheel_joints
        self.world, self.n, self.cid, self.nl = world, n, world.client, len(left)
        self.joints = left + right
        self.signs = world.wheel_signs
        self.ground = world.ground_id
        self.wheel_col = {j: w for w, j in enumerate(self.joints)}

    def sample(self):
        """(n, 2) axle midpoints, (n,) headings, (n,) mean left / right wheel angles."""
        pb, n, nl, joints, cid = self.pb, self.n, self.nl, self.joints, self.cid
        mids, heads, phl, phr = np.empty((n, 2)), np.empty(n), np.empty(n), np.empty(n)
        obs = self.world.observe()
        for i, body in enumerate(self.world.body_ids):
            ls = pb.getLinkStates(body, joints, physicsClientId=cid)
            pts = np.array([s[4][:2] for s in ls])
            mids[i] = 0.5 * (pts[:nl].mean(axis=0) + pts[nl:].mean(axis=0))
            q = np.array([s[0] for s in pb.getJointStates(body, joints, physicsClientId=cid)]) * self.signs
            phl[i], phr[i] = q[:nl].mean(), q[nl:].mean()
            heads[i] = math.atan2(obs.headings[i, 1], obs.headings[i, 0])
        return mids, heads, phl, phr

    def loads(self):
        """(n, wheels) normal force of each wheel on the ground and (n,) that of every link
        (Bullet reports the last sub-step's impulse over the engine's step: only the shares are
        used)."""
        pb = self.pb
        out, tot = np.zeros((self.n, len(self.joints))), np.zeros(self.n)
        for i, body in enumerate(self.world.body_ids):
            for c in pb.getContactPoints(bodyA=body, bodyB=self.ground, physicsClientId=self.cid):
                tot[i] += c[9]
                w = self.wheel_col.get(c[3])
                if w is not None:
                    out[i, w] += c[9]
        return out, tot


def _drive_segment(world, probe: _Probe, seg: dict[str, Any], settle: int, dt: float) -> dict[str, Any]:
    """Command one segment, settle, then drive and record it (one dict of per-robot lists)."""
    n, nl = probe.n, probe.nl
    world.set_speed_command(seg["v"])
    world.apply_turns(np.full(n, seg["turn"]))
    planned_per_period = float(world.command.planned_turn_rad[0])
    cmd = world.wheel_commands  # (n, joints) forward wheel speed commanded, rad/s
    cmd_l, cmd_r = cmd[:, :nl].mean(axis=1), cmd[:, nl:].mean(axis=1)
    for _ in range(settle):
        world.step()
    m0, h0, l0, r0 = probe.sample()
    head_unwrapped = h0.copy()
    prev_m, prev_h = m0, h0
    ds = np.zeros(n)
    load_sum, load_tot = np.zeros((n, len(probe.joints))), np.zeros(n)
    up_min = world.up_z.copy()
    periods = max(1, round(seg["seconds"] / dt))
    for _ in range(periods):
        world.step()
        m, h, _, _ = probe.sample()
        wl_, tot_ = probe.loads()
        load_sum += wl_
        load_tot += tot_
        up_min = np.minimum(up_min, world.up_z)
        dh = np.angle(np.exp(1j * (h - prev_h)))
        mid_h = prev_h + 0.5 * dh
        d = m - prev_m
        ds += d[:, 0] * np.cos(mid_h) + d[:, 1] * np.sin(mid_h)
        head_unwrapped += dh
        prev_m, prev_h = m, h
    m1, _, l1, r1 = probe.sample()
    dtheta = head_unwrapped - h0
    disp = m1 - m0
    lateral = -disp[:, 0] * np.sin(h0) + disp[:, 1] * np.cos(h0)
    seconds = periods * dt
    return {**{k: seg[k] for k in ("name", "kind", "v", "turn")}, "fraction": seg.get("fraction"),
            "seconds": seconds, "planned_turn_per_period": planned_per_period,
            "planned_turn": planned_per_period * periods,
            "phi_left": (l1 - l0).tolist(), "phi_right": (r1 - r0).tolist(),
            "cmd_left": (cmd_l * seconds).tolist(), "cmd_right": (cmd_r * seconds).tolist(),
            "wheel_load_share": (load_sum / np.maximum(load_tot, 1e-300)[:, None]).tolist(),
            "up_min": up_min.tolist(),
            "dtheta": dtheta.tolist(), "ds": ds.tolist(), "lateral": lateral.tolist()}
