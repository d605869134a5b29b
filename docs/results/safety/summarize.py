"""The avoidance layer at 10 seeds (issue 24): a table from the six validations of
/work/runs/safety10 (pssim validate --robot R --n 20 --seeds 10 --workers 2 --safety on|off).

    python docs/results/safety/summarize.py RUNS_DIR > docs/results/safety/summary.md
"""
import json
import sys
from pathlib import Path

runs = Path(sys.argv[1])
print("# The avoidance layer on 20 robots, 10 seeds (issue 24)\n")
print("`pssim validate --robot R --n 20 --seeds 10 --workers 2 --safety on|off --out DIR` with the shipped "
      "policy, everything else at its default. PyBullet figures while navigating (before the first arrival), "
      "mean over seeds with the paired bootstrap 95% interval of the verdict where it has one.\n")
print("| robot | layer | outcome | contacts / robot-min | impact p95, m/s | first arrival (PyBullet), s | "
      "success (PyBullet) | layer acted (PyBullet / twin) | sensors, ms / step | wall, s |")
print("|---|---|---|---|---|---|---|---|---|---|")
for robot in ("epuck", "burger", "thymio"):
    for s in ("off", "on"):
        f = runs / f"{robot}_{s}" / "validation.json"
        if not f.is_file():
            print(f"| {robot} | {s} | not run | | | | | | | |")
            continue
        d = json.loads(f.read_text())
        by = {v["check"]: v for v in d["verdicts"]}
        a = d["aggregate"]["pybullet"]

        def iv(check):
            v = by.get(check, {})
            i = v.get("interval") or [None, None]
            st = v.get("statistic")
            if st is None:
                return "n/a"
            return f"{st:.3g} [{i[0]:.3g}, {i[1]:.3g}]" if i[0] is not None else f"{st:.3g}"
        sf = d.get("safety", {})
        acted = (f"{100 * sf['acted_share_pybullet']:.0f}% / {100 * sf['acted_share_kinematic']:.0f}%"
                 if sf.get("acted_share_pybullet") is not None else "-")
        ms = f"{sf['sensor_ms_per_step']:.2f}" if sf.get("sensor_ms_per_step") else "-"
        fa = a.get("first_arrival_s", {}).get("mean")
        sc = a.get("success", {}).get("mean")
        print(f"| {robot} | {s} | {d['outcome']} | {iv('contacts_per_robot_minute')} | {iv('impact_speed_p95')} | "
              f"{fa:.1f} | {sc:.2f} | {acted} | {ms} | {d['wall_s']:.0f} |")
print()
for robot in ("epuck", "burger", "thymio"):
    for s in ("off", "on"):
        f = runs / f"{robot}_{s}" / "validation.json"
        if f.is_file():
            d = json.loads(f.read_text())
            print(f"## {robot}, layer {s}: {d['outcome']}\n")
            print(d["safety"]["line"] + "\n")
            for v in d["verdicts"]:
                print(f"- {v['line']}")
            print()
