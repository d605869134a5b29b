"""report.html (evaluation.report): one self-contained page per validation or experiment run,
parsed back with html.parser; and the training figure's parts."""

import base64
import csv
from pathlib import Path
from html.parser import HTMLParser

import numpy as np
import pytest

from evaluation.report import VIDEO_EMBED_LIMIT, render_html, write_html_report

PNG = b"\x89PNG\r\n\x1a\n"


class Parts(HTMLParser):
    """What a report holds: title, headings, verdict classes, table headers, images, videos, links."""

    def __init__(self):
        super().__init__()
        self.title, self.h1, self.h2 = "", [], []
        self.verdicts: list[tuple[str, str]] = []  # (class, text)
        self.tables: list[list[str]] = []
        self.images, self.videos, self.sources, self.links, self.scripts = [], [], [], [], 0
        self.attrs: list[tuple[str, str, str]] = []
        self._stack: list[tuple[str, dict]] = []
        self._text: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.attrs += [(tag, k, v or "") for k, v in attrs]
        if tag in ("title", "h1", "h2", "li", "th"):
            self._stack.append((tag, a))
            self._text = []
        if tag == "table":
            self.tables.append([])
        if tag == "img":
            self.images.append(a.get("src", ""))
        if tag == "video":
            self.videos.append(a)
        if tag == "source":
            self.sources.append(a.get("src", ""))
        if tag == "a":
            self.links.append(a.get("href", ""))
        if tag == "script":
            self.scripts += 1

    def handle_endtag(self, tag):
        if self._stack and self._stack[-1][0] == tag:
            _, a = self._stack.pop()
            text = " ".join("".join(self._text).split())
            if tag == "title":
                self.title = text
            elif tag == "h1":
                self.h1.append(text)
            elif tag == "h2":
                self.h2.append(text)
            elif tag == "th":
                self.tables[-1].append(text)
            elif tag == "li" and "verdict" in (a.get("class") or "").split():
                self.verdicts.append((a["class"], text))

    def handle_data(self, data):
        self._text.append(data)


def parse(path) -> Parts:
    p = Parts()
    p.feed(open(path, encoding="utf-8").read())
    return p


def external_references(parts: Parts) -> list[str]:
    """Every attribute that would fetch or link something outside the file (src not data:, an
    absolute or protocol-relative URL anywhere, CSS url())."""
    bad = []
    for tag, key, val in parts.attrs:
        v = val.strip().lower()
        if key == "src" and not v.startswith("data:"):
            bad.append(f"{tag} src={val[:40]}")
        elif key in ("href", "poster", "srcset", "action") and (v.startswith(("http:", "https:", "//"))
                                                                 or key != "href"):
            bad.append(f"{tag} {key}={val[:40]}")
    return bad


def png_decodes(src: str) -> bool:
    head, _, data = src.partition(",")
    return head == "data:image/png;base64" and base64.b64decode(data)[:8] == PNG


