"""One self-contained HTML report per run (``report.html``): verdicts, tables, figures, video.

The file carries everything it shows: inline CSS, figures as base64 ``data:`` URIs and, when
one is given and no larger than :data:`VIDEO_EMBED_LIMIT`, the video as a base64 ``<video>``
source (a larger video is linked by its relative path, and the report says so). It needs no
JavaScript and names no external URL, so it opens from a mail attachment or an archive as it
is. Standard library only (``html.escape``, ``base64``).

API::

    from evaluation.report import write_html_report
    write_html_report(out_dir, "Experiment noise", [
        {"heading": "Outcome", "verdicts": ["PASS polarization: ...", {"outcome": "FAIL", "line": "..."}]},
        {"heading": "Table", "tables": [{"rows": [{"sigma_deg": 0, "success_rate": 1.0}]}]},
        {"heading": "Figures", "figures": ["noise_sweep.png", ("noise_timeseries.png", "caption")]},
        {"heading": "Video", "video": "side_by_side.mp4"},
    ])

A section is a dict; every key but ``heading`` is optional and shown in this order:
``lead`` (one verdict line, first), ``text`` (a paragraph or a list of them), ``items`` (a bullet list), ``verdicts`` (lines that
start with PASS / FAIL / INCONCLUSIVE / WARN, or dicts with ``outcome`` and ``line``; each
coloured by its outcome, HTML class ``verdict verdict-<outcome>``), ``tables`` (each
``{"rows": [dict, ...]}`` with optional ``headers`` and ``caption``, or ``{"headers": [...],
"rows": [[...], ...]}``), ``figures`` (paths, or (path, caption) pairs) and ``video`` (a path or a
(path, caption) pair). A relative path names a file in ``out_dir`` (``"noise_sweep.png"``), unless
``out_dir`` is relative too and the path already starts with it (``"demo_out/validation/validation.png"``
for ``out_dir`` ``demo_out/validation``: a path built from a relative output folder, relative to the
working directory).

:func:`write_validation_report` and :func:`write_experiment_report` build the sections of
``pssim validate`` and ``pssim experiment``.
"""

from __future__ import annotations

import base64
import html
import math
import os
from pathlib import Path
from typing import Any, Iterable, Sequence

from pssim.fileio import atomic_write_text

#: outcomes a verdict line can start with (its colour and HTML class)
OUTCOMES = ("PASS", "FAIL", "INCONCLUSIVE", "WARN")
#: videos up to this many bytes are embedded; larger ones are linked by relative path
VIDEO_EMBED_LIMIT = 25 * 1024 * 1024
REPORT_NAME = "report.html"

