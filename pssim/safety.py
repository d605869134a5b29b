"""Proximity sensing and the avoidance layer, the same law in every world (docs/physics.md, section 19).

Between the policy's turn and the wheels sits a layer that sees only the robot's proximity
readings (distances from its body edge along a few fixed directions, as infrared sensors
give them), never the positions of other robots. It acts only when a front or side reading
is inside its distance; otherwise it passes the policy's command on unchanged (bit for bit).
When it acts it slows down (to 0 at the stop distance, by the nearest front reading) and turns
away from what it sees (to the right when it is dead ahead), within the robot's wheel limits.

The law is integer arithmetic, as on a robot (and as the C in :mod:`robots.firmware`): readings
in mm, speed in mm/s, turn rates in mrad/s, wheel speeds in mrad/s, divisions truncated toward
zero. :func:`avoid_int` is that law in numpy; the C is its transcription. Where it acts the
command it sends is those wheel speeds, read back as a forward speed and a turn.

The worlds:

- PyBullet (:class:`robots.safety.SafePyBulletWorld`): readings from batched ray casts
  (``rayTestBatch``) against the other robots' and the arena's collision shapes;
- the point-agent twin (:class:`SafeKinematicWorld`): agents are discs of the robot's footprint
  radius, readings are ray-disc intersections with the same sensor geometry.

Both add the same Gaussian reading noise (a stream of its own, derived from the reset seed) and
hold readings between updates (``period_steps``). Core code: numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import ScenarioConfig
from .config.safety import SafetyConfig
from .errors import PssimError
from .kinematic import KinematicWorld
from .model.motion import move
from .world import Observation, as_seed_sequence

#: the e-puck's eight IR proximity sensors ps0..ps7, degrees from the heading, + = left
#: (GCtronic / Webots e-puck model: ps0 and ps7 flank the nose at 17 degrees, ps2 and ps5 look
#: sideways, ps3 and ps4 backwards at 150 degrees)
EPUCK_ANGLES_DEG = (-17.0, -45.0, -90.0, -150.0, 150.0, 90.0, 45.0, 17.0)
#: the e-puck preset: readings to 7 cm from the body edge (its IR sensors see a robot to about
#: 6-7 cm), a few mm of noise, read every control period
EPUCK_RANGE_M = 0.07
#: a front sensor: within 60 degrees of the heading; a side one: within about 96 degrees
FRONT_COS_PM = 500
USED_COS_PM = -100
#: the stream key of the reading noise (spawned from the reset seed)
NOISE_KEY = 0x5AFE


class SafetyError(PssimError):
    """A [safety] setting that cannot work for this robot or world (one line)."""


@dataclass(frozen=True)
class SafetyGeometry:
    """The resolved sensors and layer constants for one robot (floats and their integer forms).

    ``radius_m`` is the body radius (the footprint radius); wheel figures come from the robot:
    ``wheel_radius_left_m``/``right``, ``track_m`` and ``max_wheel_speed`` (rad/s)."""

    angles_rad: tuple
    range_m: float
    noise_m: float
    period_steps: int
    act_m: float
    stop_m: float
    avoid_turn_rad_s: float
    radius_m: float
    wheel_radius_left_m: float
    wheel_radius_right_m: float
    track_m: float
    max_wheel_speed: float
    enabled: bool = True
    edges_m: tuple = ()  # per sensor, the body edge from the centre (default: radius_m)

    @property
    def edges(self) -> np.ndarray:
        return np.asarray(self.edges_m if self.edges_m else (self.radius_m,) * self.n_sensors, dtype=np.float64)

    def to_dict(self) -> dict:
        return {f: (list(getattr(self, f)) if isinstance(getattr(self, f), tuple) else getattr(self, f))
                for f in self.__dataclass_fields__}

    @classmethod
    def from_dict(cls, d: dict) -> "SafetyGeometry":
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})

    @property
    def n_sensors(self) -> int:
        return len(self.angles_rad)

    # integer constants of the law (what the C header defines)
    @property
    def ints(self) -> dict:
        r_min = min(self.wheel_radius_left_m, self.wheel_radius_right_m)
        return {
            "S": self.n_sensors,
            "RANGE_MM": int(math.floor(self.range_m * 1000)),
            "ACT_MM": int(round(self.act_m * 1000)),
            "STOP_MM": int(round(self.stop_m * 1000)),
            "OMAX_MRAD_S": int(round(self.avoid_turn_rad_s * 1000)),
            "VW_MM_S": int(math.floor(self.max_wheel_speed * r_min * 1000 * (1 - 1e-9))),
            "TRACK_UM": int(round(self.track_m * 1e6)),
            "RL_UM": int(round(self.wheel_radius_left_m * 1e6)),
            "RR_UM": int(round(self.wheel_radius_right_m * 1e6)),
            "COS_PM": [int(round(1000 * math.cos(a))) for a in self.angles_rad],
            "SIN_PM": [int(round(1000 * math.sin(a))) for a in self.angles_rad],
        }

    def describe(self) -> dict:
        return {"enabled": self.enabled, "sensors": self.n_sensors,
                "angles_deg": [round(math.degrees(a), 3) for a in self.angles_rad],
                "range_m": self.range_m, "noise_m": self.noise_m, "period_steps": self.period_steps,
                "act_distance_m": self.act_m, "stop_distance_m": self.stop_m,
                "avoid_turn_deg_s": round(math.degrees(self.avoid_turn_rad_s), 6), "body_radius_m": self.radius_m}

    def line(self) -> str:
        """One line naming the layer, for every report."""
        if not self.enabled:
            return "avoidance layer: off"
        return (f"avoidance layer: on ({self.n_sensors} proximity sensors, range {self.range_m * 100:.3g} cm, "
                f"acts below {self.act_m * 100:.3g} cm, stops at {self.stop_m * 100:.3g} cm, noise "
                f"{self.noise_m * 1000:.3g} mm, read every {self.period_steps} period(s))")


def resolve_geometry(cfg: SafetyConfig | None, *, robot_name: str | None, radius_m: float,
                     wheel_radius_left_m: float, wheel_radius_right_m: float, track_m: float,
                     max_wheel_speed: float, edges_m: tuple = ()) -> SafetyGeometry:
    """The sensors and constants of ``cfg`` for one robot: the e-puck preset on the e-puck (or
    ``sensors = "epuck"``), else a ring of ``count`` sensors with a range of max(7 cm, 0.6 body
    diameters); ``angles_deg``, ``range_m`` and the distances override the preset's."""
    cfg = cfg or SafetyConfig()
    epuck = cfg.sensors == "epuck" or (cfg.sensors == "auto" and (robot_name or "").lower() in ("epuck", "e-puck"))
    if cfg.angles_deg:
        angles = tuple(math.radians(a) for a in cfg.angles_deg)
    elif epuck:
        angles = tuple(math.radians(a) for a in EPUCK_ANGLES_DEG)
    else:
        step = 2 * math.pi / cfg.count
        angles = tuple(math.remainder(step * (i + 0.5), 2 * math.pi) for i in range(cfg.count))
    edges = tuple(float(e) for e in edges_m) if edges_m else ()
    if edges and len(edges) != len(angles):
        raise SafetyError(f"safety: {len(edges)} body edges for {len(angles)} sensors")
    front = [e for e, a in zip(edges, angles) if math.cos(a) * 1000 >= FRONT_COS_PM]
    gap = 2 * max(0.0, radius_m - min(front)) if front else 0.0
    base = EPUCK_RANGE_M if epuck else max(EPUCK_RANGE_M, 1.2 * radius_m)
    rng = cfg.range_m or base + gap
    act = cfg.act_distance_m or 0.7 * base + gap
    stop = cfg.stop_distance_m or 0.2 * base + gap
    if act > rng or stop >= act:
        raise SafetyError(f"safety: need stop < act <= range, got stop {stop:g}, act {act:g}, range {rng:g} m")
    if int(round(act * 1000)) <= int(round(stop * 1000)):
        raise SafetyError("safety: act_distance_m and stop_distance_m must differ by at least 1 mm")
    return SafetyGeometry(angles, float(rng), cfg.noise_m, cfg.period_steps, float(act), float(stop),
                          math.radians(cfg.avoid_turn_deg_s), float(radius_m), float(wheel_radius_left_m),
                          float(wheel_radius_right_m), float(track_m), float(max_wheel_speed), cfg.enabled, edges)


