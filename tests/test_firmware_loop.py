"""Firmware in the loop (robots.firmware): the C layer equals the Python law, the compiled policy
picks the same actions as the Python controller step for step, no compiler is one line."""

import numpy as np
import pytest

import pybullet  # noqa: E402,F401  (declared in the physics extra)

from pssim.config.safety import SafetyConfig
from pssim.export import c_header, export_policy, integer_thresholds
from pssim.policy import load_policy
from pssim.rollout import PSController, rollout
from pssim.safety import avoid_int
from robots import firmware as fwmod
from robots.firmware import FirmwareController, FirmwareError, ShadowController, compile_firmware
from robots.safety import SafePyBulletWorld, robot_geometry
from robots.spec import inspect_urdf, resolve_robot
from robots.world import robot_scenario

pytestmark = pytest.mark.skipif(fwmod.c_compiler() is None, reason="no C compiler")


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    pol = load_policy(None)
    d = tmp_path_factory.mktemp("fw")
    export_policy(pol, "c", d)
    spec = inspect_urdf(resolve_robot("epuck"), name="epuck")
    geo = robot_geometry(SafetyConfig(enabled=True), spec)
    return pol, d, geo, compile_firmware(d, geo, build_dir=d / "build")


def test_c_layer_is_the_python_law(setup):
    _, _, geo, fw = setup
    rng = np.random.default_rng(7)
    d = rng.integers(0, geo.ints["RANGE_MM"] + 1, size=(20_000, geo.n_sensors))
    d[::3] = geo.ints["RANGE_MM"]  # some with nothing near
    v, om = rng.integers(0, 200, 20_000), rng.integers(-9000, 9000, 20_000)
    for a, b in zip(avoid_int(d, v, om, geo), fw.avoid(d, v, om)):
        assert np.array_equal(a, b)


def test_firmware_picks_the_python_actions_step_for_step(setup):
    pol, _, _, fw = setup
    spec = inspect_urdf(resolve_robot("epuck"), name="epuck")
    sc = robot_scenario(spec, n=10, steps=150)
    w = SafePyBulletWorld(sc, "epuck", safety=SafetyConfig(enabled=True))
    sh = ShadowController(PSController(pol), FirmwareController(fw, pol.k))
    rollout(w, sh, 150, 2)
    w.close()
    r = sh.result()
    assert r["decisions"] == 1500 and r["action_mismatches"] == 0 and r["state_mismatches"] == 0


def test_a_table_shifted_by_one_is_caught(setup, tmp_path):
    pol, _, geo, _ = setup
    T = np.roll(integer_thresholds(pol.H), 1, axis=0)  # each state reads the row of the one before
    (tmp_path / "pssim_policy.h").write_text(c_header(pol, thresholds=T))
    bad = compile_firmware(tmp_path, geo, build_dir=tmp_path / "build")
    spec = inspect_urdf(resolve_robot("epuck"), name="epuck")
    sc = robot_scenario(spec, n=10, steps=40)
    w = SafePyBulletWorld(sc, "epuck", safety=SafetyConfig(enabled=True))
    sh = ShadowController(PSController(pol), FirmwareController(bad, pol.k))
    rollout(w, sh, 40, 2)
    w.close()
    assert sh.result()["action_mismatches"] > 0


def test_no_compiler_is_one_line(setup, monkeypatch):
    _, d, geo, _ = setup
    monkeypatch.setattr(fwmod, "c_compiler", lambda: None)
    with pytest.raises(FirmwareError) as exc:
        compile_firmware(d, geo, build_dir=d / "other")
    assert "C compiler" in str(exc.value) and "\n" not in str(exc.value)
