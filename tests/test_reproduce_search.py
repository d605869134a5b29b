"""``pssim reproduce search`` (issue 21): the search recovers a planted reading, resumes its
study, and refuses bad options in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from evaluation.reproduce import objective as obj
from evaluation.reproduce.search import (CandidateSpace, Rung, SearchError, TrialScale, evaluate_reading,
                                         reading_config, reading_key, run_search, suggest)
from evaluation.reproduce.search_report import write_report
from pssim.config import load_preset

RUNGS = (Rung(1, 3, 2), Rung(1, 6, 2))
SMALL = {"N": 10, "train_steps": 150, "eval_steps": 200}
PLANTED = {"episode_end": "first_arrival", "glow": "shared", "eta": 0.3}
OTHERS = [{}, {"reward_baseline": "cone", "after_arrival": "stop"}]


def _base():
    return load_preset("paper").replace(scenario={"R0": 20.0, "target": [60.0, 60.0]})


def test_objective_groups_merge_and_do_not_cap():
    paper = {"polarization_aligned": 0.99, "success_rate": 1.0, "polarization_mean": 0.95,
             "polarization_after_arrival": 0.98, "conflict_miss": 0.0, "entropy": 0.44, "deterministic_rows": 6,
             "elongation_peak": 8.0}
    assert obj.objective(paper) == 0.0
    far = {**paper, "elongation_peak": 1.9}  # 6 below the interval's low end: 3 scale units
    assert obj.group_errors(far)["queue"] == pytest.approx(3.0)
    worse = {**paper, "elongation_peak": 0.0}
    assert obj.group_errors(worse)["queue"] == pytest.approx(7.9 / 2.0)  # no cap at 3
    none = {**paper, "polarization_after_arrival": None}  # nobody arrived: counts as 0, not missing
    assert obj.group_errors(none)["coherence"] == pytest.approx(0.98 / 0.1 / 2)


def test_pareto_front():
    pts = [[1, 1], [0, 2], [2, 0], [2, 2], [1, 1]]
    assert obj.pareto_front(pts) == [0, 1, 2, 4]


def test_reading_config_applies_every_field():
    import optuna

    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))
    for _ in range(20):
        t = study.ask()
        reading = suggest(t)
        cfg = reading_config(_base(), reading, RUNGS[0])
        for k, v in reading.items():
            got = cfg.scenario.arrival_radius if k == "arrival_radius" else getattr(cfg.agent, k)
            assert got == v
        study.tell(t, 0.0)
    assert reading_key({"a": 1, "b": 2}) == reading_key({"b": 2, "a": 1}) != reading_key({"a": 1, "b": 3})


def test_search_recovers_a_planted_reading(tmp_path):
    """Figures measured at reading X (trained on another seed) are the target; among three
    candidates the search must rank X first. X is queued last, so a search that ignored the
    readings (every candidate the same training: a tie) would rank the first candidate first."""
    base = _base()
    top = RUNGS[-1]
    cfg = reading_config(base, PLANTED, top, N=SMALL["N"], steps=SMALL["train_steps"], seed=11)
    planted = evaluate_reading(cfg, tmp_path / "planted", top, eval_steps=SMALL["eval_steps"])
    groups = obj.planted_groups(planted["figures"])
    s = run_search(tmp_path / "s", TrialScale(RUNGS, **SMALL), trials=3, hours=0.5, workers=1, progress=False, base=base,
                   candidates=OTHERS + [PLANTED], groups=groups)
    ranked = [json.loads(r["reading"]) for r in s["best"]]
    assert ranked[0] == PLANTED, s["best"]
    rows = (tmp_path / "s" / "trials.csv").read_text().splitlines()
    assert len(rows) >= 1 + 3  # a header and at least one row per trial
    # resume: the study grows, nothing is retrained from scratch
    s2 = run_search(tmp_path / "s", TrialScale(RUNGS, **SMALL), trials=3, hours=0.5, workers=1, progress=False, base=base,
                    candidates=OTHERS + [PLANTED], groups=groups, resume=True)
    assert s2["coverage"]["trials"] == s["coverage"]["trials"]  # already 3 finished: nothing new


def test_search_refuses_bad_options(tmp_path):
    with pytest.raises(SearchError, match="nothing to resume"):
        run_search(tmp_path / "none", resume=True, progress=False)
    with pytest.raises(SearchError, match="trials"):
        run_search(tmp_path / "x", trials=0, progress=False)
    with pytest.raises(SearchError, match="hours"):
        run_search(tmp_path / "x", hours=float("nan"), progress=False)
    for bad in ({"N": 0}, {"train_steps": 2.5}, {"eval_steps": True}):
        with pytest.raises(SearchError, match=f"^{next(iter(bad))} must be an integer >= 1"):
            TrialScale(**bad)
    with pytest.raises(SearchError, match="^rungs must be"):
        TrialScale(rungs=())
    assert TrialScale(list(RUNGS)).rungs == RUNGS  # kept as a tuple: the scale cannot change under a search
    with pytest.raises(SearchError, match="no study.db"):
        write_report(tmp_path)
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "mine.txt").write_text("user data")
    with pytest.raises(SearchError, match="not empty"):
        run_search(tmp_path / "busy", progress=False)
    assert (tmp_path / "busy" / "mine.txt").read_text() == "user data"


def test_candidate_space_is_picklable():
    import pickle

    sp = CandidateSpace([{"k": 3}])
    assert pickle.loads(pickle.dumps(sp)).readings == [{"k": 3}]


def test_the_pruner_keeps_the_best_third_at_each_rung():
    """Rung r is reported at step 3**r; a trial worse than the best third of its rung stops."""
    import optuna

    from evaluation.reproduce.search import make_pruner

    study = optuna.create_study(pruner=make_pruner())
    decisions = []
    for v in (0.5, 0.4, 0.3, 0.9, 0.2, 0.95):
        t = study.ask()
        t.report(v, 1)
        decisions.append(t.should_prune())
        study.tell(t, state=optuna.trial.TrialState.PRUNED) if decisions[-1] else study.tell(t, v)
    assert decisions == [False, False, False, True, False, True]
    t = study.ask()  # rung 1, reported at step 3: the first there goes on, a worse second one stops
    t.report(0.1, 1)
    t.report(0.1, 3)
    assert not t.should_prune()


def test_holdout_runs_the_held_out_claims_for_the_best_reading(tmp_path):
    from evaluation.reproduce.holdout import run_holdout

    base = _base()
    run_search(tmp_path / "s", TrialScale(RUNGS, **SMALL), trials=2, hours=0.5, workers=1, progress=False, base=base,
               candidates=OTHERS)
    plan = {"evaluation": {"seeds": 2, "first_seed": 1000, "steps": 150}, "noise": {"sigmas": [0, 20]},
            "scale": {"sizes": [10, 20]}}
    s = run_holdout(tmp_path / "s", tmp_path / "h", workers=1, progress=False, plan=plan)
    sections = {c["section"] for c in s["claims"]}
    assert sections == {"noise", "scale"}
    assert all(c["verdict"] in ("reproduced", "not reproduced", "not measured") for c in s["claims"])
    assert (tmp_path / "h" / "holdout.md").read_text().startswith("# Held-out claims")
    assert len(list((tmp_path / "h" / "policies").glob("*.json"))) == RUNGS[-1].runs


def test_report_section_gives_each_central_claim_a_verdict_that_can_fail(tmp_path):
    from evaluation.reproduce.report_search import search_section

    def write(best):
        srch = {"format": "pssim-reproduce-search", "rule": "r", "rungs": [{"runs": 1, "episodes": 2, "seeds": 3}],
                "highest_rung": 0, "coverage": {"trials": {"COMPLETE": 1}, "cpu_hours": 0.1, "episodes": 2},
                "best": [best], "top_rung": [best]}
        (tmp_path / "search.json").write_text(json.dumps(srch))
        return "\n".join(search_section(tmp_path))

    good = {"trial": 0, "reading": "{}", "polarization_mean": 0.95, "polarization_after_arrival": 0.97,
            "conflict_miss": 0.1, "entropy": 0.5, "deterministic_rows": 6, "elongation_peak": 8.0}
    text = write(good)
    assert text.count("reproduced at search scale") == 6 and "not found" not in text.split("| claim")[1]
    text = write({**good, "polarization_after_arrival": 0.08, "elongation_peak": 3.7})
    assert text.count("reproduced at search scale") == 4 and text.count("| not found |") == 2


def test_report_gives_the_distance_to_the_nearest_rule_table(tmp_path):
    from evaluation.reproduce.rule_tables import symmetric_table
    from pssim.policy import Policy

    base = _base()
    run_search(tmp_path / "s", TrialScale(RUNGS[:1], **SMALL), trials=1, hours=0.5, workers=1, progress=False, base=base,
               candidates=[{}])
    best = tmp_path / "tabs" / "best"
    best.mkdir(parents=True)
    Policy(symmetric_table([9, 5, 9, 9], 15) + 1e-9).save(best / "table_00.json")
    # the learned H itself as a second table: its distance must be 0 and it must be the nearest
    learned = Policy.load(next((tmp_path / "s" / "trials").glob("*/run_000/policy.json")))
    learned.save(best / "table_01.json")
    s = write_report(tmp_path / "s", tables=tmp_path / "tabs")
    assert s["best"][0]["nearest_table"] == "table_01"
    assert s["best"][0]["table_distance"] == pytest.approx(0.0, abs=1e-12)
    assert "nearest rule table" in (tmp_path / "s" / "search.md").read_text()


def test_protocol_runs_a_search_reading_in_its_own_scenario(tmp_path):
    from evaluation.reproduce.holdout import trial_reading
    from evaluation.reproduce.protocol import run_protocol

    base = _base()
    run_search(tmp_path / "s", TrialScale(RUNGS[:1], **SMALL), trials=1, hours=0.5, workers=1, progress=False, base=base,
               candidates=[{"glow": "shared", "arrival_radius": 33.0}])
    row = trial_reading(tmp_path / "s", 0)
    reading = json.loads(row["reading"])
    from evaluation.reproduce.calibrate import StudyScale

    scale = StudyScale(runs=2, episodes=2, train_steps=100, N=10, seeds=2, steps=150, workers=1)
    s = run_protocol(tmp_path / "p", scale, search_reading=reading, reading_label="search trial 0", progress=False,
                     figures=False, base=base)
    assert s["reading"] == "search trial 0"
    assert s["config"]["agent"]["glow"] == "shared" and s["config"]["scenario"]["arrival_radius"] == 33.0
    assert len(s["per_run"]) == 2 and s["shipped"]["run"] in (0, 1)


def test_a_trial_killed_at_a_later_rung_runs_again_from_its_first(tmp_path):
    """A recovered trial starts at rung 0 while its folder already holds a later rung's
    training: it is retrained from scratch (the same seeds: the same figures), not refused."""
    base = _base()
    cfg_hi = reading_config(base, {}, RUNGS[1], N=SMALL["N"], steps=SMALL["train_steps"])
    cfg_lo = reading_config(base, {}, RUNGS[0], N=SMALL["N"], steps=SMALL["train_steps"])
    a = evaluate_reading(cfg_lo, tmp_path / "fresh", RUNGS[0], eval_steps=SMALL["eval_steps"])
    evaluate_reading(cfg_hi, tmp_path / "ahead", RUNGS[1], eval_steps=SMALL["eval_steps"])
    b = evaluate_reading(cfg_lo, tmp_path / "ahead", RUNGS[0], eval_steps=SMALL["eval_steps"])
    assert a["figures"] == b["figures"]


def test_publish_copies_the_study_and_the_best_policies_not_the_trainings(tmp_path):
    from evaluation.reproduce.search_report import publish

    base = _base()
    run_search(tmp_path / "s", TrialScale(RUNGS[:1], **SMALL), trials=2, hours=0.5, workers=1, progress=False, base=base,
               candidates=OTHERS)
    files = publish(tmp_path / "s", tmp_path / "pub", top=1)
    assert {"study.db", "trials.csv", "search.json", "search.md", "search.toml"} <= set(files)
    assert len([f for f in files if f.startswith("policies/")]) == RUNGS[0].runs
    assert not (tmp_path / "pub" / "trials").exists()
    assert write_report(tmp_path / "pub")["coverage"]["trials"] == {"COMPLETE": 2}  # the study reads from the copy


def test_a_float32_search_trains_in_float32_and_resumes_only_as_one(tmp_path):
    """--precision float32: every trial's training config says float32 and the plan records it;
    a float64 plan is the one from before the option (no "precision" key: old searches resume);
    resuming a float32 search as float64 is one SearchError line."""
    import tomllib

    base = _base()
    assert "precision" not in TrialScale(RUNGS[:1], **SMALL).settings()
    run_search(tmp_path / "s", TrialScale(RUNGS[:1], **SMALL, precision="float32"), trials=1, hours=0.5, workers=1,
               progress=False, base=base, candidates=[{}])
    plan = json.loads((tmp_path / "s" / "search.toml").read_text())
    assert plan["settings"]["precision"] == "float32"
    cfgs = list((tmp_path / "s" / "trials").glob("*/config.toml"))
    assert cfgs and all(tomllib.loads(c.read_text())["agent"]["precision"] == "float32" for c in cfgs)
    assert "training in float32 (evaluation in float64)" in (tmp_path / "s" / "search.md").read_text()
    with pytest.raises(SearchError, match="other rungs or settings"):
        run_search(tmp_path / "s", TrialScale(RUNGS[:1], **SMALL), trials=1, hours=0.5, workers=1, progress=False,
                   base=base, candidates=[{}], resume=True)
    with pytest.raises(SearchError, match="^precision must be"):
        TrialScale(precision="float16")