@pytest.fixture()
def png_file(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot([0, 1], [0, 1])
    path = tmp_path / "fig.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def test_report_holds_every_part_and_nothing_external(tmp_path, png_file):
    video = tmp_path / "clip.mp4"
    video.write_bytes(b"\x00\x00\x00\x18ftypisom" + b"\x00" * 8 + b"stsd" + b"\x00" * 8 + b"\x00\x00\x00\x50avc1")
    path = write_html_report(tmp_path, "A <title> & more", [
        {"heading": "Verdicts", "text": "why", "verdicts": ["PASS polarization: inside", "FAIL contacts: 3",
                                                             {"outcome": "INCONCLUSIVE", "line": "INCONCLUSIVE x"},
                                                             "WARN drift", "a plain note"]},
        {"heading": "Table", "tables": [{"rows": [{"metric": "a", "value": 1.23456}, {"metric": "b", "value": None}]}]},
        {"heading": "Figures", "figures": [png_file, ("missing.png", "never written")]},
        {"heading": "Video", "video": video},
    ])
    assert path == tmp_path / "report.html"
    parts = parse(path)
    assert parts.title == "A <title> & more" and parts.h1 == ["A <title> & more"]
    assert parts.h2 == ["Verdicts", "Table", "Figures", "Video"]
    classes = [c for c, _ in parts.verdicts]
    assert classes == ["verdict verdict-pass", "verdict verdict-fail", "verdict verdict-inconclusive",
                       "verdict verdict-warn", "verdict verdict-none"]
    assert parts.verdicts[1][1] == "FAIL contacts: 3"
    assert parts.tables == [["metric", "value"]]
    assert len(parts.images) == 1 and png_decodes(parts.images[0])
    assert len(parts.videos) == 1 and "controls" in parts.videos[0]
    assert len(parts.sources) == 1 and base64.b64decode(parts.sources[0].split(",", 1)[1]) == video.read_bytes()
    text = path.read_text()
    assert "missing.png was not written" in text and "H.264" in text and "1.235" in text
    assert external_references(parts) == [] and parts.scripts == 0
    assert "http:" not in text and "https:" not in text and "url(" not in text


def test_the_external_reference_check_can_fail(tmp_path):
    parts = Parts()
    parts.feed('<img src="fig.png"><a href="https://example.org/x">x</a><video poster="p.png"></video>'
               '<img src="data:image/png;base64,AAAA">')
    assert len(external_references(parts)) == 3
    assert not png_decodes("data:image/png;base64," + base64.b64encode(b"GIF89a...").decode())


def test_a_large_video_is_linked_and_said_so(tmp_path):
    video = tmp_path / "big.mp4"
    video.write_bytes(b"\x00" * 2000)
    text = render_html("t", [{"heading": "Video", "video": video}], tmp_path, video_limit=1000)
    parts = Parts()
    parts.feed(text)
    assert parts.videos == [] and parts.links == ["big.mp4"] and "linked, not embedded" in text
    assert VIDEO_EMBED_LIMIT >= 10 * 1024 * 1024


def test_validate_writes_report_html(tmp_path):
    from evaluation.validate import FILES, validate
    from pssim.policy import Policy, target_seeking_H

    video = tmp_path / "side_by_side.mp4"
    video.write_bytes(b"\x00\x00\x00\x10stsd\x00\x00\x00\x00\x00\x00\x00\x01\x00\x00\x00\x50mp4v" + b"\x00" * 64)
    pol = Policy(target_seeking_H(15, turn=1, follow_neighbours_when_ahead=True))
    rep = validate(pol, "epuck", n=8, seeds=1, steps=30, out_dir=tmp_path / "val", progress=False,
                   short_run="warn", calibrate=False, video=video)
    assert "report.html" in FILES and rep["files"]["html"] == str(tmp_path / "val" / "report.html")
    parts = parse(rep["files"]["html"])
    assert parts.title.startswith("Validation of a shared H-matrix on")
    assert {"Outcome", "Verdicts", "Time series", "Video", "Tables"} <= set(parts.h2)
    # every verdict line of the report, coloured by its outcome, and the overall line
    lines = [v["line"] for v in rep["verdicts"]]
    assert len(parts.verdicts) == len(lines) + 1
    assert parts.verdicts[0] == (f"verdict verdict-{rep['outcome'].lower()}", f"{rep['outcome']} overall")
    for (cls, text), v in zip(parts.verdicts[1:], rep["verdicts"]):
        assert cls == f"verdict verdict-{v['outcome'].lower()}" and text == " ".join(v["line"].split())
    assert ["metric", "point agents", "PyBullet"] in parts.tables
    assert len(parts.images) == 1 and png_decodes(parts.images[0])
    assert len(parts.videos) == 1 and len(parts.sources) == 1
    assert "mp4v" in open(rep["files"]["html"]).read()  # the codec is named, with what it means for browsers
    assert external_references(parts) == [] and parts.scripts == 0


def test_a_relative_output_folder_embeds_every_figure_and_the_video(tmp_path, monkeypatch):
    """Issue 26, defect 1: ``pssim demo --out demo_out`` (relative) wrote a report that said its
    figure and video "were not written" (their working-directory paths were joined onto the
    output folder). Validate into a relative folder from another working directory, the video
    given as the demo gives it (relative to the working directory)."""
    import base64 as b64

    from evaluation.validate import validate
    from pssim.policy import Policy, target_seeking_H

    work = tmp_path / "elsewhere"
    work.mkdir()
    monkeypatch.chdir(work)
    out = Path("demo_out")
    out.mkdir()
    video = out / "side_by_side.mp4"
    mp4 = b"\x00\x00\x00\x10stsd\x00\x00\x00\x00\x00\x00\x00\x01\x00\x00\x00\x50avc1" + b"\x07" * 64
    video.write_bytes(mp4)
    pol = Policy(target_seeking_H(15, turn=1, follow_neighbours_when_ahead=True))
    rep = validate(pol, "epuck", n=8, seeds=1, steps=30, out_dir=out / "validation", progress=False,
                   short_run="warn", calibrate=False, video=video)
    html_path = Path(rep["files"]["html"])
    assert html_path.resolve() == (work / "demo_out" / "validation" / "report.html")
    text = html_path.read_text(encoding="utf-8")
    parts = parse(html_path)
    assert "was not written" not in text
    # the one figure (validation.png) and the video, embedded byte for byte
    assert len(parts.images) == 1 and png_decodes(parts.images[0])
    assert b64.b64decode(parts.images[0].partition(",")[2]) == (out / "validation" / "validation.png").read_bytes()
    assert len(parts.videos) == 1 and len(parts.sources) == 1 and parts.links == []
    assert b64.b64decode(parts.sources[0].partition(",")[2]) == mp4
    assert external_references(parts) == []


def test_relative_section_paths_resolve_in_the_output_folder(tmp_path, monkeypatch, png_file):
    """A bare name is a file of the output folder; a path built from a relative output folder
    (``out / "x.png"``) names the same file, not ``out / out / "x.png"``."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "fig.png").write_bytes(png_file.read_bytes())
    for name in ("fig.png", Path("run") / "fig.png", tmp_path / "run" / "fig.png"):
        text = render_html("t", [{"heading": "F", "figures": [name]}], Path("run"))
        parts = Parts()
        parts.feed(text)
        assert len(parts.images) == 1 and png_decodes(parts.images[0]), name


def test_experiment_writes_report_html(tmp_path):
    from evaluation import experiments as E
    from pssim.config import load_preset
    from pssim.policy import Policy, target_seeking_H

    cfg = load_preset("paper").replace(agent={"k": 3}, scenario={"N": 8, "R0": 30.0})
    r = E.noise_robustness(tmp_path / "n", [0, 20], policy=Policy(target_seeking_H(), k=3), cfg=cfg, seeds=2,
                           steps=40, progress=False)
    assert r["files"]["report"] == "report.html"
    parts = parse(tmp_path / "n" / "report.html")
    assert parts.title == "Experiment noise" and {"Setting", "Table", "Figures"} <= set(parts.h2)
    headers = parts.tables[0]
    assert headers[0] == "sigma_deg" and "elongation_steady" in headers and "success (rate)" in headers
    assert len(parts.images) == 2 and all(png_decodes(s) for s in parts.images)
    assert external_references(parts) == [] and parts.scripts == 0


def _write_log(path, episodes, rng):
    path.parent.mkdir(parents=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["episode", "mean_reward", "entropy", "certainty", "final_polarization", "final_mean_distance",
                    "seconds"])
        for ep in range(1, episodes + 1):
            w.writerow([ep, 0.1 * ep + rng.normal(0, 0.05), 2.7 - 0.01 * ep, 0.2 + 0.01 * ep, 0.9, 10.0, 0.1])


def test_training_figure_has_title_legend_and_both_curves(tmp_path):
    import matplotlib.pyplot as plt

    from evaluation.figures import plot_training, training_figure

    rng = np.random.default_rng(0)
    logs = [tmp_path / f"run_{i:03d}" / "log.csv" for i in range(3)]
    for lp in logs:
        _write_log(lp, 20, rng)
    fig = training_figure(logs)
    try:
        assert "3 runs" in fig.get_suptitle()
        assert fig.legends and "median over 3 runs" in [t.get_text() for t in fig.legends[0].get_texts()]
        ylabels = [ax.get_ylabel() for ax in fig.axes]
        assert ylabels[:2] == ["mean reward per agent-step", "average entropy (nats)"]
        assert fig.axes[-1].get_xlabel() == "episode"
        for ax, key in zip(fig.axes[:2], ("mean_reward", "entropy")):
            assert len(ax.lines) == 1 and len(ax.collections) == 1  # the median and its band
            vals = np.array([[float(r[key]) for r in csv.DictReader(open(lp))] for lp in logs])
            np.testing.assert_allclose(ax.lines[0].get_ydata(), np.median(vals, axis=0))
    finally:
        plt.close(fig)
    fig = training_figure(logs, certainty=False)
    assert len(fig.axes) == 2
    plt.close(fig)
    out = plot_training(logs, tmp_path / "training.png")
    assert out.read_bytes()[:8] == PNG
