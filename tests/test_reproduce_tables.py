"""``pssim reproduce tables`` (issue 21, item 2): the mirror-symmetric rule tables, their
distance to a learned policy, and the staged search at a tiny scale (N = 12, 200 steps)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from evaluation.reproduce.objective import objective
from evaluation.reproduce.rule_tables import (TableSearchError, full_actions, load_tables, nearest_table,
                                              symmetric_table, table_distance)
from evaluation.reproduce.tables import TableSearchSettings, run_table_search
from pssim.cli.reproduce_tables import add_parser, cmd_tables
from pssim.policy import Policy

TINY = dict(N=12, steps=200, screen_steps=200, seeds=1, screen_seeds=1)


def search(out, score_fn=None, resume=False, force=False, **settings):
    """``run_table_search`` at the tiny scale, one process, no progress bars."""
    return run_table_search(out, TableSearchSettings(**{**TINY, **settings}), workers=1, progress=False,
                            resume=resume, force=force, score_fn=score_fn)


@pytest.mark.parametrize("spread", ["uniform", "neighbours"])
@pytest.mark.parametrize("eps", [0.0, 0.01, 0.05])
def test_a_symmetric_table_is_its_own_mirror_and_a_valid_h(spread, eps):
    rng = np.random.default_rng(3)
    for _ in range(20):
        a4 = [int(x) for x in rng.integers(0, 15, size=4)]
        P = symmetric_table(a4, 15, eps=eps, spread=spread)
        assert P.shape == (9, 15)
        for s in range(9):  # state s <-> 8 - s, action a <-> m - 1 - a, exactly
            assert np.array_equal(P[8 - s], P[s, ::-1])
        assert np.allclose(P.sum(axis=1), 1.0) and np.all(P > 0)
        assert list(P.argmax(axis=1)) == full_actions(a4, 15)
        Policy(P)  # positive, finite: a valid H


def test_state_4_goes_straight_and_the_mirrors_turn_the_other_way():
    P = symmetric_table([0, 3, 9, 5], 15)
    acts = list(P.argmax(axis=1))
    assert acts[4] == 7  # neighbours and target aligned: straight
    assert acts == [0, 3, 9, 5, 7, 9, 5, 11, 14]  # 8 - s takes 14 - a: the paper's 9 / 5 in states 2 / 6
    assert P[2, 9] == pytest.approx(1.0) and P[6, 5] == pytest.approx(1.0)
    assert symmetric_table([0, 3, 9, 5], 5 + 2 * 5).shape == (9, 15)
    assert list(symmetric_table([0, 1, 2, 3], 5).argmax(axis=1))[4] == 2


def test_eps_spreads_as_documented():
    P = symmetric_table([0, 3, 9, 5], 15, eps=0.05)  # uniform over all m actions
    assert P[2, 9] == pytest.approx(0.95 + 0.05 / 15)
    assert P[2, 0] == pytest.approx(0.05 / 15)
    Q = symmetric_table([0, 3, 9, 5], 15, eps=0.05, spread="neighbours")
    assert Q[2, 9] == pytest.approx(0.95) and Q[2, 8] == pytest.approx(0.025) and Q[2, 10] == pytest.approx(0.025)
    assert Q[0, 0] == pytest.approx(0.95) and Q[0, 1] == pytest.approx(0.05)  # an edge action: one neighbour
    assert Q[8, 14] == pytest.approx(0.95) and Q[8, 13] == pytest.approx(0.05)
    for bad in ([0, 3, 9], [0, 3, 9, 15], [0, 3, 9, -1]):
        with pytest.raises(TableSearchError):
            symmetric_table(bad, 15)
    with pytest.raises(TableSearchError):
        symmetric_table([0, 3, 9, 5], 14)
    with pytest.raises(TableSearchError):
        symmetric_table([0, 3, 9, 5], 15, eps=1.0)


def test_the_distance_is_zero_to_itself_and_positive_otherwise():
    a = symmetric_table([0, 3, 9, 5], 15)
    assert table_distance(a, a) == 0.0
    assert table_distance(Policy(a), [0, 3, 9, 5]) == 0.0  # a Policy, and a table given by its 4 actions
    assert table_distance(a * 7.0, a) == pytest.approx(0.0, abs=1e-15)  # an H is normalised first
    b = symmetric_table([0, 3, 9, 6], 15)  # states 3 and 5 differ completely: 2 of 9 rows
    assert table_distance(a, b) == pytest.approx(2 / 9, rel=1e-6)
    assert table_distance(a, b) == table_distance(b, a)
    assert table_distance(a, symmetric_table([0, 3, 9, 5], 15, eps=0.05)) > 0
    u = np.ones((9, 15))
    assert 0 < table_distance(u, a) <= 1.0
    with pytest.raises(TableSearchError):
        table_distance(a, np.ones((9, 5)))


def test_nearest_table_finds_the_table_a_noisy_learned_policy_came_from():
    rng = np.random.default_rng(0)
    tables = [("a", symmetric_table([0, 3, 9, 5], 15)), ("b", symmetric_table([3, 6, 7, 5], 15)),
              ("c", symmetric_table([5, 8, 10, 4], 15))]
    learned = Policy(symmetric_table([3, 6, 7, 5], 15) * 20 + rng.random((9, 15)))  # b plus noise
    near = nearest_table(learned, tables)
    assert near["name"] == "b" and near["index"] == 1
    assert near["distance"] == min(near["distances"]) > 0
    assert nearest_table(learned, dict(tables))["name"] == "b"
    assert nearest_table(learned, [t for _, t in tables])["index"] == 1


def test_the_search_finds_a_planted_table(tmp_path):
    """A score that is the L1 distance of a table's actions to a planted table (the rollouts
    still run, their figures are ignored): only the planted table scores 0. With 3 random
    samples out of 50,625 the screen alone almost surely misses it, so the local search must
    walk there and the ranking must put it first. Checked to fail when broken: with the local
    search's move rule inverted (``best["score"] > current[j]["score"]``) the best was a
    screened table, not the planted one, and this test failed."""
    planted = (2, 9, 11, 4)

    def planted_score(figures, table):
        assert set(figures) >= {"polarization_aligned", "elongation_peak"}
        return float(sum(abs(a - b) for a, b in zip(table["actions"], planted))) + 0.1 * table["eps"]

    s = search(tmp_path / "t", samples=3, starts=2, passes=3, finalists=3, eps_values=(0.0, 0.05),
               score_fn=planted_score)
    assert tuple(s["best"][0]["actions4"]) == planted and s["best"][0]["eps"] == 0.0
    assert s["best"][0]["score"] == 0.0
    assert planted not in {tuple(r["actions4"]) for r in s["final"][1:] if r["eps"] == 0.0}
    assert s["budget"]["tables_per_stage"]["screen"] == 3 and s["budget"]["tables_per_stage"]["local"] > 0
    scores = [r["score"] for r in s["final"]]
    assert scores == sorted(scores)
    out = tmp_path / "t"
    for name in ("tables.csv", "tables.json", "tables.md", "best/table_01.json"):
        assert (out / name).is_file()
    pol = Policy.load(out / "best" / "table_01.json")
    assert pol.provenance["actions4"] == list(planted)
    assert table_distance(pol, list(planted)) < 1e-6
    assert load_tables(out)[0][0] == "table_01"
    assert json.loads((out / "tables.json").read_text())["best"][0]["actions4"] == list(planted)
    assert "| 1 " in (out / "tables.md").read_text()
    # resume replays the search from the cache: no rollout runs again, the same answer
    r = search(out, samples=3, starts=2, passes=3, finalists=3, eps_values=(0.0, 0.05), score_fn=planted_score,
               resume=True)
    assert r["budget"]["rollouts_run"] == 0 and r["budget"]["reused_from_resume"] > 0
    assert r["best"][0]["actions4"] == s["best"][0]["actions4"]


def test_the_folder_is_never_overwritten_without_force_and_never_a_users_file(tmp_path):
    kw = dict(samples=2, starts=0, finalists=1, eps_values=(0.0,))
    out = tmp_path / "t"
    search(out, **kw)
    with pytest.raises(TableSearchError, match="not empty"):
        search(out, **kw)
    s = search(out, force=True, **kw)
    assert s["budget"]["tables_per_stage"] == {"screen": 2, "local": 0, "final": 1}
    mine = tmp_path / "user"
    mine.mkdir()
    (mine / "tables.csv").write_text("precious\n")
    with pytest.raises(TableSearchError, match="did not write"):
        search(mine, force=True, **kw)
    assert (mine / "tables.csv").read_text() == "precious\n"
    with pytest.raises(TableSearchError, match="nothing to resume"):
        search(tmp_path / "none", resume=True, **kw)
    with pytest.raises(TableSearchError, match="N = 5"):
        search(tmp_path / "small", **{**kw, "N": 5})


def test_the_command_runs_and_its_options_state_their_defaults(tmp_path, capsys):
    p = argparse.ArgumentParser(prog="pssim reproduce")
    t = add_parser(p.add_subparsers(dest="reproduce_command"))
    for a in t._actions:
        if isinstance(a, argparse._HelpAction):
            continue
        assert (a.help or "").strip(), a.dest
        if a.default not in (None, False):
            assert "default" in a.help.lower(), a.dest
    args = p.parse_args(["tables", "--out", str(tmp_path / "c"), "--n", "12", "--steps", "200", "--seeds", "1",
                         "--screen-seeds", "1", "--samples", "2", "--starts", "0", "--finalists", "1", "--eps", "0",
                         "--workers", "1", "--no-progress", "--json"])
    assert cmd_tables(args) == 0
    res = json.loads(capsys.readouterr().out)
    best = res["best"][0]
    assert best["objective"] == pytest.approx(objective(best["figures"]))
    assert res["budget"]["space"] == 15 ** 4
    with pytest.raises(SystemExit):
        p.parse_args(["tables", "--out", "x", "--m", "14"])


def test_the_search_settings_refuse_a_bad_value_in_one_line():
    for bad, msg in (({"m": 14}, "^m must be odd"), ({"m": 1}, "^m must be an integer >= 3"),
                     ({"eps_values": (1.0,)}, "^eps values"), ({"eps_values": ()}, "^eps values"),
                     ({"spread": "x"}, "^spread must be one of"), ({"starts": -1}, "^starts must be"),
                     ({"N": 1}, "^N must be"), ({"screen_steps": 1}, "^screen_steps must be"),
                     ({"samples": True}, "^samples must be")):
        with pytest.raises(TableSearchError, match=msg):
            TableSearchSettings(**bad)
    s = TableSearchSettings(steps=300, eps_values=[0, 0.5])
    assert s.screen_rollout_steps == 300 and s.eps_values == (0.0, 0.5)
    assert s.screen_seed_list() == [11000, 11001] and s.final_seed_list() == list(range(1000, 1010))
    assert TableSearchSettings(screen_steps=50).screen_rollout_steps == 50