def point_geometry(cfg: SafetyConfig | None, spec_like, edges_m: tuple = ()) -> SafetyGeometry:
    """:func:`resolve_geometry` from anything with a RobotSpec's fields (name, footprint_radius,
    wheel_radius_left_m, wheel_radius_right_m, effective_track_m, max_wheel_speed)."""
    return resolve_geometry(cfg, robot_name=spec_like.name, radius_m=spec_like.footprint_radius,
                            wheel_radius_left_m=spec_like.wheel_radius_left_m,
                            wheel_radius_right_m=spec_like.wheel_radius_right_m,
                            track_m=spec_like.effective_track_m, max_wheel_speed=spec_like.max_wheel_speed,
                            edges_m=edges_m)


# -- the integer law ----------------------------------------------------------------------------
def tdiv(a, b):
    """C's integer division (truncation toward zero), element-wise on int64."""
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    q = np.abs(a) // np.abs(b)
    return np.where((a < 0) != (b < 0), -q, q)


def quantize_readings(readings_m: np.ndarray, geo: SafetyGeometry) -> np.ndarray:
    """(N, S) readings in whole mm, in [0, RANGE_MM] (floor, as an ADC's lookup would give)."""
    r = np.floor(np.asarray(readings_m, dtype=np.float64) * 1000.0)
    return np.clip(r, 0, geo.ints["RANGE_MM"]).astype(np.int64)


