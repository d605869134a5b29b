"""What the fuzzer of tests/test_fuzz_cli.py found in preset files and training folders (issue 25),
one test each: every case was a traceback, a resume that changed the folder it then refused, or a
resume that went on from a folder it could not continue."""

from __future__ import annotations

import json
import shutil

import pytest

from pssim.config import Config, ConfigError, load_preset
from pssim.training import TrainingDirError, train

TINY = """
[agent]
k = 2
m = 5
[scenario]
N = 4
R0 = 30.0
target = [60.0, 60.0]
steps = 15
[training]
episodes = 3
runs = 1
snapshots = [1]
checkpoint_every = 1
"""


def preset(tmp_path, text: str):
    f = tmp_path / "p.toml"
    f.write_text(text)
    return f


# -- preset and config files ----------------------------------------------------------------------
@pytest.mark.parametrize("value", ["[" * 5000 + "1" + "]" * 5000, "{a = " * 5000 + "1" + "}" * 5000,
                                   "[" * 40 + "1" + "]" * 40])
def test_a_deeply_nested_preset_is_one_line(tmp_path, value):
    """Was RecursionError (in tomllib, or in the repr of the value for the message)."""
    with pytest.raises(ConfigError, match="nested too deeply"):
        load_preset(preset(tmp_path, TINY.replace("eta", "x") + f"\n[physics]\nhz = {value}\n"))


def test_a_huge_preset_is_refused_by_its_size(tmp_path, monkeypatch):
    """Was read whole (20 MB: 15 s in tomllib)."""
    f = preset(tmp_path, TINY + 'description = "' + "d" * 2_000_000 + '"\n')
    with pytest.raises(ConfigError, match="over the limit of 1048576 bytes"):
        load_preset(f)
    monkeypatch.setenv("PSSIM_MAX_CONFIG_BYTES", "100")
    with pytest.raises(ConfigError, match="PSSIM_MAX_CONFIG_BYTES"):
        load_preset(preset(tmp_path, TINY))


def test_a_preset_that_is_not_utf8_is_one_line(tmp_path):
    f = tmp_path / "p.toml"
    f.write_bytes(TINY.encode() + b"\xff\xfe")
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_preset(f)


@pytest.mark.parametrize("line, match", [
    ("eta = " + "9" * 400, "eta = an integer of about 400 digits is out of range"),  # was OverflowError
    ("eta = " + "9" * 5000, "not valid TOML"),  # was ValueError (the 4300-digit limit)
    ("eta = 9223372036854775808", "out of range"),
])
def test_huge_integers_in_a_preset_are_one_line(tmp_path, line, match):
    with pytest.raises(ConfigError, match=match):
        load_preset(preset(tmp_path, TINY.replace("k = 2", f"k = 2\n{line}")))


def test_snapshots_are_episode_numbers_not_booleans():
    """``snapshots = [true]`` was a snapshot at episode 1."""
    with pytest.raises(ConfigError, match="snapshots"):
        Config.from_dict({"training": {"snapshots": [True]}})


def test_integers_are_64_bit_and_floats_finite():
    with pytest.raises(ConfigError, match="seed = .* out of range"):
        Config.from_dict({"training": {"seed": 2 ** 70}})
    with pytest.raises(ConfigError, match="arrival_radius must be a finite number"):  # was accepted
        Config.from_dict({"scenario": {"arrival_radius": float("inf")}})


@pytest.mark.parametrize("section, key, val, match", [
    ("scenario", "min_separation", 1e308, "do not fit|within 1e"),  # was OverflowError (34, 'Numerical result out of range')
    ("scenario", "target", ["a", 1.0], "two finite numbers"),  # was ValueError
    ("scenario", "target", [True, 1.0], "two finite numbers"),  # was taken as (1.0, 1.0)
    ("scenario", "target", [10 ** 400, 1.0], "two finite numbers"),  # was OverflowError
    ("arena", "wall_center_m", [10 ** 400, 0.0], "finite numbers"),  # was OverflowError
    ("scenario", "R0", 1e308, "within 1e"),  # was an OverflowError in evaluate's trajectory figure
    ("scenario", "target", [1e300, 0.0], "within 1e"),
    ("scenario", "dt", 1e308, "a step of v"),  # was a RuntimeWarning (inf positions) in evaluate
])
def test_scenario_and_arena_numbers_are_checked_without_a_traceback(section, key, val, match):
    with pytest.raises(ConfigError, match=match):
        Config.from_dict({section: {key: val}})


@pytest.mark.parametrize("val", [float("nan"), [1.0, float("-inf")], 2 ** 64])
def test_robot_and_physics_tables_hold_finite_numbers(val):
    """A NaN in [robot] was kept, and printed as NaN by ``pssim presets F --json``."""
    with pytest.raises(ConfigError, match=r"\[robot\]"):
        Config.from_dict({"robot": {"wheel_radius_m": val}})


# -- training folders -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("trained")
    train(load_preset(preset(d, TINY)), d / "t", progress=False)
    return d / "t"


def folder(trained, tmp_path):
    out = tmp_path / "t"
    shutil.copytree(trained, out)
    return out


def files(out):
    return {str(p.relative_to(out)): p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != ".pssim-lock"}


