"""Options and option handling shared by the command line's subcommands: agent, scenario and
training overrides over a preset, rollout jobs, the scheduler, the policy and ``--controller``."""

from __future__ import annotations

import argparse
import shlex
import sys
from typing import Any

from ..config import Config, ConfigError
from .common import add_workers_option
from ..errors import PssimError
from ..policy import Policy, default_policy_path, load_policy


class OutputExistsError(PssimError):
    """An output file exists (and --force was not given) or cannot be written."""


def command_line() -> str:
    return "pssim " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def add_scheduler_option(p) -> None:
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a dask.distributed cluster: 'local' or a scheduler address such as "
                        "tcp://host:8786 (needs pssim[cluster]; workers need pssim and a shared --out)")


#: (option, dest, section, key): the options that set one config field each
_AGENT_OPTIONS = (("--k", "k", "agent", "k"), ("--m", "m", "agent", "m"), ("--dtheta", "dtheta", "agent", "dtheta_deg"),
                  ("--theta-th", "theta_th", "agent", "theta_th_deg"), ("--eta", "eta", "agent", "eta"),
                  ("--gamma", "gamma", "agent", "gamma"), ("--w-d", "w_d", "agent", "w_d"),
                  ("--w-o", "w_o", "agent", "w_o"),
                  ("--reward-aggregation", "reward_aggregation", "agent", "reward_aggregation"),
                  ("--gamma-per", "gamma_per", "agent", "gamma_per"),
                  ("--distance-reward", "distance_reward", "agent", "distance_reward"),
                  ("--cosine-heading", "cosine_heading", "agent", "cosine_heading"),
                  ("--precision", "precision", "agent", "precision"))


_SCENARIO_OPTIONS = (("--sigma", "sigma", "agent", "sigma_deg"), ("--n", "n", "scenario", "N"),
                     ("--steps", "steps", "scenario", "steps"), ("--r0", "r0", "scenario", "R0"),
                     ("--target", "target", "scenario", "target"),
                     ("--target-velocity", "target_velocity", "scenario", "target_velocity"))


_TRAINING_OPTIONS = (("--runs", "runs", "training", "runs"), ("--episodes", "episodes", "training", "episodes"),
                     ("--seed", "seed", "training", "seed"), ("--snapshots", "snapshots", "training", "snapshots"),
                     ("--checkpoint-every", "checkpoint_every", "training", "checkpoint_every"))


