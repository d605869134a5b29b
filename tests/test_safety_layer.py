"""The avoidance layer (pssim.safety, robots.safety): pass-through, wheel limits, a staged head-on
pair, the [safety] section, the twin's ray-disc sensors."""

import numpy as np
import pytest

from pssim.config import Config, ConfigError, ScenarioConfig
from pssim.config.safety import SafetyConfig
from pssim.kinematic import KinematicWorld
from pssim.policy import load_policy
from pssim.rollout import rollout
from pssim.safety import (SafeKinematicWorld, avoid_int, ray_disc_readings, resolve_geometry)

EPUCK = dict(robot_name="epuck", radius_m=0.035, wheel_radius_left_m=0.0205, wheel_radius_right_m=0.0205,
             track_m=0.053, max_wheel_speed=6.28)


def geo(**kw):
    return resolve_geometry(SafetyConfig(enabled=True, **kw), **EPUCK)


def test_config_section_only_when_not_default():
    assert "safety" not in Config().to_dict()
    c = Config().replace(safety={"enabled": True, "range_m": 0.05})
    assert Config.from_dict(c.to_dict()).safety == c.safety
    with pytest.raises(ConfigError, match="safety.stop_distance_m"):
        SafetyConfig(act_distance_m=0.02, stop_distance_m=0.03)


def test_layer_never_commands_beyond_the_wheel_limits():
    g = geo()
    rng = np.random.default_rng(0)
    n = 50_000
    d = rng.integers(0, g.ints["RANGE_MM"] + 1, size=(n, g.n_sensors))
    v = rng.integers(0, 200, n)
    om = rng.integers(-20_000, 20_000, n)
    active, wl, wr = avoid_int(d, v, om, g)
    assert active.any() and (~active).any()
    limit = 1000 * g.max_wheel_speed
    assert np.abs(wl).max() <= limit and np.abs(wr).max() <= limit


def test_layer_slows_and_turns_away():
    g = geo()
    far = np.full((1, 8), g.ints["RANGE_MM"])
    left = far.copy(); left[0, 7] = 20  # ps7 (17 degrees left) sees something at 2 cm
    a, wl, wr = avoid_int(np.vstack([far, left]), np.array([100, 100]), np.array([0, 0]), g)
    assert list(a) == [False, True]
    assert wl[0] == wr[0]  # straight on, untouched
    assert wr[1] < wl[1]  # turns right, away from the left
    assert (wl[1] + wr[1]) < (wl[0] + wr[0])  # slower


def twin(n_pos, heads, safety, steps=60):
    sc = ScenarioConfig(N=len(n_pos), R0=1.0, target=(3.0, 3.0), v=0.1, dt=0.1, steps=steps, arrival_radius=0.2,
                        min_separation=0.08)
    return sc


def test_twin_pass_through_is_bit_identical_when_nothing_is_near():
    pol = load_policy(None)
    sc = ScenarioConfig(N=12, R0=3.0, target=(8.0, 8.0), v=0.1, dt=0.1, steps=150, arrival_radius=0.2,
                        min_separation=1.0)
    g = geo()
    a = rollout(KinematicWorld(sc), pol, 150, 3, path="world")
    w = SafeKinematicWorld(sc, g)
    b = rollout(w, pol, 150, 3, path="world")
    assert w.layer.acted == 0
    assert np.array_equal(a.polarization, b.polarization) and np.array_equal(a.centroid_distance, b.centroid_distance)


def test_ray_disc_readings():
    g = geo(noise_m=0.0)
    p = np.array([[0.0, 0.0], [0.1, 0.0]])
    h = np.array([[1.0, 0.0], [-1.0, 0.0]])
    r = ray_disc_readings(p, h, g)
    # ps0/ps7 at 17 degrees see the other disc (0.1 - 2 x 0.035 = 3 cm gap, a bit more off-axis)
    assert 0.03 <= r[0, 0] < 0.045 and abs(r[0, 0] - r[0, 7]) < 1e-12
    assert r[0, 3] == g.range_m  # backwards: nothing


def test_twin_head_on_pair_stops_short_with_the_layer():
    sc = ScenarioConfig(N=2, R0=1.0, target=(3.0, 3.0), v=0.1, dt=0.1, steps=60, arrival_radius=0.2,
                        min_separation=0.08)
    for on in (False, True):
        w = SafeKinematicWorld(sc, geo(noise_m=0.0)) if on else KinematicWorld(sc)
        w.reset(0)
        w._pos = np.array([[-0.3, 0.0], [0.3, 0.0]])
        w._head = np.array([[1.0, 0.0], [-1.0, 0.0]])
        closest = 9.0
        for _ in range(60):
            w.apply_turns(np.zeros(2))
            o = w.step()
            closest = min(closest, float(np.linalg.norm(o.positions[0] - o.positions[1])))
        if on:
            assert closest > 0.07  # two body radii: no contact
        else:
            assert closest < 0.07


import pybullet  # noqa: E402  (declared in the physics extra)


def _staged_pair(on):
    from robots.safety import SafePyBulletWorld
    sc = ScenarioConfig(N=2, R0=1.0, target=(3.0, 3.0), v=0.1, dt=0.1, steps=80, arrival_radius=0.2,
                        min_separation=0.25)
    w = SafePyBulletWorld(sc, "epuck", safety=SafetyConfig(enabled=on))
    w.reset(0)
    w.place_robots([(-0.3, 0.0), (0.3, 0.0)], [0.0, np.pi])
    contact = 0
    closest = 9.0
    for _ in range(60):
        w.apply_turns(np.zeros(2))
        o = w.step()
        contact += bool(w.robot_contacts())
        closest = min(closest, float(np.linalg.norm(o.positions[0] - o.positions[1])))
    w.close()
    return contact, closest


def test_pybullet_head_on_pair_stops_short_with_the_layer_and_collides_without():
    c_off, _ = _staged_pair(False)
    c_on, closest = _staged_pair(True)
    assert c_off > 0
    assert c_on == 0 and closest > 0.0702


def test_pybullet_pass_through_is_bit_identical():
    from robots.safety import SafePyBulletWorld
    from robots.world import PyBulletWorld
    pol = load_policy(None)
    sc = ScenarioConfig(N=12, R0=3.0, target=(6.0, 6.0), v=0.1, dt=0.1, steps=40, arrival_radius=0.2,
                        min_separation=1.0)
    w0 = PyBulletWorld(sc, "epuck")
    a = rollout(w0, pol, 40, 1)
    w0.close()
    w1 = SafePyBulletWorld(sc, "epuck", safety=SafetyConfig(enabled=True))
    b = rollout(w1, pol, 40, 1)
    assert w1.acted == 0 and w1.sensors.casts == 40
    w1.close()
    assert np.array_equal(a.polarization, b.polarization) and np.array_equal(a.path_length, b.path_length)
