"""Proximity sensing in PyBullet and the avoidance layer on the robots (docs/physics.md, section 19).

:class:`ProximitySensors` casts every robot's sensor rays in one ``rayTestBatch`` per update:
from the body edge (the footprint radius) along each sensor direction, at the height of the
robot's centre of mass, out to the range; a reading is the distance to the first thing hit
(another robot, a wall, an obstacle; never the ground or the robot itself), the range when
nothing is. The noise and the hold between updates are :class:`pssim.safety.ReadingNoise`'s,
the same draws as the point-agent twin's.

:class:`SafePyBulletWorld` is :class:`robots.world.PyBulletWorld` with the layer between the
policy's turns and the wheels: every control period it reads the sensors (when due), lets the
layer (:class:`pssim.safety.AvoidanceLayer`, or the compiled C of :mod:`robots.firmware`) map
(readings, speed, turn) to the command, and sends that. Robots the layer does not act on get
the policy's turn and the scenario's speed unchanged, so a run where it never acts is the
plain world's bit for bit. With ``safety.enabled`` false the sensors are not read at all.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from pssim.config.safety import SafetyConfig
from pssim.safety import AvoidanceLayer, ReadingNoise, SafetyGeometry, point_geometry
from pssim.world import Observation

from ._pb import pb
from .world import PyBulletWorld

#: start the rays this far outside the footprint radius (Bullet does not report a ray that
#: starts inside a shape)
RAY_START_GAP_M = 5e-4


_EDGES: dict = {}


def body_edges(spec, angles_rad) -> tuple:
    """Per sensor direction, the distance from the root origin to the robot's collision edge at
    its centre-of-mass height, m (rays cast inward onto the robot alone, in a client of its own;
    cached per file and angles). The footprint radius where no ray meets the body."""
    key = (str(spec.urdf), tuple(round(a, 9) for a in angles_rad))
    if key in _EDGES:
        return _EDGES[key]
    from .prepare import prepare_urdf
    prep = prepare_urdf(spec.urdf)
    cid = pb.connect(pb.DIRECT)
    try:
        flags = pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_USE_IMPLICIT_CYLINDER
        body = pb.loadURDF(str(prep.path), [0, 0, -(spec.contact_z_m or 0.0) + 1e-4], flags=flags, physicsClientId=cid)
        z = pb.getBasePositionAndOrientation(body, physicsClientId=cid)[0][2]
        pb.performCollisionDetection(physicsClientId=cid)  # rays see only shapes the broadphase has placed
        R = spec.footprint_radius + 0.002
        frm = [[R * np.cos(a), R * np.sin(a), z] for a in angles_rad]
        hits = pb.rayTestBatch(frm, [[0.0, 0.0, z]] * len(frm), numThreads=1, physicsClientId=cid)
        edges = tuple(float(min(spec.footprint_radius, R * (1.0 - h[2]))) if h[0] == body else
                      float(spec.footprint_radius) for h in hits)
    finally:
        pb.disconnect(physicsClientId=cid)
        prep.cleanup()
    _EDGES[key] = edges
    return edges


def robot_geometry(safety: SafetyConfig | None, spec) -> SafetyGeometry:
    """The [safety] geometry of a robot (:func:`pssim.safety.resolve_geometry` with its body edges),
    the one both worlds use."""
    geo = point_geometry(safety, spec)
    return point_geometry(safety, spec, body_edges(spec, geo.angles_rad))


class ProximitySensors:
    """Batched ray casts for N robots with one sensor geometry (``geo``)."""

    def __init__(self, world: PyBulletWorld, geo: SafetyGeometry):
        self.world, self.geo = world, geo
        ang = np.asarray(geo.angles_rad, dtype=np.float64)
        self._ca, self._sa = np.cos(ang), np.sin(ang)
        self.z = np.zeros(world.n_agents)
        self.edge = geo.edges  # sensors sit on the body, not on the footprint circle
        self.casts = 0
        self.cast_s = 0.0

    def reset(self) -> None:
        cid = self.world.client
        self.z = np.array([pb.getBasePositionAndOrientation(b, physicsClientId=cid)[0][2]
                           for b in self.world.body_ids])
        self._skip = {self.world.ground_id, -1}

    def read(self, positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """(N, S) readings, metres from the body edge (the range: nothing seen)."""
        t0 = time.perf_counter()
        geo, w = self.geo, self.world
        p, h = positions, headings
        ux = h[:, 0:1] * self._ca[None, :] - h[:, 1:2] * self._sa[None, :]
        uy = h[:, 0:1] * self._sa[None, :] + h[:, 1:2] * self._ca[None, :]
        r0 = self.edge[None, :] + RAY_START_GAP_M
        r1 = self.edge[None, :] + geo.range_m
        n, s = ux.shape
        z = np.repeat(self.z, s)
        frm = np.stack([(p[:, 0:1] + r0 * ux).ravel(), (p[:, 1:2] + r0 * uy).ravel(), z], axis=1)
        to = np.stack([(p[:, 0:1] + r1 * ux).ravel(), (p[:, 1:2] + r1 * uy).ravel(), z], axis=1)
        hits = pb.rayTestBatch(frm.tolist(), to.tolist(), numThreads=1, physicsClientId=w.client)
        out = np.full(n * s, geo.range_m)
        span = np.tile(r1[0] - r0[0], n)
        bodies = w.body_ids
        skip = self._skip
        for j, hit in enumerate(hits):
            obj = hit[0]
            if obj in skip or obj == bodies[j // s]:
                continue
            out[j] = RAY_START_GAP_M + hit[2] * span[j]
        self.casts += 1
        self.cast_s += time.perf_counter() - t0
        return out.reshape(n, s)


class SafePyBulletWorld(PyBulletWorld):
    """:class:`PyBulletWorld` with proximity sensors and the avoidance layer.

    Args (beyond PyBulletWorld's): ``safety``, a :class:`SafetyConfig` (its ``enabled`` turns
    the layer on); ``layer``, an object with ``command(readings, v, turns) -> (v, turns,
    active)`` (default :class:`pssim.safety.AvoidanceLayer`; :class:`robots.firmware.FirmwareLayer`
    is the compiled C).

    Attributes: ``geo`` (:class:`SafetyGeometry`), ``sensors``, ``readings`` ((N, S), m, the
    last), ``layer``, ``acted`` (robot-periods the layer acted in).
    """

    def __init__(self, scenario, robot="epuck", physics=None, *, safety: SafetyConfig | None = None,
                 layer: Any = None, geometry: SafetyGeometry | None = None, **kw):
        super().__init__(scenario, robot, physics, **kw)
        self.safety = safety or SafetyConfig()
        self.geo = robot_geometry(self.safety, self.spec) if geometry is None else geometry
        self.sensors = ProximitySensors(self, self.geo)
        self.layer = layer if layer is not None else AvoidanceLayer(self.geo, scenario.dt)
        self.noise = ReadingNoise(self.geo)
        self.readings = np.full((scenario.N, self.geo.n_sensors), self.geo.range_m)
        self._ready = False
        self._v0 = np.full(scenario.N, float(scenario.v))

    def reset(self, seed) -> Observation:
        self._ready = False
        obs = super().reset(seed)
        if self.geo.enabled:
            self.sensors.reset()
            self.noise.reset(seed)
            self._ready = True
        return obs

    def apply_turns(self, turns: np.ndarray) -> None:
        if not self._ready:
            return super().apply_turns(turns)
        turns = np.asarray(turns, dtype=np.float64)
        if self.noise.due(self.t):
            o = self._obs
            self.readings = self.noise.apply(self.sensors.read(o.positions, o.headings))
        v, t, _active = self.layer.command(self.noise.held, self._v0, turns)
        self.set_speed_command(v)
        super().apply_turns(t)

    @property
    def acted(self) -> int:
        return int(getattr(self.layer, "acted", 0))

    def physics_summary(self) -> dict[str, Any]:
        out = super().physics_summary()
        steps = max(self.t, 1)
        out["safety_acted_share"] = self.acted / (steps * self.n_agents) if self._ready else 0.0
        out["sensor_ms_per_step"] = 1000 * self.sensors.cast_s / max(self.sensors.casts, 1) if self._ready else 0.0
        return out


__all__ = ["ProximitySensors", "SafePyBulletWorld", "RAY_START_GAP_M", "body_edges", "robot_geometry"]
