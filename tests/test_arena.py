"""Arenas (issue 11, item 4; docs/model.md, section 16): walls and obstacles stop agents in the
point-agent world and in PyBullet, dense starts sit at the spacing, bad arenas are one-line
errors (exit 2 on the command line)."""

import subprocess
import sys

import numpy as np
import pytest

from pssim.arena import Arena, hex_lattice
from pssim.config import ArenaConfig, Config, ConfigError, ScenarioConfig
from pssim.kinematic import KinematicWorld
from robots.spec import inspect_urdf, resolve_robot
from robots.world import PyBulletWorld


class Straight:
    """A controller that never turns (m = 1): agents drive along their start headings."""

    m = 1

    def decide(self, obs, act_rng, noise):
        n = obs.n
        return np.zeros(n), np.full(n, 4, dtype=np.int64), np.zeros(n, dtype=np.int64)


def _drive(world, seed, steps, headings=None, positions=None):
    obs = world.reset(seed)
    if headings is not None:
        world._head = np.array(headings, dtype=float)
    if positions is not None:
        world._pos = np.array(positions, dtype=float)
    track = [world.observe().positions]
    for _ in range(steps):
        world.apply_turns(np.zeros(world.n_agents))
        track.append(world.step().positions)
    return np.array(track), obs


SC = ScenarioConfig(N=6, R0=1.0, target=(2.0, 0.0), v=1.0, dt=0.1, steps=100, arrival_radius=0.2)


@pytest.mark.parametrize("wall", ["square", "circle"])
def test_agents_stop_at_the_wall_and_never_cross_it(wall):
    cfg = ArenaConfig(wall=wall, wall_radius_m=3.0, agent_radius_m=0.1)
    world = KinematicWorld(SC, arena=cfg)
    track, _ = _drive(world, 0, 80)  # 8 length units: every agent reaches the wall
    reach = (np.maximum(np.abs(track[..., 0]), np.abs(track[..., 1])) if wall == "square"
             else np.hypot(track[..., 0], track[..., 1]))
    assert reach.max() <= 2.9 + 1e-12  # the wall minus the agent radius
    # every agent got there and stopped there (within the back-off), not short of it
    np.testing.assert_allclose(reach[-1], 2.9, atol=1e-6)
    assert not world.arena.violations(track.reshape(-1, 2)).any()
    # a stopped agent's observed speed is 0 (to the back-off's rounding)
    assert np.all(world.observe().speeds < 1e-9)


def test_without_the_arena_they_would_cross():
    track, _ = _drive(KinematicWorld(SC), 0, 80)
    assert np.hypot(track[-1, :, 0], track[-1, :, 1]).min() > 3.0


def test_an_agent_on_the_wall_heading_inward_moves_freely():
    world = KinematicWorld(SC, arena=ArenaConfig(wall="square", wall_radius_m=3.0))
    track, _ = _drive(world, 0, 3, headings=[[-1.0, 0.0]] * 6, positions=[[3.0, y] for y in np.linspace(-1, 1, 6)])
    np.testing.assert_allclose(track[-1, :, 0], 3.0 - 0.3, atol=1e-12)


def test_a_cylinder_stops_the_agent_heading_at_it_and_lets_the_other_pass():
    cfg = ArenaConfig(cylinder_centers_m=[[1.8, 0.0]], cylinder_radii_m=[0.3], agent_radius_m=0.05)
    sc = ScenarioConfig(N=2, R0=0.5, target=(0.0, 3.0), v=1.0, dt=0.1, steps=40, arrival_radius=0.2)
    world = KinematicWorld(sc, arena=cfg)
    track, _ = _drive(world, 0, 40, headings=[[1.0, 0.0], [1.0, 0.0]], positions=[[0.0, 0.0], [0.0, 0.4]])
    # agent 0 stops 0.35 before the centre; agent 1 passes 0.4 from the centre (clear by 0.05)
    assert track[-1, 0, 0] == pytest.approx(1.8 - 0.35, abs=1e-6)
    assert track[-1, 1, 0] == pytest.approx(4.0)
    d = np.hypot(track[..., 0] - 1.8, track[..., 1])
    assert d.min() >= 0.35 - 1e-9


