"""Calibration verdict lines: the measured figures against the file's, within tolerances.

Each line is a dict made by :func:`check` (check, status, file, measured, error, tolerance and
the printed ``line``). :func:`judge` gives the derived figures' lines (radii, track, the robots'
spread, drift, lateral drift, speed ratio, turn gain, largest turn per period),
:func:`skipped_checks` the SKIP lines in their place when a health check failed, and
:func:`compare_checks` the lines of ``--compare-iterations`` (the figures at doubled solver
iterations). The tolerance keys are those of :data:`robots.calibrate.DEFAULT_TOLERANCES`.
"""

from __future__ import annotations

from typing import Any

__all__ = ["DERIVED_CHECKS", "check", "compare_checks", "grade", "judge", "skipped_checks"]

#: the lines derived from the measured figures (SKIP when a health check failed)
DERIVED_CHECKS = ("radius_left", "radius_right", "track", "drift", "lateral_drift", "speed_ratio", "turn_gain",
                  "max_turn_per_period")


def grade(err: float, pass_tol: float, warn_tol: float) -> str:
    """PASS within ``pass_tol``, WARN within ``warn_tol``, else FAIL."""
    return "PASS" if err <= pass_tol else "WARN" if err <= warn_tol else "FAIL"


def check(name, status, file, measured, error, tolerance, line) -> dict[str, Any]:
    """One verdict line: its fields and the printed ``"STATUS name: line"``."""
    return {"check": name, "status": status, "file": file, "measured": measured, "error": error,
            "tolerance": tolerance, "line": f"{status} {name}: {line}"}


def judge(f: dict[str, Any], m: dict[str, Any], tol: dict[str, float], skid: bool,
          diagnosis: str = "") -> list[dict[str, Any]]:
    """The derived figures' lines: ``f`` the file's figures (:func:`robots.calibration_figures.file_figures`),
    ``m`` the measured ones, ``skid`` for the skid-steer wording, ``diagnosis`` for the track's hint."""
    out = []
    for key, label, ptol, wtol in (("radius_left_m", "wheel radius left", "radius_pass_rel", "radius_warn_rel"),
                                   ("radius_right_m", "wheel radius right", "radius_pass_rel", "radius_warn_rel"),
                                   ("track_m", "effective track" if skid else "track", "track_pass_rel",
                                    "track_warn_rel")):
        err = m[key] / f[key] - 1.0
        st = grade(abs(err), tol[ptol], tol[wtol])
        hint = ""
        if key == "track_m" and st != "PASS":
            if skid and "too little torque" in diagnosis:
                hint = f"; not an effective track: {diagnosis}"
            else:
                hint = f"; the drive turns with {f[key] * 1000:.1f} mm: pass track {m[key]:.4f} m as the " + \
                       ("effective track override" if skid else "track override, or fix the file")
        out.append(check(key.removesuffix("_m"), st, f[key], m[key], err, tol[ptol],
                         f"{label} file {f[key] * 1000:.2f} mm, measured {m[key] * 1000:.2f} mm "
                         f"({err * 100:+.2f}%, PASS within {tol[ptol] * 100:g}%, WARN within "
                         f"{tol[wtol] * 100:g}%){hint}"))
    per = m.get("per_robot") or []
    for key, label in (("track_m", "tracks"), ("radius_m", "wheel radii")):
        vals = [p[key] for p in per if p.get(key) is not None]
        if len(vals) >= 2 and m.get(key):
            spread = max(vals) - min(vals)
            rel = spread / abs(m[key])
            st = "PASS" if rel <= tol["spread_warn_rel"] else "WARN"
            out.append(check(f"spread_{key.removesuffix('_m')}", st, None, spread, rel, tol["spread_warn_rel"],
                             f"the {len(vals)} calibration robots' {label} differ by {spread * 1000:.1f} mm "
                             f"({rel * 100:.1f}%, {min(vals) * 1000:.1f} to {max(vals) * 1000:.1f} mm; WARN above "
                             f"{tol['spread_warn_rel'] * 100:g}%)"
                             + ("" if st == "PASS" else ": the figure depends on the start heading")))
    d = m["drift_deg_per_min"]
    st = grade(abs(d), tol["drift_pass_deg_per_min"], tol["drift_warn_deg_per_min"])
    out.append(check("drift", st, 0.0, d, d, tol["drift_pass_deg_per_min"],
                     f"straight-line yaw drift {d:+.3f} deg/min, the worst of {len(per) or 1} start headings (PASS below {tol['drift_pass_deg_per_min']:g}, "
                     f"WARN below {tol['drift_warn_deg_per_min']:g})"))
    lat, dist = m["lateral_drift_m"], max(abs(m["straight_distance_m"]), 1e-9)
    st = grade(abs(lat) / dist, tol["lateral_pass_rel"], tol["lateral_warn_rel"])
    out.append(check("lateral_drift", st, 0.0, lat, lat / dist, tol["lateral_pass_rel"],
                     f"lateral drift {lat * 1000:+.1f} mm over {dist:.2f} m ({abs(lat) / dist * 100:.2f}% of the "
                     f"distance, PASS within {tol['lateral_pass_rel'] * 100:g}%)"))
    s = m["speed_ratio"]
    st = grade(abs(s - 1), tol["speed_pass_rel"], tol["speed_warn_rel"])
    out.append(check("speed_ratio", st, 1.0, s, s - 1, tol["speed_pass_rel"],
                     f"achieved / commanded speed {s:.3f} (PASS within {tol['speed_pass_rel'] * 100:g}%)"))
    gains = {k: g for k, g in m["turn_gain_by_segment"].items() if k.startswith("arc_")}
    worst = max(gains, key=lambda k: abs(gains[k] - 1))
    st = grade(abs(gains[worst] - 1), tol["turn_pass_rel"], tol["turn_warn_rel"])
    out.append(check("turn_gain", st, 1.0, m["turn_gain"], gains[worst] - 1, tol["turn_pass_rel"],
                     f"achieved / planned turn on the arcs {m['turn_gain']:.3f}, worst {gains[worst]:.3f} "
                     f"({worst}; PASS within {tol['turn_pass_rel'] * 100:g}%)"))
    ft, mt = f["max_turn_per_period_deg"], m["max_turn_per_period_deg"]
    err = mt / ft - 1 if ft > 0 else -1.0
    st = grade(abs(err), tol["turn_pass_rel"], tol["turn_warn_rel"])
    out.append(check("max_turn_per_period", st, ft, mt, err, tol["turn_pass_rel"],
                     f"largest feasible turn per period file {ft:.2f} deg, measured {mt:.2f} deg ({err * 100:+.2f}%)"))
    return out