def add_rollout_job_options(p) -> None:
    """Options of the commands that run frozen-policy rollouts into an output folder (evaluate, rank)."""
    add_workers_option(p)
    p.add_argument("--out", required=True, help="output folder (new or empty, unless --force)")
    p.add_argument("--force", action="store_true", help="write into a non-empty output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    add_frozen_policy_options(p)
    add_scheduler_option(p)


def add_agent_options(p) -> None:
    g = p.add_argument_group("agent overrides")
    g.add_argument("--k", type=int, help="neighbours k")
    g.add_argument("--m", type=int, help="number of actions m (odd)")
    g.add_argument("--dtheta", type=float, help="steering unit, degrees")
    g.add_argument("--theta-max", type=float, help="largest turn in degrees; sets dtheta = theta_max / ((m-1)/2)")
    g.add_argument("--theta-th", type=float, help="percept threshold, degrees")
    g.add_argument("--eta", type=float, help="glow damping eta")
    g.add_argument("--gamma", type=float, help="forgetting gamma")
    g.add_argument("--w-d", type=float, help="distance reward weight")
    g.add_argument("--w-o", type=float, help="orientation reward weight")
    g.add_argument("--reward-aggregation", choices=["sum", "mean"], help="sum or mean of R_i g_i over agents")
    g.add_argument("--gamma-per", choices=["step", "episode"], help="damp H every step or once per episode")
    g.add_argument("--distance-reward", choices=["scaled", "sign"],
                   help="distance term: (d_prev - d_now) / (v dt) or its sign")
    g.add_argument("--cosine-heading", choices=["after", "before"],
                   help="orientation term: heading after this step's move, or the one perceived with")
    g.add_argument("--precision", choices=["float64", "float32"],
                   help="fast-path arithmetic: float64 (equal to the model) or float32 (docs/speed.md)")


def add_scenario_options(p) -> None:
    g = p.add_argument_group("scenario overrides")
    g.add_argument("--n", type=int, help="group size N")
    g.add_argument("--sigma", type=float, help="sensory noise, degrees")
    g.add_argument("--steps", type=int, help="steps per episode / rollout")
    g.add_argument("--target", type=float, nargs=2, metavar=("X", "Y"), help="target position")
    g.add_argument("--target-velocity", type=float, nargs=2, metavar=("VX", "VY"), help="target velocity")
    g.add_argument("--r0", type=float, help="start disc radius")


def add_scenario_overrides(p) -> None:
    """Every agent and scenario override (``pssim train``)."""
    add_agent_options(p)
    add_scenario_options(p)


class _NotApplicable(argparse.Action):
    """An agent option given to a command that runs a frozen policy: one line, exit 2."""

    def __call__(self, parser, namespace, values, option_string=None):
        parser.error(f"{option_string} does not apply to {parser.prog.split()[-1]}: the policy file fixes k, m, "
                     "dtheta and theta_th, and a frozen policy does not learn (eta, gamma, w_d, w_o, "
                     "reward aggregation); set the scenario with --n --steps --target --target-velocity --r0 --sigma")


def add_frozen_policy_options(p) -> None:
    """Scenario overrides for a frozen-policy command, and agent options refused with one line."""
    add_scenario_options(p)
    for opt in [o for o, *_ in _AGENT_OPTIONS] + ["--theta-max"]:
        p.add_argument(opt, action=_NotApplicable, nargs="?", help=argparse.SUPPRESS)


def shown_value(val: Any) -> str:
    if isinstance(val, (list, tuple)):
        return " ".join(shown_value(v) for v in val)
    return f"{val:g}" if isinstance(val, float) else str(val)


def given_overrides(args) -> list[tuple[str, str, str, Any]]:
    """``(label, section, key, value)`` for every config option on the command line, e.g. ``("--m 9", "agent", "m", 9)``."""
    out = []
    for opt, dest, sec, key in _AGENT_OPTIONS + _SCENARIO_OPTIONS + _TRAINING_OPTIONS:
        val = getattr(args, dest, None)
        if val is not None:
            out.append((f"{opt} {shown_value(val)}", sec, key, list(val) if isinstance(val, (list, tuple)) else val))
    if getattr(args, "theta_max", None) is not None:
        m = getattr(args, "m", None)
        out.append((f"--theta-max {shown_value(args.theta_max)}", "agent", "dtheta_deg", ("theta_max", args.theta_max, m)))
    return out


def resolve_overrides(overrides, cfg: Config) -> list[tuple[str, str, str, Any]]:
    """--theta-max needs m: from --m, else from ``cfg``."""
    out = []
    for label, sec, key, val in overrides:
        if isinstance(val, tuple) and val and val[0] == "theta_max":
            m = val[2] if val[2] is not None else cfg.agent.m
            if m < 3:
                raise ConfigError("--theta-max needs m >= 3")
            val = val[1] / ((m - 1) / 2)
        out.append((label, sec, key, val))
    return out


def apply_overrides(cfg: Config, args) -> Config:
    sections: dict[str, dict[str, Any]] = {}
    for _, sec, key, val in resolve_overrides(given_overrides(args), cfg):
        sections.setdefault(sec, {})[key] = val
    return cfg.replace(**sections)


# -- evaluate -----------------------------------------------------------------------------
def policy_arg(path: str | None) -> Policy:
    pol = load_policy(path)
    pol.provenance.setdefault("source", str(path) if path else f"shipped default ({default_policy_path().name})")
    return pol


def add_controller_options(p) -> None:
    """``--controller module:Class`` and ``--controller-args JSON`` (docs/controllers.md)."""
    p.add_argument("--controller", metavar="MODULE:CLASS",
                   help="your own controller instead of a PS policy: an importable module or a .py file and a class "
                        "with m and decide(obs, act_rng, noise) -> (turns, states, actions) (docs/controllers.md; "
                        "example: examples/vicsek_controller.py:VicsekRule)")
    p.add_argument("--controller-args", metavar="JSON", help="keyword arguments of --controller as a JSON object")


def controller_arg(args):
    """The checked controller of ``--controller`` (None without it); refuses it beside ``--policy``."""
    if getattr(args, "controller", None) is None:
        if getattr(args, "controller_args", None):
            raise PssimError("--controller-args needs --controller")
        return None
    if getattr(args, "policy", None):
        raise PssimError("give --policy or --controller, not both")
    from evaluation.experiments.controllers import load_controller, parse_controller_args

    return load_controller(args.controller, parse_controller_args(args.controller_args))