def test_a_rotated_box_stops_the_agent_at_its_face():
    # a box 0.2 x 1.0 (half sizes 0.1, 0.5) rotated 90 deg: its long side spans x in [1.5, 2.5]
    cfg = ArenaConfig(box_centers_m=[[2.0, 1.0]], box_half_sizes_m=[[0.1, 0.5]], box_yaws_deg=[90.0])
    sc = ScenarioConfig(N=2, R0=0.5, target=(-3.0, 0.0), v=1.0, dt=0.1, steps=40, arrival_radius=0.2)
    world = KinematicWorld(sc, arena=cfg)
    track, _ = _drive(world, 0, 20, headings=[[0.0, 1.0], [0.0, 1.0]], positions=[[2.3, 0.0], [2.7, 0.0]])
    assert track[-1, 0, 1] == pytest.approx(0.9, abs=1e-6)  # the face at y = 1 - 0.1
    assert track[-1, 1, 1] == pytest.approx(2.0)  # beside the box: free
    assert not world.arena.violations(track.reshape(-1, 2)).any()


def test_the_arena_keeps_a_policy_run_legal_and_the_empty_arena_is_todays_world():
    from pssim.policy import load_policy
    from pssim.rollout import rollout
    pol = load_policy()
    sc = ScenarioConfig(N=20, R0=50.0, target=(500.0, 500.0), steps=400)
    cfg = ArenaConfig(wall="circle", wall_radius_m=900.0, cylinder_centers_m=[[250.0, 250.0]],
                      cylinder_radii_m=[60.0], box_centers_m=[[380.0, 200.0]], box_half_sizes_m=[[40.0, 20.0]],
                      agent_radius_m=2.0)
    res = rollout(KinematicWorld(sc, arena=cfg), pol, 400, 1, record_positions_every=1)
    assert not Arena(cfg, sc).violations(res.positions.reshape(-1, 2)).any()
    base = rollout(KinematicWorld(sc), pol, 400, 1)
    empty = rollout(KinematicWorld(sc, arena=ArenaConfig()), pol, 400, 1)
    np.testing.assert_array_equal(base.polarization, empty.polarization)
    assert not np.array_equal(base.polarization, res.polarization)


def test_dense_starts_sit_on_the_lattice_at_the_spacing():
    pts = hex_lattice(37, 0.08)
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    d[np.arange(37), np.arange(37)] = np.inf
    assert d.min() == pytest.approx(0.08, rel=1e-12)
    sc = ScenarioConfig(N=37, R0=0.5, target=(3.0, 3.0), v=0.1, dt=0.1, steps=10, arrival_radius=0.2,
                        min_separation=0.08)
    w = KinematicWorld(sc, arena=ArenaConfig(dense_start=True))
    obs = w.reset(3)
    np.testing.assert_array_equal(obs.positions, pts)
    assert np.hypot(*obs.positions.T).max() <= 0.5
    # headings random, from the world's seed
    assert not np.array_equal(obs.headings, KinematicWorld(sc, arena=ArenaConfig(dense_start=True)).reset(4).headings)
    with pytest.raises(ConfigError, match="arena.dense_start needs scenario.min_separation"):
        Config.from_dict({"arena": {"dense_start": True}})


BAD = [
    ({"wall": "square", "wall_radius_m": 250.0}, "arena.wall_radius_m = 250: the square wall does not enclose the start disc"),
    ({"wall": "circle", "wall_radius_m": 2000.0}, "the target (3000.0, 3000.0) is outside the circle wall"),
    ({"cylinder_centers_m": [[3000.0, 3010.0]], "cylinder_radii_m": [5.0]}, "arena.cylinder_centers_m[0]: the obstacle lies on the target"),
    ({"box_centers_m": [[200.0, 0.0]], "box_half_sizes_m": [[150.0, 10.0]]}, "arena.box_centers_m[0]: the obstacle overlaps the start disc"),
    ({"wall": "hexagon"}, "arena.wall must be one of"),
    ({"cylinder_centers_m": [[900.0, 0.0]], "cylinder_radii_m": []}, "arena.cylinder_radii_m must give one radius per cylinder"),
    ({"box_centers_m": [[900.0, 0.0]], "box_half_sizes_m": [[1.0]]}, "arena.box_half_sizes_m entries must be lists of 2"),
    ({"wall_radius_m": -1.0}, "arena.wall_radius_m must be a finite number >= 0"),
]


