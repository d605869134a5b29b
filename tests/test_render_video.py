"""Video writer: decodes back with the expected frames and size, codecs, atomic writes, bad input."""
import os

import numpy as np
import pytest

from evaluation.render.video import VideoError, VideoWriter, read_video, resolve_codec


def _frames(n, w=64, h=48):
    for i in range(n):
        f = np.zeros((h, w, 3), np.uint8)
        f[:, : (i * 3) % w + 1] = (40, 200, 90)
        yield f


@pytest.mark.parametrize("name,codec", [("a.mp4", None), ("a.avi", "mjpg"), ("a.avi", "xvid"), ("a.mkv", "ffv1")])
def test_written_video_decodes_back(tmp_path, name, codec):
    path = tmp_path / name
    with VideoWriter(path, (64, 48), 10, codec) as w:
        for f in _frames(12):
            w.write(f)
    frames, fps = read_video(path)
    assert len(frames) == 12 and frames[0].shape == (48, 64, 3)
    assert frames[-1].mean() > 5  # not blank
    assert [p.name for p in tmp_path.iterdir()] == [name]  # no temporary file left


def test_error_leaves_no_partial_file(tmp_path):
    path = tmp_path / "run.mp4"
    with pytest.raises(RuntimeError):
        with VideoWriter(path, (64, 48), 10) as w:
            w.write(next(_frames(1)))
            raise RuntimeError("rendering failed")
    assert list(tmp_path.iterdir()) == []


def test_bad_inputs(tmp_path):
    with pytest.raises(VideoError, match="positive"):
        VideoWriter(tmp_path / "a.mp4", (0, 48))
    with pytest.raises(VideoError, match="positive"):
        VideoWriter(tmp_path / "a.mp4", (64, -2))
    with pytest.raises(VideoError, match="unknown codec"):
        VideoWriter(tmp_path / "a.mp4", (64, 48), codec="nope")
    with pytest.raises(VideoError, match="writes"):
        resolve_codec("a.mp4", "mjpg")
    with pytest.raises(VideoError, match="does not exist"):
        VideoWriter(tmp_path / "missing" / "a.mp4", (64, 48))
    (tmp_path / "exists.mp4").write_bytes(b"x")
    with pytest.raises(VideoError, match="--force"):
        VideoWriter(tmp_path / "exists.mp4", (64, 48))
    assert (tmp_path / "exists.mp4").read_bytes() == b"x"


def test_codec_that_cannot_open_is_a_clear_error(tmp_path):
    # H.264 does not open with opencv-python-headless here (physics.md); if some build can, fine
    try:
        w = VideoWriter(tmp_path / "a.mp4", (64, 48), codec="avc1")
    except VideoError as exc:
        assert "cannot be opened" in str(exc) and "mp4v" in str(exc)
        assert list(tmp_path.iterdir()) == []
    else:
        w.abort()


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_unwritable_folder(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        with pytest.raises(VideoError, match="not writable"):
            VideoWriter(d / "a.mp4", (64, 48))
    finally:
        d.chmod(0o700)