def resume_refused(out, match, episodes=5):
    cfg = load_preset(preset(out.parent, TINY))
    before = files(out)
    with pytest.raises(TrainingDirError, match=match) as ei:
        train(cfg.replace(training={"episodes": episodes}), out, resume=True, progress=False)
    assert "\n" not in str(ei.value)
    assert files(out) == before  # the manifest and config.toml were rewritten before the run failed
    return str(ei.value)


@pytest.mark.parametrize("text", ['{"episodes_done": 3, "H": ' + "[" * 100_000 + "]" * 100_000 + "}",
                                  "[" * 5000 + "]" * 5000])
def test_a_deeply_nested_checkpoint_is_one_line(trained, tmp_path, text):
    """Was RecursionError."""
    out = folder(trained, tmp_path)
    (out / "run_000" / "checkpoint.json").write_text(text)
    resume_refused(out, "checkpoint")


@pytest.mark.parametrize("H", [[[True, 1, 1, 1, 1]] + [[1, 1, 1, 1, 1]] * 8, [[1, 1, 1, 1, 1]] * 8 + [[1]]])
def test_checkpoint_H_must_be_9_rows_of_m_numbers(trained, tmp_path, H):
    """``true`` was taken as 1.0."""
    out = folder(trained, tmp_path)
    (out / "run_000" / "checkpoint.json").write_text(json.dumps({"episodes_done": 3, "H": H}))
    resume_refused(out, "9 rows of m = 5 numbers")


@pytest.mark.parametrize("done", [-5, 2.5, "3", None])
def test_a_refused_checkpoint_leaves_the_manifest_and_config_as_they_were(trained, tmp_path, done):
    """The manifest gained a 'resumed' record and config.toml the grown episodes before the run
    found its checkpoint bad."""
    out = folder(trained, tmp_path)
    ck = out / "run_000" / "checkpoint.json"
    ck.write_text(json.dumps({**json.loads(ck.read_text()), "episodes_done": done}))
    resume_refused(out, "episodes_done")


def test_a_missing_log_is_refused(trained, tmp_path):
    """A fresh log was started: the resumed log lacked episodes 1..3, exit 0."""
    out = folder(trained, tmp_path)
    (out / "run_000" / "log.csv").unlink()
    resume_refused(out, "log.csv is missing but the checkpoint holds 3 episodes")


@pytest.mark.parametrize("op", ["swap", "episode", "header"])
def test_a_log_out_of_order_or_with_another_header_is_refused(trained, tmp_path, op):
    """Was kept as it was: the resumed log read 1, 2, 9223372036854775808, 4, 5, exit 0."""
    out = folder(trained, tmp_path)
    log = out / "run_000" / "log.csv"
    lines = log.read_text().splitlines(keepends=True)
    if op == "swap":
        lines[1], lines[2] = lines[2], lines[1]
    elif op == "episode":
        lines[3] = "9223372036854775808" + lines[3][1:]
    else:
        lines[0] = "episode,mean_reward\n"
    log.write_text("".join(lines))
    resume_refused(out, "header differs" if op == "header" else "not episodes 1 to 3 in order")


@pytest.mark.parametrize("junk", [b"\xff\xfe", b"X"])
def test_a_broken_probabilities_log_is_one_line(trained, tmp_path, junk):
    """Non-UTF-8 bytes were a UnicodeDecodeError; a broken header was kept and then a ValueError
    traceback in the training figure."""
    out = folder(trained, tmp_path)
    p = out / "run_000" / "probabilities.csv"
    p.write_bytes(p.read_bytes()[:20] + junk + p.read_bytes()[20:])
    resume_refused(out, "probabilities.csv")


@pytest.mark.parametrize("name, cell", [("probabilities.csv", "true"), ("probabilities.csv", "nan"),
                                        ("log.csv", "true")])
def test_a_log_cell_that_is_not_a_number_is_refused(trained, tmp_path, name, cell):
    """Was kept: the training figure then failed with a ValueError traceback (exit 1)."""
    out = folder(trained, tmp_path)
    p = out / "run_000" / name
    lines = p.read_text().splitlines(keepends=True)
    cells = lines[2].split(",")
    cells[3] = cell
    lines[2] = ",".join(cells)
    p.write_text("".join(lines))
    resume_refused(out, "row .* not")


@pytest.mark.parametrize("name", ["manifest.json", "config.toml"])
def test_a_deeply_nested_manifest_or_config_is_one_line(trained, tmp_path, name):
    out = folder(trained, tmp_path)
    (out / name).write_text("[" * 100_000 + "]" * 100_000 if name.endswith(".json")
                            else "a = " + "[" * 5000 + "]" * 5000 + "\n")
    resume_refused(out, "nested too deeply")


def test_resume_keeps_the_perception_section(tmp_path):
    """A resume trained on without [perception] (and [arena], [actuation], [faults], [safety]) and
    rewrote config.toml without it."""
    text = TINY + '[perception]\nmodel = "range_bearing"\nrange_m = 50.0\nbearing_noise_deg = 5.0\n'
    cfg = load_preset(preset(tmp_path, text))
    train(cfg, tmp_path / "t", progress=False)
    train(cfg.replace(training={"episodes": 4}), tmp_path / "t", resume=True, progress=False)
    man = json.loads((tmp_path / "t" / "manifest.json").read_text())
    assert man["config"]["perception"]["bearing_noise_deg"] == 5.0
    assert "bearing_noise_deg = 5.0" in (tmp_path / "t" / "config.toml").read_text()
