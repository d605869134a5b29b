import pytest

from pssim.config import AgentConfig, Config, ConfigError, ScenarioConfig, dumps_toml, load_preset, preset_names


def test_paper_preset_matches_model_defaults():
    cfg = load_preset("paper")
    a, s, t = cfg.agent, cfg.scenario, cfg.training
    assert (a.k, a.m, a.dtheta_deg, a.theta_th_deg, a.eta, a.gamma, a.h_min, a.w_d, a.w_o) == (
        7, 15, 5.0, 10.0, 0.5, 1e-4, 1e-3, 0.5, 0.5)
    assert (s.N, s.R0, s.target, s.v, s.steps) == (50, 300.0, (3000.0, 3000.0), 1.0, 10_000)
    assert (t.episodes, t.runs) == (5000, 30)
    assert a.theta_max_deg == 35.0
    assert "paper" in preset_names()


def test_paper_preset_is_the_calibrations_adopted_reading():
    """The preset's agent is model.md's first reading plus the overrides of the reading the
    calibration study adopted (docs/results/calibration/calibration.json), nothing else."""
    import json
    from pathlib import Path

    from evaluation.reproduce.calibrate import FIRST_READING

    cal = json.loads((Path(__file__).resolve().parents[1] / "docs/results/calibration/calibration.json").read_text())
    adopted = next(t for t in cal["readings"] if t["reading"] == cal["adopted"])
    want = AgentConfig(**{**FIRST_READING, **adopted["overrides"]})
    assert load_preset("paper").agent == want
    assert load_preset("quick").agent == want


@pytest.mark.parametrize("kw", [{"m": 14}, {"m": 0}, {"m": -3}, {"k": 0}, {"eta": 0}, {"eta": 1.5},
                                {"gamma": 1.0}, {"h_min": 0}, {"reward_aggregation": "max"}, {"sigma_deg": -1},
                                {"dtheta_deg": 0}, {"m": 41, "dtheta_deg": 10.0}])
def test_invalid_agent(kw):
    with pytest.raises(ConfigError):
        AgentConfig(**kw)


@pytest.mark.parametrize("kw", [{"N": 1}, {"R0": 0}, {"v": -1}, {"steps": 0}, {"target": (1.0,)},
                                {"target": (float("nan"), 0.0)}, {"N": 500, "R0": 1.0, "min_separation": 0.5}])
def test_invalid_scenario(kw):
    with pytest.raises(ConfigError):
        ScenarioConfig(**kw)


def test_k_must_be_below_n():
    with pytest.raises(ConfigError, match="smaller than scenario.N"):
        Config(agent=AgentConfig(k=7), scenario=ScenarioConfig(N=7))


def test_unknown_keys_and_sections_are_errors():
    with pytest.raises(ConfigError, match="unknown key"):
        Config.from_dict({"agent": {"kk": 3}})
    with pytest.raises(ConfigError, match="unknown section"):
        Config.from_dict({"agents": {}})
    with pytest.raises(ConfigError, match="integer"):
        Config.from_dict({"agent": {"m": "15"}})


def test_unknown_preset(tmp_path):
    with pytest.raises(ConfigError, match="unknown preset"):
        load_preset("nope")
    bad = tmp_path / "bad.toml"
    bad.write_text("[agent\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_preset(bad)


def test_toml_round_trip(tmp_path):
    cfg = load_preset("paper").replace(agent={"m": 9}, scenario={"N": 20})
    path = tmp_path / "c.toml"
    path.write_text(dumps_toml(cfg))
    assert load_preset(path) == cfg


def test_frozen():
    cfg = AgentConfig()
    with pytest.raises(Exception):
        cfg.m = 3


def test_sections_round_trip_through_plain_data():
    import json
    import pickle

    cfg = load_preset("validate_epuck")
    for sec in (cfg.agent, cfg.scenario, cfg.training):
        data = json.loads(json.dumps(sec.to_dict()))  # plain data, as it crosses a process boundary
        assert type(sec).from_dict(data) == sec
    assert Config.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    assert pickle.loads(pickle.dumps(cfg)) == cfg
    assert cfg.robot["name"] == "epuck" and cfg.physics["solver_iterations"] == 30
    with pytest.raises(ConfigError, match=r"\[scenario\].*unknown key"):
        ScenarioConfig.from_dict({"NN": 3})


def test_robot_and_physics_tables(tmp_path):
    cfg = load_preset("validate_epuck")
    path = tmp_path / "v.toml"
    path.write_text(dumps_toml(cfg))
    assert load_preset(path) == cfg
    assert "robot" not in load_preset("paper").to_dict()  # absent unless given
    with pytest.raises(ConfigError, match=r"\[robot\]: overrides must be a number"):
        Config.from_dict({"robot": {"overrides": {"track": 0.05}}})
    with pytest.raises(Exception):
        cfg.robot._items = ()
    with pytest.raises(ConfigError, match="unknown section.*robot, physics"):
        Config.from_dict({"robots": {}})
