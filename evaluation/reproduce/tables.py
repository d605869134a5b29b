"""Which hand-set rule tables give the paper's figures (issue 21, item 2): ``pssim reproduce tables``.

A *rule table* is a frozen, mirror-symmetric 9 x m probability table fixed by hand
(:mod:`.rule_tables`: deterministic tables fixed by the actions of states 0-3, ``actions4``,
and their near-deterministic mixtures with weight ``eps``).

The space with m = 15 holds 15^4 = 50,625 deterministic tables, too many to roll out at
full scale, so the search is staged (every stage's size and seeds are fixed by the
arguments before it runs; the summary records them):

1. ``screen``: ``samples`` tables drawn uniformly without replacement from the whole space
   (``numpy.random.default_rng(seed)``), eps = 0, each on ``screen_seeds`` rollouts of
   ``screen_steps`` steps (seeds ``first_seed + 10000 ...``);
2. ``local``: coordinate descent from the ``starts`` best screened tables, all starts in
   step: for state 0, 1, 2, 3 in turn, every one of the m actions of that state (the others
   held), on the screening rollouts; a start moves to the best candidate when it scores
   strictly lower; at most ``passes`` passes, a start stops after a pass that did not move
   it. A table scored once is never rolled out again (a cache keyed by table and scale);
3. ``final``: the ``finalists`` best distinct deterministic tables of stages 1-2, each at
   every ``eps`` of ``eps_values``, re-scored on ``seeds`` fresh rollouts of ``steps`` steps
   (seeds ``first_seed ...``, the calibration's evaluation seeds, disjoint from the
   screening seeds, so the winner's score is not the one it was selected on).

The score of a table is ``score_fn(figures, table)``, by default the reproduction objective
:func:`evaluation.reproduce.objective.objective` of the aggregate figures (medians over the
rollouts; :func:`evaluation.reproduce.calibrate.aggregate`); ``table`` is ``{"actions":
(a0, a1, a2, a3), "eps": eps}``, so a test can plant a known best table. The rule that picks
*best*, fixed before any search ran: the lowest final-stage score; ties go to the smaller
eps, then to the lexicographically smaller ``actions4``. The summary also gives the Pareto
front over the objective's four group errors among the final tables (one number cannot rank
a table that queues but does not circle against one that circles but does not queue).

Layout of ``out``::

    tables.csv       every table scored: stage, its 4 actions and turns, eps, figures,
                     group errors, objective, score
    tables.json      the summary: scale, budget (rollouts per stage, coverage), wall time,
                     the final tables ranked, the best and the Pareto front
    tables.md        the best tables, each state's turn in degrees and what it follows
    best/table_XX.json  the best ``keep`` tables and each group's best table (a corner of the
                     Pareto front) as policy files (XX = rank in the final stage, 01 = best)
    evaluated.jsonl  the cache of scored tables (``--resume`` replays the search from it)

The stages' sizes and seeds are a :class:`TableSearchSettings`. :func:`.rule_tables.table_distance`
and :func:`.rule_tables.nearest_table` compare a learned policy with the tables found.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from pssim.config import Config, load_preset
from pssim.fileio import atomic_write_text, json_default, prepare_output_dir, write_csv
from pssim.interpret import decision_rules
from pssim.model.motion import action_turns_deg

from .calibrate import aggregate, evaluate_rows
from .objective import FIGURE_KEYS, GROUP_NAMES, GROUPS, group_errors, objective, pareto_front
from .rule_tables import FLOOR, SPREADS, TableSearchError, full_actions, table_label, table_policy

OWNED = ("tables.csv", "tables.json", "tables.md", "best", "evaluated.jsonl")
SCREEN_SEED_OFFSET = 10000

#: the paper's figures as the Markdown shows them (FIGURE_KEYS order, plus the conflict turns)
PAPER_TEXT = {"polarization_aligned": "0.99", "success_rate": "1.0", "polarization_mean": "0.95",
              "polarization_after_arrival": "0.98", "conflict_miss": "0", "entropy": "0.44",
              "deterministic_rows": "6", "elongation_peak": "7.9-8.3"}




# -- the search ------------------------------------------------------------------------------
ScoreFn = Callable[[Mapping[str, Any], Mapping[str, Any]], float]


def default_score(figures: Mapping[str, Any], table: Mapping[str, Any]) -> float:
    """The reproduction objective of the figures (the table itself is not looked at)."""
    return objective(figures)


def _check_int(name: str, val: Any, low: int) -> None:
    if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < low:
        raise TableSearchError(f"{name} must be an integer >= {low}, got {val!r}")


class _Scorer:
    """Rolls out tables (batched) and caches their figures by (table, scale)."""

    def __init__(self, out: Path, base: Config, m: int, N: int, spread: str, workers: int, progress: bool,
                 scheduler: str | None, score_fn: ScoreFn, cache: dict):
        self.out, self.base, self.m, self.N, self.spread = out, base, m, N, spread
        self.workers, self.progress, self.scheduler, self.score_fn = workers, progress, scheduler, score_fn
        self.cache = cache  # key -> record
        self.rollouts: dict[str, int] = {}
        self.new_rollouts = 0
        self.records: list[dict[str, Any]] = []  # every record this search used, first-use order
        self._used: set[str] = set()

    @staticmethod
    def key(actions4, eps, seeds, steps, m, N, spread) -> str:
        return json.dumps([[int(a) for a in actions4], float(eps), [int(s) for s in seeds], int(steps), int(m),
                           int(N), spread])

    def score(self, tables: Sequence[tuple[tuple[int, ...], float]], seeds: list[int], steps: int, stage: str
              ) -> list[dict[str, Any]]:
        keys = [self.key(a, e, seeds, steps, self.m, self.N, self.spread) for a, e in tables]
        todo, seen = [], set()
        for k, (a, e) in zip(keys, tables):
            if k not in self.cache and k not in seen:
                seen.add(k)
                todo.append((k, a, e))
        if todo:
            pols = [({"name": table_label(a, e), "run": 0},
                     table_policy(a, self.m, e, self.base, self.spread)) for _, a, e in todo]
            rows = evaluate_rows(pols, self.base, self.N, seeds, steps, self.workers, self.progress, self.scheduler,
                                 desc=f"tables: {stage} ({len(todo)} tables)")
            n = len(seeds)
            new = []
            for i, (k, a, e) in enumerate(todo):
                agg = aggregate(rows[i * n:(i + 1) * n])
                figs = {f: agg.get(f) for f in FIGURE_KEYS}
                rec = {"key": k, "stage": stage, "actions": [int(x) for x in a], "eps": float(e),
                       "seeds": len(seeds), "steps": int(steps), "figures": figs,
                       "extra": {x: agg.get(x) for x in ("state2_turn_deg", "state6_turn_deg", "first_arrival",
                                                          "elongation_steady", "polarization_steady_mean",
                                                          "certainty")},
                       "groups": group_errors(figs), "objective": objective(figs)}
                rec["score"] = float(self.score_fn(figs, {"actions": tuple(rec["actions"]), "eps": rec["eps"]}))
                self.cache[k] = rec
                new.append(rec)
            self.new_rollouts += len(rows)
            with open(self.out / "evaluated.jsonl", "a", encoding="utf-8") as fh:
                for rec in new:
                    fh.write(json.dumps(rec, default=json_default) + "\n")
        out = []
        for k in keys:
            rec = self.cache[k]
            if k not in self._used:
                self._used.add(k)
                self.records.append(rec)
                self.rollouts[stage] = self.rollouts.get(stage, 0) + rec["seeds"]
            out.append(rec)
        return out


def _rank_key(rec: Mapping[str, Any]) -> tuple:
    s = rec["score"]
    return (not math.isfinite(s), s if math.isfinite(s) else 0.0, rec["eps"], tuple(rec["actions"]))


def _load_cache(path: Path) -> dict[str, dict]:
    cache: dict[str, dict] = {}
    if path.is_file():
        for line in path.read_text(encoding="utf-8").splitlines():
            line = line.strip()
            if not line:
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut short by an interruption: that table is rolled out again
            cache[rec["key"]] = rec
    return cache


@dataclass(frozen=True)
class TableSearchSettings:
    """The stages of a table search, fixed before it runs (module docstring): the table family
    (``m`` actions, ``spread``), the screen (``samples`` tables, sampling seed ``seed``, on
    ``screen_seeds`` rollouts of ``screen_steps`` steps; None: ``steps``), the local search
    (``starts`` starts, at most ``passes`` passes), the final stage (``finalists`` tables at
    every eps of ``eps_values``, on ``seeds`` rollouts of ``steps`` steps from ``first_seed``),
    the ``keep`` best tables saved, and ``N`` agents (None: the base config's). Checked when
    made: one :class:`~.rule_tables.TableSearchError` line."""

    m: int = 15
    seeds: int = 10
    steps: int = 10000
    screen_seeds: int = 2
    screen_steps: int | None = None
    samples: int = 2000
    starts: int = 8
    passes: int = 4
    finalists: int = 12
    keep: int = 5
    eps_values: Sequence[float] = (0.0, 0.01, 0.05)
    spread: str = "uniform"
    N: int | None = None
    first_seed: int = 1000
    seed: int = 0

    def __post_init__(self) -> None:
        for name, low in (("m", 3), ("seeds", 1), ("steps", 2), ("screen_seeds", 1), ("screen_steps", 2),
                          ("samples", 1), ("starts", 0), ("passes", 0), ("finalists", 1), ("keep", 1), ("N", 2),
                          ("first_seed", 0)):
            if getattr(self, name) is not None or name not in ("screen_steps", "N"):
                _check_int(name, getattr(self, name), low)
        if self.m % 2 == 0:
            raise TableSearchError(f"m must be odd (one straight action), got {self.m}")
        eps_values = tuple(float(e) for e in self.eps_values)
        if not eps_values or any(not (0.0 <= e < 1.0) for e in eps_values):
            raise TableSearchError(f"eps values must lie in [0, 1), got {list(eps_values)!r}")
        object.__setattr__(self, "eps_values", eps_values)
        if self.spread not in SPREADS:
            raise TableSearchError(f"spread must be one of {', '.join(SPREADS)}, got {self.spread!r}")

    @property
    def screen_rollout_steps(self) -> int:
        """The steps of a screening and local-search rollout."""
        return self.steps if self.screen_steps is None else self.screen_steps

    def screen_seed_list(self) -> list[int]:
        first = self.first_seed + SCREEN_SEED_OFFSET
        return list(range(first, first + self.screen_seeds))

    def final_seed_list(self) -> list[int]:
        return list(range(self.first_seed, self.first_seed + self.seeds))


def _screen(sc: "_Scorer", st: TableSearchSettings, samples: int) -> list[dict[str, Any]]:
    """Stage 1: a uniform sample without replacement of the whole deterministic space."""
    m = st.m
    rng = np.random.default_rng(st.seed)
    idx = rng.choice(m ** 4, size=samples, replace=False)
    sample = [tuple(int(d) for d in np.unravel_index(int(i), (m,) * 4)) for i in idx]
    return sc.score([(a, 0.0) for a in sample], st.screen_seed_list(), st.screen_rollout_steps, "screen")


def _local_search(sc: "_Scorer", st: TableSearchSettings, screened: list[dict[str, Any]]) -> int:
    """Stage 2: coordinate descent from the best screened tables, all starts in step; returns
    the passes run (the tables scored are the scorer's records)."""
    ranked = sorted(screened, key=_rank_key)
    current = list(ranked[:st.starts])
    active = [True] * len(current)
    passes_run = 0
    for _ in range(st.passes):
        if not any(active):
            break
        passes_run += 1
        moved = [False] * len(current)
        for s in range(4):
            cand: list[tuple[int, tuple[int, ...]]] = []
            for j, rec in enumerate(current):
                if active[j]:
                    a = list(rec["actions"])
                    for b in range(st.m):
                        cand.append((j, tuple(a[:s] + [b] + a[s + 1:])))
            if not cand:
                break
            recs = sc.score([(a, 0.0) for _, a in cand], st.screen_seed_list(), st.screen_rollout_steps, "local")
            for j in range(len(current)):
                mine = [r for (jj, _), r in zip(cand, recs) if jj == j]
                if not mine:
                    continue
                best = min(mine, key=_rank_key)
                if best["score"] < current[j]["score"]:  # strictly better, else the start stays
                    current[j] = best
                    moved[j] = True
        active = [act and mv for act, mv in zip(active, moved)]
    return passes_run


def _final_stage(sc: "_Scorer", st: TableSearchSettings) -> tuple[list, list[dict[str, Any]], dict[str, int]]:
    """Stage 3: the best distinct deterministic tables at every eps, fresh seeds, full scale.
    Returns (the finalists, the final tables ranked, each group's best final table's rank)."""
    det = {}
    for r in sorted(sc.records, key=_rank_key):
        det.setdefault(tuple(r["actions"]), r)
    fin_tables = list(det)[:st.finalists]
    final = sc.score([(a, e) for a in fin_tables for e in st.eps_values], st.final_seed_list(), st.steps, "final")
    final_ranked = sorted({r["key"]: r for r in final}.values(), key=_rank_key)
    front = pareto_front([[r["groups"][g] for g in GROUP_NAMES] for r in final_ranked])
    for i, r in enumerate(final_ranked):
        r["rank"] = i + 1
        r["pareto"] = i in front
    # each group's best final table (the front's corners; the first in rank order on a tie)
    group_best = {g: min(final_ranked, key=lambda r: (r["groups"][g], r["rank"]))["rank"] for g in GROUP_NAMES}
    return fin_tables, final_ranked, group_best


def _save_best(out: Path, final_ranked: list[dict[str, Any]], group_best: dict[str, int], st: TableSearchSettings,
               base: Config, N: int) -> list[str]:
    """The ``keep`` best tables and each group's best as policy files in ``out/best``."""
    (out / "best").mkdir(exist_ok=True)
    for old in (out / "best").glob("table_*.json"):
        old.unlink()
    saved = []
    for r in final_ranked:
        if r["rank"] <= st.keep or r["rank"] in group_best.values():
            name = f"table_{r['rank']:02d}"
            pol = table_policy(r["actions"], st.m, r["eps"], base, st.spread, provenance={
                "command": "reproduce tables", "table": name, "actions4": r["actions"],
                "actions": full_actions(r["actions"], st.m), "eps": r["eps"], "spread": st.spread,
                "rank": r["rank"], "pareto": r["pareto"], "objective": r["objective"], "score": r["score"],
                "figures": r["figures"], "groups": r["groups"], "eval_seeds": st.final_seed_list(),
                "eval_steps": st.steps, "N": N})
            pol.save(out / "best" / f"{name}.json")
            r["file"] = f"best/{name}.json"
            saved.append(name)
    return saved


def _table_family(st: TableSearchSettings) -> dict[str, Any]:
    return {"m": st.m, "mirror": "state s <-> 8 - s, action a <-> m - 1 - a; state 4 straight",
            "spread": st.spread, "floor": FLOOR,
            "eps": "p = (1 - eps) onehot + eps uniform(m)" if st.spread == "uniform" else
                   "p = (1 - eps) onehot + eps/2 on each neighbouring action"}


def _budget(sc: "_Scorer", space: int, reused: int, wall: float) -> dict[str, Any]:
    explored = {tuple(r["actions"]) for r in sc.records if r["stage"] in ("screen", "local")}
    return {"space": space, "deterministic_tables_explored": len(explored),
            "coverage": len(explored) / space,
            "tables_per_stage": {st: sum(1 for r in sc.records if r["stage"] == st)
                                 for st in ("screen", "local", "final")},
            "rollouts_per_stage": sc.rollouts, "rollouts_run": sc.new_rollouts,
            "reused_from_resume": reused, "wall_seconds": wall}


def run_table_search(out: str | Path, settings: TableSearchSettings = TableSearchSettings(), *, workers: int = 2,
                     progress: bool = True, resume: bool = False, force: bool = False, scheduler: str | None = None,
                     base: Config | None = None, score_fn: ScoreFn | None = None) -> dict[str, Any]:
    """Screen, locally refine and re-score mirror-symmetric rule tables (module docstring) by
    ``settings``; writes ``out`` and returns the summary (``tables.json``)."""
    st = settings
    base = load_preset("paper") if base is None else base
    N = base.scenario.N if st.N is None else st.N
    _check_int("workers", workers, 1)
    if base.agent.k >= N:
        raise TableSearchError(f"k = {base.agent.k} neighbours needs more than N = {N} agents")
    m, space = st.m, st.m ** 4
    samples = min(int(st.samples), space)
    out = Path(out)
    if resume:
        if not (out / "evaluated.jsonl").is_file():
            raise TableSearchError(f"{out}: nothing to resume (no evaluated.jsonl)")
    else:
        prepare_output_dir(out, force, TableSearchError, command="reproduce tables", owned=OWNED)
    cache = _load_cache(out / "evaluated.jsonl") if resume else {}
    reused = len(cache)
    score_fn = default_score if score_fn is None else score_fn
    sc = _Scorer(out, base, m, N, st.spread, workers, progress, scheduler, score_fn, cache)
    t0 = time.perf_counter()
    passes_run = _local_search(sc, st, _screen(sc, st, samples))
    fin_tables, final_ranked, group_best = _final_stage(sc, st)
    wall = time.perf_counter() - t0
    saved = _save_best(out, final_ranked, group_best, st, base, N)
    turns = action_turns_deg(m, base.agent.dtheta_deg)
    summary = {
        "format": "pssim-tables", "version": 1,
        "rule": "best = the lowest final-stage score (default: the reproduction objective, the mean of the four "
                "group errors of evaluation/reproduce/objective.py) on the final seeds; ties: smaller eps, then "
                "smaller actions4",
        "table_family": _table_family(st),
        "scale": {"N": N, "steps": st.steps, "final_seeds": st.final_seed_list(),
                  "screen_steps": st.screen_rollout_steps, "screen_seeds": st.screen_seed_list(), "samples": samples,
                  "starts": st.starts, "passes": st.passes, "passes_run": passes_run, "finalists": len(fin_tables),
                  "eps_values": list(st.eps_values), "sampling_seed": st.seed, "workers": workers,
                  "agent": {"k": base.agent.k, "dtheta_deg": base.agent.dtheta_deg,
                            "theta_th_deg": base.agent.theta_th_deg}},
        "budget": _budget(sc, space, reused, wall),
        "paper": PAPER_TEXT, "groups": {g: [t.key for t in terms] for g, terms in GROUPS.items()},
        "best": [_public(r, turns, m) for r in final_ranked if r["rank"] <= st.keep],
        "pareto_front": [_public(r, turns, m) for r in final_ranked if r["pareto"]],
        "group_best": group_best,
        "final": [_public(r, turns, m) for r in final_ranked],
        "saved": saved,
    }
    write_csv(out / "tables.csv", [_flat(r, turns) for r in sc.records])
    atomic_write_text(out / "tables.json", json.dumps(summary, indent=1, default=json_default) + "\n")
    atomic_write_text(out / "tables.md", format_markdown(summary, base))
    return summary


def _public(r: Mapping[str, Any], turns: np.ndarray, m: int) -> dict[str, Any]:
    acts = full_actions(r["actions"], m)
    return {"rank": r.get("rank"), "actions4": list(r["actions"]), "actions": acts,
            "turns_deg": [float(turns[a]) for a in acts], "eps": r["eps"], "score": r["score"],
            "objective": r["objective"], "groups": r["groups"], "figures": r["figures"], "extra": r["extra"],
            "pareto": r.get("pareto"), "file": r.get("file"), "seeds": r["seeds"], "steps": r["steps"]}


def _flat(r: Mapping[str, Any], turns: np.ndarray) -> dict[str, Any]:
    row: dict[str, Any] = {"stage": r["stage"]}
    for s, a in enumerate(r["actions"]):
        row[f"a{s}"] = a
    for s, a in enumerate(r["actions"]):
        row[f"turn{s}_deg"] = float(turns[a])
    row.update({"eps": r["eps"], "seeds": r["seeds"], "steps": r["steps"]})
    row.update(r["figures"])
    row.update({f"err_{g}": v for g, v in r["groups"].items()})
    row.update({"objective": r["objective"], "score": r["score"]})
    return row


# -- Markdown --------------------------------------------------------------------------------
def _c(v: Any, nd: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def _name(r: Mapping[str, Any]) -> str:
    return f"({', '.join(str(a) for a in r['actions4'])})" + (f" eps {r['eps']:g}" if r["eps"] else "")


def format_markdown(summary: Mapping[str, Any], base: Config | None = None) -> str:
    sc, bu = summary["scale"], summary["budget"]
    m = summary["table_family"]["m"]
    lines = ["# Rule tables that give the paper's figures", "",
             f"Mirror-symmetric tables (state s <-> 8 - s, action a <-> {m - 1} - a, state 4 straight), m = {m}, "
             f"dtheta = {sc['agent']['dtheta_deg']:g} deg, k = {sc['agent']['k']}, theta_th = "
             f"{sc['agent']['theta_th_deg']:g} deg; a table is named by the actions of states 0-3. "
             f"Near-deterministic: {summary['table_family']['eps']}.", "",
             f"Search: {sc['samples']} tables sampled uniformly from the {bu['space']} deterministic ones "
             f"(sampling seed {sc['sampling_seed']}), screened on {len(sc['screen_seeds'])} rollouts x "
             f"{sc['screen_steps']} steps; coordinate descent from the best {sc['starts']} "
             f"({sc['passes_run']} of at most {sc['passes']} passes); the best {sc['finalists']} at eps "
             f"{', '.join(f'{e:g}' for e in sc['eps_values'])} re-scored on {len(sc['final_seeds'])} fresh seeds "
             f"({sc['final_seeds'][0]}-{sc['final_seeds'][-1]}) x {sc['steps']} steps, N = {sc['N']}. "
             f"{bu['deterministic_tables_explored']} deterministic tables explored ({100 * bu['coverage']:.1f}% of "
             f"the space), {sum(bu['rollouts_per_stage'].values())} rollouts, wall time "
             f"{bu['wall_seconds'] / 60:.1f} min with {sc['workers']} worker(s).", "",
             f"Best: {summary['rule']}. Figures are medians over the final seeds; group errors as in "
             "evaluation/reproduce/objective.py (0 = the paper).", ""]
    head = ["rank", "table", "objective", "nav", "coh", "rules", "queue", "pol t=100", "success", "pol mean",
            "pol after", "conflict miss", "entropy", "det rows", "elong peak", "state 2 / 6"]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    lines.append("| paper | | 0 | 0 | 0 | 0 | 0 | 0.99 | 1.0 | 0.95 | 0.98 | 0 | 0.44 | 6 | 7.9-8.3 | +10 / -10 |")
    shown = {r["rank"]: r for r in summary["best"]}
    shown.update({r["rank"]: r for r in summary["pareto_front"]})
    for rank in sorted(shown):
        r = shown[rank]
        f, g = r["figures"], r["groups"]
        cells = [str(rank) + (" (front)" if r["pareto"] else ""), _name(r), _c(r["objective"])]
        cells += [_c(g[x]) for x in GROUP_NAMES]
        cells += [_c(f.get(k), 0 if k == "deterministic_rows" else 2) for k in FIGURE_KEYS]
        cells.append(f"{r['turns_deg'][2]:+g} / {r['turns_deg'][6]:+g}")
        lines.append("| " + " | ".join(cells) + " |")
    gb = summary.get("group_best", {})
    lines += ["", "(front) = on the Pareto front over the four group errors among the "
              f"{len(summary['final'])} final tables. Each group's best final table: "
              + ", ".join(f"{g} rank {k}" for g, k in gb.items()) + ".", ""]
    detail = {r["rank"]: r for r in summary["final"] if r["rank"] <= len(summary["best"]) or r["rank"] in gb.values()}
    for rank in sorted(detail):
        r = detail[rank]
        lines += [f"## {rank}. table {_name(r)}" + (f" ({r['file']})" if r.get("file") else ""), ""]
        if base is not None:
            pol = table_policy(r["actions4"], m, r["eps"], base, summary["table_family"]["spread"])
            rules = decision_rules(pol)
        else:
            rules = None
        lines.append("| state | neighbours / target | action | turn (deg) | p | follows |")
        lines.append("|---|---|---|---|---|---|")
        for s in range(9):
            side = ("right", "aligned", "left")
            nm = f"{side[s // 3]} / {side[s % 3]}"
            follows = rules[s]["follows"] if rules else ""
            p = _c(rules[s]["p"], 3) if rules else ""
            mirror = "" if s < 5 else f" (mirror of {8 - s})"
            lines.append(f"| {s} | {nm} | {r['actions'][s]} | {r['turns_deg'][s]:+g} | {p} | {follows}{mirror} |")
        lines.append("")
    return "\n".join(lines)


__all__ = ["TableSearchSettings", "run_table_search", "format_markdown", "default_score"]