@pytest.mark.parametrize("data,msg", BAD)
def test_bad_arenas_are_one_line_errors(data, msg):
    with pytest.raises(ConfigError) as exc:
        Config.from_dict({"arena": data})
    assert msg in str(exc.value) and "\n" not in str(exc.value)


def test_cli_refuses_a_bad_arena_with_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[arena]\ncylinder_centers_m = [[3000.0, 3000.0]]\ncylinder_radii_m = [50.0]\n')
    r = subprocess.run([sys.executable, "-m", "pssim", "evaluate", "--preset", str(bad), "--seeds", "1",
                        "--steps", "10", "--out", str(tmp_path / "out"), "--no-progress"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "the obstacle lies on the target" in lines[0], r.stderr


# -- PyBullet --------------------------------------------------------------------------------------

def test_robots_driving_at_a_wall_do_not_cross_it():
    spec = inspect_urdf(resolve_robot("epuck"))
    rad = spec.footprint_radius
    sc = ScenarioConfig(N=3, R0=0.15, target=(0.2, 0.0), v=0.1, dt=0.1, steps=200, arrival_radius=0.1,
                        min_separation=2.4 * rad)
    cfg = ArenaConfig(wall="square", wall_radius_m=0.4, cylinder_centers_m=[[0.0, -0.3]], cylinder_radii_m=[0.03])
    world = PyBulletWorld(sc, "epuck", arena=cfg, monitors=())
    try:
        obs = world.reset(2)
        assert len(world.arena_ids) == 5  # four wall boxes and the cylinder
        reach = []
        for _ in range(150):  # 15 s at 0.1 m/s: 1.5 m of driving, each robot reaches a wall
            world.apply_turns(np.zeros(3))
            obs = world.step()
            reach.append(np.maximum(np.abs(obs.positions[:, 0]), np.abs(obs.positions[:, 1])))
        reach = np.array(reach)
        # the body's edge never passes the wall's inner face (1 mm of contact penetration allowed)
        assert (reach + rad).max() <= 0.4 + 1e-3
        # and they did drive into it (else the test could not fail): each ends pressed to a wall
        assert (reach[-1] + rad).min() >= 0.4 - 5e-3
        # nobody inside the cylinder
        d = np.hypot(obs.positions[:, 0], obs.positions[:, 1] + 0.3)
        assert d.min() >= 0.03 + rad - 1e-3
    finally:
        world.close()
    # without the wall the same robots leave the square
    world = PyBulletWorld(sc, "epuck", monitors=())
    try:
        world.reset(2)
        for _ in range(150):
            world.apply_turns(np.zeros(3))
            obs = world.step()
        assert np.maximum(np.abs(obs.positions[:, 0]), np.abs(obs.positions[:, 1])).max() > 0.5
    finally:
        world.close()


def test_a_robot_arena_that_does_not_fit_its_body_is_refused():
    sc = ScenarioConfig(N=3, R0=0.15, target=(0.1, 0.0), v=0.1, dt=0.1, steps=20, arrival_radius=0.05,
                        min_separation=0.08)
    # the wall encloses the start disc for points (0.16 >= 0.15) but not for e-pucks (35 mm radius)
    KinematicWorld(sc, arena=ArenaConfig(wall="circle", wall_radius_m=0.16))
    with pytest.raises(ConfigError, match="does not enclose the start disc"):
        PyBulletWorld(sc, "epuck", arena=ArenaConfig(wall="circle", wall_radius_m=0.16), monitors=())