def quantize_command(v_m_s: np.ndarray, turn_rad: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(v mm/s, turn rate mrad/s) of a (speed, heading change per period) command, rounded."""
    v = np.rint(np.asarray(v_m_s, dtype=np.float64) * 1000.0).astype(np.int64)
    om = np.rint(np.asarray(turn_rad, dtype=np.float64) / dt * 1000.0).astype(np.int64)
    return v, om


def avoid_int(d_mm: np.ndarray, v_mm: np.ndarray, om_mrad: np.ndarray, geo: SafetyGeometry
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The layer in integers, per robot: (active, left wheel, right wheel), wheels in mrad/s.

    ``d_mm`` (N, S) readings, ``v_mm`` (N,) forward speed mm/s >= 0, ``om_mrad`` (N,) turn
    rate mrad/s. Inactive robots (no front or side reading below ACT_MM) get the command's
    wheel speeds, scaled together so that the faster wheel sits at the limit when it is beyond
    it (pssim's "curvature" saturation); active ones the rule of the module docstring:

        k = clamp((front - STOP) * 1000 / (ACT - STOP), 0, 1000);  v1 = v * k / 1000
        push = sum (ACT - d_i) * sin_i over the sensors that see;   away = -sign(push) * OMAX
        (push = 0 with the front blocked: away = -OMAX, keep right)
        (v1 at most VW, the wheels' rim speed limit)
        c = clamp(max (ACT - d_i) * 1000 / (ACT - STOP), 0, 1000)
        om1 = (om * (1000 - c) + away * c) / 1000, clamped to +-2e6 (VW - v1) / TRACK_UM
        rim = v1 -+ om1 * TRACK_UM / 2e6 (mm/s); wheel = rim * 1e6 / R_UM (mrad/s)
    """
    g = geo.ints
    d = np.asarray(d_mm, dtype=np.int64)
    v = np.maximum(np.asarray(v_mm, dtype=np.int64), 0)
    om = np.asarray(om_mrad, dtype=np.int64)
    cos_pm = np.asarray(g["COS_PM"], dtype=np.int64)
    sin_pm = np.asarray(g["SIN_PM"], dtype=np.int64)
    A, S, VW, B = g["ACT_MM"], g["STOP_MM"], g["VW_MM_S"], g["TRACK_UM"]
    used = cos_pm >= USED_COS_PM
    front = cos_pm >= FRONT_COS_PM
    near = (d < A) & used[None, :]
    active = near.any(axis=1)
    # passive: the command's wheels, saturated together
    half = tdiv(om * B, 2_000_000)
    rl, rr = v - half, v + half
    peak = np.maximum(np.abs(rl), np.abs(rr))
    sat = peak > VW
    safe_peak = np.where(sat, peak, 1)
    rl = np.where(sat, tdiv(rl * VW, safe_peak), rl)
    rr = np.where(sat, tdiv(rr * VW, safe_peak), rr)
    # active
    big = np.int64(1 << 40)
    dfront = np.where(front[None, :], d, big).min(axis=1) if front.any() else np.full(d.shape[0], big)
    dfront = np.minimum(dfront, A)
    k = np.clip(tdiv((dfront - S) * 1000, A - S), 0, 1000)
    v1 = np.minimum(tdiv(v * k, 1000), VW)
    w = np.where(near, A - d, 0)
    push = (w * sin_pm[None, :]).sum(axis=1)
    away = np.where(push > 0, -g["OMAX_MRAD_S"], np.where(push < 0, g["OMAX_MRAD_S"],
                                                            np.where(dfront < A, -g["OMAX_MRAD_S"], 0)))
    c = np.clip(tdiv(w.max(axis=1) * 1000, A - S), 0, 1000)
    om1 = tdiv(om * (1000 - c) + away * c, 1000)
    lim = tdiv(2_000_000 * np.maximum(VW - v1, 0), B)
    om1 = np.clip(om1, -lim, lim)
    half1 = tdiv(om1 * B, 2_000_000)
    rl = np.where(active, v1 - half1, rl)
    rr = np.where(active, v1 + half1, rr)
    wl = tdiv(rl * 1_000_000, g["RL_UM"])
    wr = tdiv(rr * 1_000_000, g["RR_UM"])
    return active, wl, wr


def wheels_to_command(wl_mrad: np.ndarray, wr_mrad: np.ndarray, geo: SafetyGeometry, dt: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(forward speed m/s, heading change per period rad) of wheel speeds in mrad/s (ideal
    kinematics; the PyBullet world's conversion gives these wheel speeds back)."""
    a = np.asarray(wl_mrad, dtype=np.float64) * 1e-3 * geo.wheel_radius_left_m
    b = np.asarray(wr_mrad, dtype=np.float64) * 1e-3 * geo.wheel_radius_right_m
    return 0.5 * (a + b), (b - a) / geo.track_m * dt


class AvoidanceLayer:
    """The Python layer: :meth:`command` maps (readings, speeds, turns) to the command sent.

    Robots it does not act on keep the policy's speed and turn objects' values exactly."""

    name = "python"

    def __init__(self, geo: SafetyGeometry, dt: float):
        self.geo, self.dt = geo, float(dt)
        self.active = np.zeros(0, dtype=bool)
        self.acted = 0  # robot-periods it acted in

    def command(self, readings_m: np.ndarray, v_m_s: np.ndarray, turns: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = quantize_readings(readings_m, self.geo)
        v_mm, om = quantize_command(v_m_s, turns, self.dt)
        active, wl, wr = avoid_int(d, v_mm, om, self.geo)
        v_out = np.array(v_m_s, dtype=np.float64)
        t_out = np.array(turns, dtype=np.float64)
        if active.any():
            v_a, t_a = wheels_to_command(wl[active], wr[active], self.geo, self.dt)
            v_out[active] = v_a
            t_out[active] = t_a
        self.active = active
        self.acted += int(active.sum())
        return v_out, t_out, active


# -- readings in the point world ----------------------------------------------------------------
def ray_disc_readings(positions: np.ndarray, headings: np.ndarray, geo: SafetyGeometry) -> np.ndarray:
    """(N, S) distances from each agent's body edge along its sensors to the nearest other
    agent's disc (radius ``geo.radius_m``), ``geo.range_m`` when none is in range, 0 when the
    sensor starts inside another disc."""
    p = np.asarray(positions, dtype=np.float64)
    h = np.asarray(headings, dtype=np.float64)
    n, R, rng = p.shape[0], geo.radius_m, geo.range_m
    ang = np.asarray(geo.angles_rad, dtype=np.float64)
    ca, sa = np.cos(ang), np.sin(ang)
    # sensor directions (N, S, 2): the heading rotated by each angle
    ux = h[:, 0:1] * ca[None, :] - h[:, 1:2] * sa[None, :]
    uy = h[:, 0:1] * sa[None, :] + h[:, 1:2] * ca[None, :]
    e = geo.edges[None, :]
    ox = p[:, 0:1] + e * ux
    oy = p[:, 1:2] + e * uy
    out = np.full((n, ang.size), rng)
    # only the agents that can be in reach: centre distance <= 2 R + range
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=2)
    reach = (float(geo.edges.max()) + R + rng) ** 2
    for i in range(n):
        js = np.flatnonzero((d2[i] <= reach))
        js = js[js != i]
        if js.size == 0:
            continue
        cx = p[js, 0][None, :] - ox[i][:, None]  # (S, J)
        cy = p[js, 1][None, :] - oy[i][:, None]
        t = cx * ux[i][:, None] + cy * uy[i][:, None]
        c2 = cx * cx + cy * cy
        q2 = c2 - t * t
        inside = c2 <= R * R
        hit = (q2 <= R * R) & (t >= 0)
        th = t - np.sqrt(np.maximum(R * R - q2, 0.0))
        dist = np.where(inside, 0.0, np.where(hit, th, np.inf))
        out[i] = np.minimum(out[i], np.clip(dist.min(axis=1), 0.0, rng))
    return out


class ReadingNoise:
    """The reading noise and hold between updates, the same draws in both worlds: one (N, S)
    normal draw per update from a stream spawned from the reset seed, added to readings that see
    something, clipped to [0, range]."""

    def __init__(self, geo: SafetyGeometry):
        self.geo = geo
        self.rng: np.random.Generator | None = None
        self.held: np.ndarray | None = None

    def reset(self, seed) -> None:
        ss = as_seed_sequence(seed)
        self.rng = np.random.default_rng(np.random.SeedSequence(ss.entropy, spawn_key=tuple(ss.spawn_key) + (NOISE_KEY,)))
        self.held = None

    def due(self, t: int) -> bool:
        return self.held is None or t % self.geo.period_steps == 0

    def apply(self, raw: np.ndarray) -> np.ndarray:
        geo = self.geo
        out = np.array(raw, dtype=np.float64)
        if geo.noise_m > 0:
            z = self.rng.normal(0.0, geo.noise_m, size=out.shape)
            seen = out < geo.range_m
            out = np.where(seen, np.clip(out + z, 0.0, geo.range_m), out)
        self.held = out
        return out


class SafeKinematicWorld(KinematicWorld):
    """The point-agent twin with the avoidance layer: agents are discs of the robot's footprint
    radius with the same sensors (ray-disc readings) and the same integer law; an agent the
    layer acts on moves at the layer's speed (the others exactly as in :class:`KinematicWorld`,
    bit for bit when the layer never acts). Faults and actuation are not combined with it.

    Attributes: ``readings`` (N, S) the last readings, m; ``layer`` the :class:`AvoidanceLayer`.
    """

    def __init__(self, scenario: ScenarioConfig, geo: SafetyGeometry, **kw):
        if kw.get("actuation") is not None and not _default(kw["actuation"]) or \
                kw.get("faults") is not None and not _default(kw["faults"]):
            raise SafetyError("safety: the point-agent twin does not combine the avoidance layer with "
                              "[actuation] or [faults] yet")
        kw.pop("actuation", None)
        kw.pop("faults", None)
        super().__init__(scenario, **kw)
        self.geo = geo
        self.layer = AvoidanceLayer(geo, scenario.dt)
        self.noise = ReadingNoise(geo)
        self.readings = np.full((scenario.N, geo.n_sensors), geo.range_m)
        self._v_cmd: np.ndarray | None = None

    def reset(self, seed) -> Observation:
        self.noise.reset(seed)
        self._v_cmd = None
        return super().reset(seed)

    def apply_turns(self, turns: np.ndarray) -> None:
        turns = np.asarray(turns, dtype=np.float64)
        if not self.geo.enabled:
            return super().apply_turns(turns)
        if self.noise.due(self.t):
            self.readings = self.noise.apply(ray_disc_readings(self._pos, self._head, self.geo))
        v0 = np.full(self.scenario.N, float(self.scenario.v))
        v, t, active = self.layer.command(self.noise.held, v0, turns)
        super().apply_turns(t)
        self._v_cmd = v if active.any() else None

    def step(self) -> Observation:
        if self._v_cmd is None:
            return super().step()
        sc = self.scenario
        steps = self._v_cmd * sc.dt
        _, head = move(self._pos, self._head, self._turns, 0.0)
        if self.arena is not None and self.arena.bounded:
            pos, frac = self.arena.move(self._pos, head * steps[:, None], 1.0)
            moved = frac * steps
        else:
            pos, moved = self._pos + steps[:, None] * head, steps
        self._pos, self._head = pos, head
        self._speeds = moved / sc.dt
        self._turns = np.zeros(sc.N)
        self._v_cmd = None
        self.t += 1
        if self.perception is not None:
            self.perception.observe(self._true())
        return self.observe()


def training_world(scenario: ScenarioConfig, geometry: dict, **kw) -> SafeKinematicWorld:
    """The twin with the layer from plain data, for PS learning with the avoidance layer on
    (:func:`pssim.training.train` with ``world={"factory": "pssim.safety:training_world",
    "kwargs": {"geometry": SafetyGeometry.to_dict()}}``; ``pssim train --robot R --safety on``)."""
    geo = SafetyGeometry.from_dict(geometry)
    if not geo.enabled:
        raise SafetyError("safety: a training world with the avoidance layer needs a geometry with enabled = true")
    return SafeKinematicWorld(scenario, geo, **kw)


def _default(cfg) -> bool:
    return cfg == type(cfg)()


__all__ = ["SafetyGeometry", "SafetyError", "resolve_geometry", "point_geometry", "avoid_int", "tdiv",
           "quantize_readings", "quantize_command", "wheels_to_command", "AvoidanceLayer", "ray_disc_readings",
           "ReadingNoise", "SafeKinematicWorld", "training_world", "EPUCK_ANGLES_DEG", "EPUCK_RANGE_M"]