def compare_checks(m1, m2, it1, it2, tol) -> list[dict[str, Any]]:
    """Radius, track and drift at ``it1`` solver iterations (``m1``) against ``it2`` (``m2``): WARN
    when a figure moves more than ``compare_rel`` (relative) or ``compare_drift_deg_per_min``."""
    out = []
    for key, label in (("radius_m", "radius"), ("track_m", "track")):
        rel = m2[key] / m1[key] - 1
        st = "PASS" if abs(rel) <= tol["compare_rel"] else "WARN"
        out.append(check(f"iterations_{label}", st, m1[key], m2[key], rel, tol["compare_rel"],
                         f"{label} at {it1} solver iterations {m1[key] * 1000:.2f} mm, at {it2} "
                         f"{m2[key] * 1000:.2f} mm ({rel * 100:+.2f}%, PASS within {tol['compare_rel'] * 100:g}%)"))
    dd = m2["drift_deg_per_min"] - m1["drift_deg_per_min"]
    st = "PASS" if abs(dd) <= tol["compare_drift_deg_per_min"] else "WARN"
    out.append(check("iterations_drift", st, m1["drift_deg_per_min"], m2["drift_deg_per_min"], dd,
                     tol["compare_drift_deg_per_min"],
                     f"drift at {it1} solver iterations {m1['drift_deg_per_min']:+.3f} deg/min, at {it2} "
                     f"{m2['drift_deg_per_min']:+.3f} (moved {dd:+.3f}, PASS within "
                     f"{tol['compare_drift_deg_per_min']:g})"))
    return out



def skipped_checks(failed: str) -> list[dict[str, Any]]:
    """SKIP lines for every derived figure, when the health check ``failed`` failed."""
    return [check(name, "SKIP", None, None, None, None, f"not derived: {failed} failed") for name in DERIVED_CHECKS]
