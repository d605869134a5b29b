"""``pssim export [POLICY] --format c|json|csv --out DIR``: a policy for other tools (:mod:`pssim.export`)."""

from __future__ import annotations

import argparse

from .common import emit_json
from ..export import FORMATS, export_policy
from ..policy import default_policy_path, load_policy


def _formats(text: str) -> list[str]:
    """argparse type: one format or a comma-separated list (c,json,csv)."""
    fmts = [f.strip() for f in text.split(",")]
    bad = [f for f in fmts if f not in FORMATS]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown format {bad[0]!r}; choose from {', '.join(FORMATS)} "
                                         "(several: c,csv)")
    return fmts


def cmd_export(args) -> int:
    policy = load_policy(args.policy)
    source = args.policy if args.policy else f"shipped default ({default_policy_path().name})"
    paths = export_policy(policy, args.format, args.out, force=args.force, source=source)
    if args.json:
        emit_json({"formats": args.format, "policy": source, "m": policy.m, "files": [str(p) for p in paths]})
        return 0
    for p in paths:
        print(f"wrote {p}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("export", help="write a policy as a C header for microcontrollers, as JSON or as CSV")
    p.add_argument("policy", nargs="?", help="policy JSON (default: the shipped policy)")
    p.add_argument("--format", required=True, type=_formats, metavar="FORMAT[,FORMAT]",
                   help="c: pssim_policy.h (integer thresholds, percept and step functions); "
                        "json: policy.json (the policy file); csv: policy.csv (the probability table); several: c,csv")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--force", action="store_true", help="replace the files a previous export wrote in DIR")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_export)
