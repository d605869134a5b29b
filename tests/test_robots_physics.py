"""PhysicsConfig: frozen, validated, plain-data round trip, one-line errors."""

import dataclasses

import pytest

from pssim.errors import PssimError
from robots.errors import RobotError
from robots.physics import PhysicsConfig


def test_defaults_are_physics_md():
    ph = PhysicsConfig()
    assert ph.timestep == pytest.approx(1 / 240) and ph.solver_iterations == 30
    assert ph.wheel_friction == 1.0 and ph.caster_friction == 0.0 and ph.saturation == "curvature"
    assert ph.tip_angle_deg == 30.0 and ph.stuck_window_periods == 20 and ph.contact_distance == 1e-4


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PhysicsConfig().timestep = 0.01


def test_dict_round_trip():
    ph = PhysicsConfig(timestep=0.005, motor_force=0.02, saturation="clip", stuck_window_periods=7)
    assert PhysicsConfig.from_dict(ph.to_dict()) == ph
    assert PhysicsConfig(**ph.to_dict()) == ph  # what evaluation.validate does with asdict()


def test_old_key_spellings_are_read():
    ph = PhysicsConfig.from_dict({"tip_angle": 20.0, "stuck_window": 5, "blowup_speed": 10.0})
    assert (ph.tip_angle_deg, ph.stuck_window_periods, ph.blowup_speed_factor) == (20.0, 5, 10.0)


@pytest.mark.parametrize("data, message", [
    ({"timstep": 0.01}, "unknown key"),
    ({"timestep": 0.0}, "timestep must be in"),
    ({"timestep": "fast"}, "timestep must be a number"),
    ({"solver_iterations": 2.5}, "solver_iterations must be an integer"),
    ({"solver_iterations": 0}, "solver_iterations must be in"),
    ({"motor_force": -1.0}, "motor_force must be > 0"),
    ({"saturation": "magic"}, "saturation must be one of"),
    ({"collision_filter": "yes"}, "collision_filter must be true or false"),
    ({"tip_angle_deg": 95}, "tip_angle_deg must be in"),
    ({"stuck_window_periods": 0}, "stuck_window_periods must be >= 1"),
    ({"contact_distance": 0.5}, "contact_distance must be in"),
    ({"blowup_speed_factor": 1.0}, "blowup_speed_factor must be > 1"),
])
def test_bad_settings_give_one_line(data, message):
    with pytest.raises(RobotError, match=message) as e:
        PhysicsConfig.from_dict(data)
    assert isinstance(e.value, PssimError) and "\n" not in str(e.value)


def test_from_dict_needs_a_table():
    with pytest.raises(RobotError, match="expected a table"):
        PhysicsConfig.from_dict([("timestep", 0.01)])