_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".svg": "image/svg+xml",
         ".gif": "image/gif", ".mp4": "video/mp4", ".webm": "video/webm", ".ogv": "video/ogg"}

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;background:#f6f7f9;color:#1d232b}
main{max-width:1100px;margin:0 auto;padding:24px 28px 48px;background:#fff;min-height:100vh}
h1{font-size:1.5em;margin:0 0 4px}h2{font-size:1.15em;margin:28px 0 8px;border-bottom:1px solid #dde1e6;padding-bottom:4px}
p.meta{color:#5b6470;font-size:.85em;margin:0 0 16px}p{line-height:1.45}
ul.items li{margin:2px 0;line-height:1.4}
ul.verdicts{list-style:none;padding:0;margin:8px 0}ul.lead li.verdict{font-size:1.05em;padding:8px 12px}
li.verdict{margin:4px 0;padding:5px 10px;border-left:6px solid #999;background:#f3f4f6;font-size:.92em;line-height:1.35}
li.verdict b.badge{display:inline-block;min-width:8.5em;font-weight:700}
.verdict-pass{border-color:#1a7f37!important;background:#e8f5ec!important}.verdict-pass b.badge{color:#1a7f37}
.verdict-fail{border-color:#cf222e!important;background:#fdecec!important}.verdict-fail b.badge{color:#cf222e}
.verdict-inconclusive{border-color:#b08800!important;background:#fff8dc!important}
.verdict-inconclusive b.badge{color:#8a6a00}
.verdict-warn{border-color:#d4731a!important;background:#fff1e5!important}.verdict-warn b.badge{color:#b35900}
.verdict-none b.badge{color:#555}
div.scroll{overflow-x:auto;margin:8px 0 14px}
table{border-collapse:collapse;font-size:.85em}caption{text-align:left;font-weight:600;padding:4px 0;caption-side:top}
th,td{border:1px solid #d0d5db;padding:4px 8px;text-align:right;vertical-align:top;white-space:nowrap}
th{background:#eef1f4}td:first-child,th:first-child{text-align:left}tr:nth-child(even) td{background:#fafbfc}
figure{margin:12px 0 18px}figure img,figure video{max-width:100%;height:auto;border:1px solid #dde1e6}
figcaption{font-size:.85em;color:#5b6470;margin-top:4px}
p.note{font-size:.85em;color:#8a4b00;background:#fff6e8;padding:6px 10px;border-radius:3px}
"""


def _esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _data_uri(path: Path) -> str:
    mime = _MIME.get(path.suffix.lower(), "application/octet-stream")
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


def _cell(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        return f"{v:.4g}"
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):  # a numpy scalar
        try:
            return _cell(v.item())
        except (TypeError, ValueError):
            pass
    return str(v)


def outcome_of(line: str) -> str | None:
    """The outcome a verdict line starts with (PASS, FAIL, INCONCLUSIVE, WARN), or None."""
    head = str(line).strip().split(" ", 1)[0].rstrip(":.").upper()
    return head if head in OUTCOMES else None


def _verdict_html(v: Any) -> str:
    if isinstance(v, dict):
        line = str(v.get("line") or v.get("text") or "")
        outcome = str(v.get("outcome") or outcome_of(line) or "").upper() or None
    else:
        line = str(v)
        outcome = outcome_of(line)
    rest = line
    if outcome and line.strip().upper().startswith(outcome):
        rest = line.strip()[len(outcome):].lstrip(" :")
    cls = outcome.lower() if outcome in OUTCOMES else "none"
    badge = _esc(outcome or "NOTE")
    return f'<li class="verdict verdict-{cls}"><b class="badge">{badge}</b> {_esc(rest)}</li>'


def _table_html(t: dict) -> str:
    rows = list(t.get("rows") or [])
    headers = list(t.get("headers") or [])
    if rows and isinstance(rows[0], dict):
        if not headers:
            for r in rows:
                headers += [k for k in r if k not in headers]
        body = [[r.get(h) for h in headers] for r in rows]
    else:
        body = [list(r) for r in rows]
    out = ['<div class="scroll"><table>']
    if t.get("caption"):
        out.append(f"<caption>{_esc(t['caption'])}</caption>")
    if headers:
        out.append("<thead><tr>" + "".join(f"<th>{_esc(h)}</th>" for h in headers) + "</tr></thead>")
    out.append("<tbody>")
    for r in body:
        out.append("<tr>" + "".join(f"<td>{_esc(_cell(c))}</td>" for c in r) + "</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


def _pair(item: Any) -> tuple[Any, str]:
    if isinstance(item, (tuple, list)):
        return item[0], str(item[1]) if len(item) > 1 and item[1] else ""
    return item, ""


def _resolve(p: Any, out_dir: Path) -> Path:
    """The file a section names: absolute as given; relative: in ``out_dir``, unless it was built
    from a relative ``out_dir`` (``out_dir / "x.png"``, relative to the working directory)."""
    p = Path(p)
    if p.is_absolute():
        return p
    if not out_dir.is_absolute() and out_dir.parts and p.is_relative_to(out_dir):
        return p
    return out_dir / p


def _figure_html(item: Any, out_dir: Path) -> str:
    p, caption = _pair(item)
    path = _resolve(p, out_dir)
    if not path.is_file():
        return f'<p class="note">Figure {_esc(path.name)} was not written.</p>'
    cap = caption or path.name
    return (f'<figure><img alt="{_esc(path.name)}" src="{_data_uri(path)}">'
            f"<figcaption>{_esc(cap)}</figcaption></figure>")


def video_codec(path: Path) -> str | None:
    """The four-character code of an MP4's first sample description (``avc1`` = H.264, ``mp4v`` =
    MPEG-4 Part 2), or None when the file has none."""
    try:
        data = Path(path).read_bytes()
    except OSError:
        return None
    i = data.find(b"stsd")
    if i < 0 or len(data) < i + 20:
        return None
    code = data[i + 16:i + 20]
    return code.decode("ascii", "replace") if code.isalnum() else None


_CODEC_NOTE = {"avc1": "H.264: plays in browsers", "avc3": "H.264: plays in browsers",
               "hvc1": "H.265: some browsers only", "mp4v": "MPEG-4 Part 2 (mp4v): most browsers will not play it; "
               "open the file in a video player such as VLC or mpv", "vp09": "VP9", "av01": "AV1"}


def _video_html(item: Any, out_dir: Path, limit: int) -> str:
    p, caption = _pair(item)
    path = _resolve(p, out_dir)
    if not path.is_file():
        return f'<p class="note">Video {_esc(path.name)} was not written.</p>'
    size = path.stat().st_size
    code = video_codec(path)
    codec = f"codec {_CODEC_NOTE.get(code, code)}" if code else "codec unknown"
    cap = (caption + "; " if caption else "") + f"{path.name}, {size / 1e6:.1f} MB, {codec}"
    if size <= limit:
        mime = _MIME.get(path.suffix.lower(), "video/mp4")
        return (f'<figure><video controls muted loop preload="metadata"><source type="{mime}" '
                f'src="{_data_uri(path)}">Your browser cannot show this video.</video>'
                f"<figcaption>{_esc(cap)} (embedded)</figcaption></figure>")
    rel = os.path.relpath(path, out_dir)
    return (f'<p class="note">The video is {size / 1e6:.1f} MB, over the {limit / 1e6:.0f} MB this report embeds, '
            f'so it is linked, not embedded: <a href="{_esc(Path(rel).as_posix())}">{_esc(rel)}</a> ({_esc(codec)}).'
            "</p>")


def render_html(title: str, sections: Sequence[dict], out_dir: Path, *, meta: str = "",
                video_limit: int = VIDEO_EMBED_LIMIT) -> str:
    """The report's HTML text (what :func:`write_html_report` writes)."""
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             '<meta name="viewport" content="width=device-width, initial-scale=1">',
             f"<title>{_esc(title)}</title><style>{_CSS}</style></head><body><main>",
             f"<h1>{_esc(title)}</h1>"]
    if meta:
        parts.append(f'<p class="meta">{_esc(meta)}</p>')
    for sec in sections:
        parts.append("<section>")
        if sec.get("heading"):
            parts.append(f"<h2>{_esc(sec['heading'])}</h2>")
        if sec.get("lead"):
            parts.append('<ul class="verdicts lead">' + _verdict_html(sec["lead"]) + "</ul>")
        text = sec.get("text")
        for para in ([text] if isinstance(text, str) else (text or [])):
            parts.append(f"<p>{_esc(para)}</p>")
        if sec.get("items"):
            parts.append('<ul class="items">' + "".join(f"<li>{_esc(i)}</li>" for i in sec["items"]) + "</ul>")
        if sec.get("verdicts"):
            parts.append('<ul class="verdicts">' + "".join(_verdict_html(v) for v in sec["verdicts"]) + "</ul>")
        for t in sec.get("tables") or ():
            parts.append(_table_html(t))
        for f in sec.get("figures") or ():
            parts.append(_figure_html(f, out_dir))
        if sec.get("video"):
            parts.append(_video_html(sec["video"], out_dir, video_limit))
        if sec.get("note"):
            parts.append(f'<p class="note">{_esc(sec["note"])}</p>')
        parts.append("</section>")
    parts.append("</main></body></html>")
    return "\n".join(parts) + "\n"


def write_html_report(out_dir: str | Path, title: str, sections: Sequence[dict], *, filename: str = REPORT_NAME,
                      meta: str | None = None, video_limit: int = VIDEO_EMBED_LIMIT) -> Path:
    """Write one self-contained HTML report into ``out_dir`` (atomically); returns its path.

    ``meta``: the grey line under the title (default: pssim's version and the time).
    """
    out_dir = Path(out_dir)
    if meta is None:
        from pssim import __version__
        from pssim.policy import utc_now

        meta = f"written by pssim {__version__} at {utc_now()}"
    path = out_dir / filename
    atomic_write_text(path, render_html(title, sections, out_dir, meta=meta, video_limit=video_limit))
    return path


# -- validation -----------------------------------------------------------------------------------
def validation_sections(report: dict, png: str | Path | None = None, video: str | Path | None = None) -> list[dict]:
    """The sections of a validation report (:func:`evaluation.validate.validate`'s dict)."""
    from .validate.common import fmt_num
    from .validate.writing import COMPARED, PHYSICS_FIGURES, fmt_stat, markdown_report  # the tables validation.md shows

    agg = report["aggregate"]
    # the setting bullets are validation.md's, without Markdown marks
    md = markdown_report(report).splitlines()
    end = md.index("## Verdicts") if "## Verdicts" in md else len(md)
    items = [ln[2:].replace("`", "") for ln in md[:end] if ln.startswith("- ")]
    secs: list[dict] = [
        {"heading": "Outcome", "lead": {"outcome": report["outcome"], "line": f"{report['outcome']} overall"},
         "text": report.get("summary", ""), "items": items},
        {"heading": "Verdicts",
         "text": "PASS: the 95% interval lies inside the tolerance; FAIL: wholly outside; INCONCLUSIVE: it "
                 "straddles the tolerance, or the figure cannot be decided.",
         "verdicts": [{"outcome": v["outcome"], "line": v["line"]} for v in report["verdicts"]]},
    ]
    cal = report.get("calibration")
    if cal:
        secs.append({"heading": f"Calibration of the robot ({cal.get('verdict') or 'n/a'})",
                     "verdicts": list(cal.get("lines", []))})
    if png is not None:
        secs.append({"heading": "Time series", "figures": [(png, "polarization, elongation and distance to the "
                     "target over time in both worlds (thin: each seed; thick: mean); dashed: median first arrival; "
                     "grey band: the twin's steady window")]})
    if video is not None:
        secs.append({"heading": "Video", "video": (video, "the point-agent twin (left) and the PyBullet run "
                                                          "(right), time-aligned by control step")})
    side = [[label, fmt_stat(agg["kinematic"].get(key), unit), fmt_stat(agg["pybullet"].get(key), unit)]
            for key, label, unit in COMPARED]
    side.append(["mean forward speed, navigating", fmt_stat(agg["kinematic"].get("nav_mean_speed_m_s"), "m/s"),
                 fmt_stat(agg["pybullet"].get("nav_mean_speed_m_s"), "m/s")])
    side.append(["closest pair, 5th percentile, navigating",
                 fmt_stat(agg["kinematic"].get("nav_min_centre_distance_p5_m"), "m"),
                 fmt_stat(agg["pybullet"].get("nav_min_centre_distance_p5_m"), "m")])
    phys = [[label, fmt_stat(agg["pybullet"].get("nav_" + key)), fmt_stat(agg["pybullet"].get(key))] for key, label in PHYSICS_FIGURES]
    phys.append(["wall time per seed, s", "", fmt_stat(agg["pybullet"].get("wall_s"))])
    secs.append({"heading": "Tables", "tables": [
        {"caption": "Side by side (mean ± sample sd over seeds, median and range)",
         "headers": ["metric", "point agents", "PyBullet"], "rows": side},
        {"caption": "Physics only", "headers": ["metric", "PyBullet, navigation (until the first arrival)",
                                                "PyBullet, whole run"], "rows": phys}],
        "text": "Tolerances: " + ", ".join(f"{k} {fmt_num(v)}" for k, v in report["tolerances"].items()) + "."})
    if report.get("prepared_changes"):
        secs.append({"heading": "Changes made to load the URDF (a prepared copy; the file itself is untouched)",
                     "items": list(report["prepared_changes"])})
    return secs


def write_validation_report(report: dict, out_dir: str | Path, *, png: str | Path | None = None,
                            video: str | Path | None = None, video_limit: int = VIDEO_EMBED_LIMIT) -> Path:
    """``report.html`` of a validation run: outcome and paragraph, verdicts, calibration, the
    figure, the video (when given), the tables.

    ``png`` and ``video`` are paths as the caller holds them (absolute, or relative to the working
    directory, e.g. ``demo_out/side_by_side.mp4``), not relative to ``out_dir``."""
    name = report["robot"]["name"]
    png = None if png is None else Path(png).absolute()
    video = None if video is None else Path(video).absolute()
    return write_html_report(out_dir, f"Validation of a shared H-matrix on {name}: point agents vs PyBullet",
                             validation_sections(report, png, video), video_limit=video_limit)


# -- experiments ------------------------------------------------------------------------------------
def experiment_table(table: list[dict]) -> dict:
    """The table as shown: setting columns, then each figure as ``median [lo, hi]`` (true/false
    figures as their rate)."""
    if not table:
        return {"headers": [], "rows": []}
    keys: list[str] = []
    for t in table:
        keys += [k for k in t if k not in keys]
    figures = [k for k in keys if k + "_lo" in keys]
    skip = {k for f in figures for k in (f + "_lo", f + "_hi", f + "_rate")}
    setting = [k for k in keys if k not in figures and k not in skip]
    headers = setting + [f + " (rate)" if f + "_rate" in keys else f for f in figures]

    def cell(t: dict, f: str) -> str:
        if f + "_rate" in keys:
            return _cell(t.get(f + "_rate"))
        v = t.get(f)
        if v is None:
            return "–"
        lo, hi = t.get(f + "_lo"), t.get(f + "_hi")
        return _cell(v) + ("" if lo is None or hi is None or lo == hi else f" [{_cell(lo)}, {_cell(hi)}]")

    rows = [[_cell(t.get(k)) for k in setting] + [cell(t, f) for f in figures] for t in table]
    return {"headers": headers, "rows": rows,
            "caption": "median over runs and seeds [2.5th, 97.5th percentile]; n: rows per setting"}


def _items(d: dict[str, Any]) -> Iterable[str]:
    for k, v in d.items():
        if isinstance(v, (dict, list)) and len(str(v)) > 200:
            continue
        yield f"{k}: {v}"


def write_experiment_report(out_dir: str | Path, name: str, summary: dict[str, Any], table: list[dict],
                            files: dict[str, str]) -> Path:
    """``report.html`` of an experiment: the setting, notes (as WARN lines where they say so),
    the table, every figure it wrote."""
    out_dir = Path(out_dir)
    secs: list[dict] = [{"heading": "Setting", "text": summary.get("statistic", ""),
                         "items": list(_items(summary.get("scale", {})))}]
    notes = [str(n) for n in summary.get("notes", [])]
    if notes:
        secs.append({"heading": "Notes", "verdicts": [n if n.split(" ", 1)[0] in OUTCOMES else {"line": n}
                                                      for n in notes]})
    secs.append({"heading": "Table", "tables": [experiment_table(table)],
                 "text": "All figures per setting are in table.csv, one row per run in per_seed.csv, "
                         "everything in summary.json."})
    pngs = [f for f in files.values() if str(f).lower().endswith(".png")]
    if pngs:
        secs.append({"heading": "Figures", "figures": pngs})
    if "dqn" in summary and isinstance(summary["dqn"], dict):
        secs.append({"heading": "DQN", "items": list(_items({k: v for k, v in summary["dqn"].items()
                                                              if not isinstance(v, (dict, list))}))})
    return write_html_report(out_dir, f"Experiment {name}", secs)


__all__ = ["write_html_report", "render_html", "write_validation_report", "validation_sections",
           "write_experiment_report", "experiment_table", "video_codec", "outcome_of", "OUTCOMES",
           "VIDEO_EMBED_LIMIT", "REPORT_NAME"]
