import json

import numpy as np
import pytest

from pssim.model import action_turns_deg
from pssim.policy import Policy, PolicyFileError, load_policy, state_name


def test_state_names_match_paper_examples():
    assert state_name(2) == "neighbours right / target left"
    assert state_name(6) == "neighbours left / target right"
    assert state_name(4) == "neighbours aligned / target aligned"


def test_action_angles_and_sign():
    t = action_turns_deg(15, 5.0)
    assert t[7] == 0 and t[0] == -35 and t[14] == 35
    assert t[9] == 10 and t[5] == -10  # the paper's actions 9 (left) and 5 (right)


def test_round_trip_exact(tmp_path):
    rng = np.random.default_rng(3)
    pol = Policy(rng.random((9, 15)) * 1e3 + 1e-3, provenance={"seed": 1})
    path = pol.save(tmp_path / "p.json")
    back = Policy.load(path)
    assert np.array_equal(back.H, pol.H)
    assert back.m == 15 and back.k == 7 and back.provenance == {"seed": 1}
    data = json.loads(path.read_text())
    assert data["format"] == "pssim-policy" and data["version"] == 1
    assert data["states"][2]["name"] == "neighbours right / target left"


def _write(tmp_path, data):
    p = tmp_path / "bad.json"
    p.write_text(data if isinstance(data, str) else json.dumps(data))
    return p


@pytest.mark.parametrize("mutate,match", [
    (lambda d: d.update(H=d["H"][:8]), "9 rows"),
    (lambda d: d["H"][3].pop(), "row 3"),
    (lambda d: d["H"][1].__setitem__(2, -1.0), "not positive"),
    (lambda d: d["H"][1].__setitem__(2, 0.0), "not positive"),
    (lambda d: d["H"][1].__setitem__(2, "x"), "not a number"),
    (lambda d: d.update(format="other"), "not a pssim policy"),
    (lambda d: d.update(version=99), "version"),
    (lambda d: d.update(m=14), "odd"),
    (lambda d: d.pop("k"), "missing field"),
])
def test_bad_files(tmp_path, mutate, match):
    d = Policy.uniform().to_dict()
    mutate(d)
    with pytest.raises(PolicyFileError, match=match):
        Policy.load(_write(tmp_path, d))


def test_non_finite_and_not_json(tmp_path):
    d = Policy.uniform().to_dict()
    text = json.dumps(d).replace("1.0", "NaN", 1)
    with pytest.raises(PolicyFileError, match="not finite"):
        Policy.load(_write(tmp_path, text))
    with pytest.raises(PolicyFileError, match="not valid JSON"):
        Policy.load(_write(tmp_path, "{nope"))
    with pytest.raises(PolicyFileError, match="does not exist"):
        Policy.load(tmp_path / "missing.json")


def test_shipped_default_policy_loads():
    pol = load_policy(None)
    assert pol.H.shape == (9, pol.m)
    prov = pol.provenance
    assert prov["command"] and prov["episodes"] >= 1 and prov["selection"]["rule"]
