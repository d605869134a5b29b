"""pssim.fileio: the one output-folder helper and the one CSV writer."""
import csv

import pytest

from pssim.fileio import MARKER, OutputDirError, prepare_output_dir, write_csv

OWNED = ("summary.json", "figures")


def test_new_folder_is_created_and_marked(tmp_path):
    out = prepare_output_dir(tmp_path / "a" / "b", command="evaluate", owned=OWNED)
    assert out.is_dir() and (out / MARKER).exists()


def test_file_and_non_empty_folder_are_refused(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputDirError, match="is not a folder"):
        prepare_output_dir(tmp_path / "f", owned=OWNED)
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "notes.txt").write_text("mine")
    with pytest.raises(OutputDirError, match="exists and is not empty; choose another or use --force"):
        prepare_output_dir(tmp_path / "d", owned=OWNED)


def test_force_removes_only_pssims_own_files(tmp_path):
    out = prepare_output_dir(tmp_path / "o", command="evaluate", owned=OWNED)
    (out / "summary.json").write_text("{}")
    (out / "figures").mkdir()
    (out / "figures" / "a.png").write_text("png")
    (out / "notes.txt").write_text("mine")
    prepare_output_dir(out, force=True, command="evaluate", owned=OWNED)
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "notes.txt"])
    assert (out / "notes.txt").read_text() == "mine"


def test_force_never_overwrites_a_users_folder(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "summary.json").write_text("my results")
    with pytest.raises(OutputDirError, match="which pssim did not write"):
        prepare_output_dir(mine, force=True, owned=OWNED)
    assert (mine / "summary.json").read_text() == "my results" and not (mine / MARKER).exists()
    (mine / "summary.json").rename(mine / "thesis.tex")  # no collision: pssim writes beside it
    prepare_output_dir(mine, force=True, owned=OWNED)
    assert (mine / "thesis.tex").read_text() == "my results"


def test_write_csv_dicts_sequences_and_append(tmp_path):
    p = tmp_path / "t.csv"
    write_csv(p, [{"a": 1, "b": None, "c": [1, 2]}, {"a": 2.5, "d": "x"}])
    assert list(csv.reader(p.open())) == [["a", "b", "d"], ["1", "", ""], ["2.5", "", "x"]]
    log = tmp_path / "log.csv"
    write_csv(log, [], fields=["episode", "r"])
    write_csv(log, [[1, 0.1]], fields=["episode", "r"], append=True)
    write_csv(log, [[2, 0.2]], fields=["episode", "r"], append=True)
    assert log.read_text().splitlines() == ["episode,r", "1,0.1", "2,0.2"]
    write_csv(tmp_path / "e.csv", [])
    assert (tmp_path / "e.csv").read_text() == ""
    assert [q.name for q in tmp_path.iterdir() if q.name.startswith(".")] == []  # no temporary files left
