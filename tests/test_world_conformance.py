"""The shared World conformance check on both worlds."""

import pytest

from pssim.config import ScenarioConfig
from pssim.kinematic import KinematicWorld
from pssim.world_check import WorldCheckError, check_world


def test_kinematic_world_conforms():
    sc = ScenarioConfig(N=6, R0=30.0, target=(100.0, 100.0), steps=10, min_separation=1.0)
    check_world(lambda: KinematicWorld(sc))


@pytest.mark.parametrize("monitors", [None, ()], ids=["own-monitors", "no-monitors"])
def test_pybullet_world_conforms(monitors):
    from robots.spec import load_robot
    from robots.world import PyBulletWorld, robot_scenario

    sc = robot_scenario(load_robot("epuck"), n=4, steps=10)
    check_world(lambda: PyBulletWorld(sc, "epuck", monitors=monitors), steps=4)


def test_checker_catches_a_wrong_turn_sign():
    sc = ScenarioConfig(N=4, R0=30.0, steps=10)

    class Mirrored(KinematicWorld):
        def apply_turns(self, turns):
            super().apply_turns(-turns)

    with pytest.raises(WorldCheckError, match="turned agent"):
        check_world(lambda: Mirrored(sc))
