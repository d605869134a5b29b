"""Video writer: decodes back with the expected frames and size, codecs, atomic writes, bad input."""
import hashlib
import os
import threading

import cv2
import numpy as np
import pytest

from evaluation.render import video as video_mod
from evaluation.render.video import VideoError, VideoWriter, probe_video, read_video, resolve_codec


def _frames(n, w=64, h=48):
    for i in range(n):
        f = np.zeros((h, w, 3), np.uint8)
        f[:, : (i * 3) % w + 1] = (40, 200, 90)
        yield f


@pytest.mark.parametrize("name,codec", [("a.mp4", None), ("a.mp4", "mp4v"), ("a.avi", "mjpg"), ("a.avi", "xvid"),
                                        ("a.mkv", "ffv1"), ("a.mkv", "h264")])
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


def test_default_mp4_is_h264_and_decodes_back_with_pyav(tmp_path, caplog):
    path = tmp_path / "a.mp4"
    with caplog.at_level("WARNING"):
        with VideoWriter(path, (64, 48), 10) as w:
            for f in _frames(17):
                w.write(f)
    assert w.codec_name == "h264" and w.fallback_reason == ""
    assert not [r for r in caplog.records if r.levelname == "WARNING"]
    info = probe_video(path)
    assert info == {"codec": "h264", "width": 64, "height": 48, "frames": 17, "pix_fmt": "yuv420p"}
    frames, fps = read_video(path)  # OpenCV (what tests/test_demo.py uses) decodes it too
    assert len(frames) == 17 and fps == pytest.approx(10)
    assert abs(float(frames[-1][:, :40, 1].mean()) - 200) < 10  # the green bar came through


def _hide_pyav(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "av", None)  # "import av" now raises ImportError


def test_without_pyav_mp4_falls_back_to_mp4v_and_says_so(tmp_path, monkeypatch, caplog):
    _hide_pyav(monkeypatch)
    path = tmp_path / "a.mp4"
    with caplog.at_level("WARNING"):
        with VideoWriter(path, (64, 48), 10) as w:
            for f in _frames(5):
                w.write(f)
    assert w.codec_name == "mp4v" and "not installed" in w.fallback_reason
    assert any("mp4v" in r.getMessage() and "pip install av" in r.getMessage() for r in caplog.records
               if r.levelname == "WARNING")
    assert path.read_bytes()[4:8] == b"ftyp"
    monkeypatch.undo()
    assert probe_video(path)["codec"] == "mpeg4" and probe_video(path)["frames"] == 5


def test_asking_for_h264_without_pyav_is_a_clear_error(tmp_path, monkeypatch):
    _hide_pyav(monkeypatch)
    with pytest.raises(VideoError, match="needs PyAV.*pip install av.*--codec mp4v"):
        VideoWriter(tmp_path / "a.mp4", (64, 48), codec="h264")
    assert list(tmp_path.iterdir()) == []


def test_h264_without_libx264_falls_back(tmp_path, monkeypatch):
    monkeypatch.setattr(video_mod, "h264_encoder", lambda: (None, "PyAV has no libx264 H.264 encoder"))
    with VideoWriter(tmp_path / "a.mp4", (64, 48), 10) as w:
        w.write(next(_frames(1)))
    assert w.codec_name == "mp4v" and "libx264" in w.fallback_reason


def test_codec_that_cannot_open_is_a_clear_error(tmp_path, monkeypatch):
    # an OpenCV codec whose encoder does not open (simulated: a writer that is not opened)
    class _Closed:
        def __init__(self, *a):
            pass

        def isOpened(self):
            return False

        def release(self):
            pass

    monkeypatch.setattr(cv2, "VideoWriter", _Closed)
    with pytest.raises(VideoError, match="cannot be opened.*mjpg"):
        VideoWriter(tmp_path / "a.mp4", (64, 48), codec="mp4v")
    assert list(tmp_path.iterdir()) == []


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


def _write(path, frames, **kw):
    with VideoWriter(path, (64, 48), 10, **kw) as w:
        for f in frames:
            w.write(f)
            f[:] = 0  # the caller reusing its buffer must not change what is written
    return path.read_bytes()


def _numbered_frames(n=30):
    frames = [np.full((48, 64, 3), (7 * i) % 256, np.uint8) for i in range(n)]  # order is visible
    for i, f in enumerate(frames):
        f[: i + 1, : 2 * i + 2] = (40, 200, 90)
    return frames


@pytest.mark.parametrize("name,codec", [("a.mp4", None), ("a.mp4", "mp4v"), ("a.avi", "mjpg")])
def test_threaded_writer_gives_the_same_file(tmp_path, name, codec):
    frames = _numbered_frames()
    plain = _write(tmp_path / ("plain_" + name), [f.copy() for f in frames], codec=codec, threaded=False)
    threaded = _write(tmp_path / ("threaded_" + name), [f.copy() for f in frames], codec=codec, queue_frames=2)
    assert hashlib.sha256(threaded).hexdigest() == hashlib.sha256(plain).hexdigest()


def test_threaded_writer_keeps_frames_and_order(tmp_path):
    # FFV1 is lossless, so the frames come back as written (Matroska files differ run to run by
    # their segment id, so no hash here)
    frames = _numbered_frames()
    _write(tmp_path / "a.mkv", [f.copy() for f in frames], codec="ffv1", queue_frames=2)
    got, _ = read_video(tmp_path / "a.mkv")
    assert len(got) == len(frames) and all(np.array_equal(g, f) for g, f in zip(got, frames))


class _FailingAt:
    """An OpenCV writer whose write fails at one frame."""

    def __init__(self, real, bad):
        self.real, self.bad, self.n = real, bad, 0

    def write(self, frame):
        if self.n == self.bad:
            raise cv2.error("OpenCV(4.x) video.cpp:1: error: (-2:Unspecified error)\n  encoder failed\n")
        self.n += 1
        self.real.write(frame)

    def isOpened(self):
        return self.real.isOpened()

    def release(self):
        self.real.release()


@pytest.mark.parametrize("threaded", [False, True])
@pytest.mark.parametrize("bad", [3, 11])  # in the middle, and among the last frames (raised by close)
def test_writer_error_is_one_line_and_leaves_no_file(tmp_path, monkeypatch, threaded, bad):
    real = cv2.VideoWriter
    monkeypatch.setattr(cv2, "VideoWriter", lambda *a: _FailingAt(real(*a), bad))
    with pytest.raises(VideoError) as info:
        with VideoWriter(tmp_path / "run.mp4", (64, 48), 10, codec="mp4v", threaded=threaded) as w:
            for f in _frames(12):
                w.write(f)
    assert str(info.value) == f"writing frame {bad} of {tmp_path / 'run.mp4'} failed: " \
                              "OpenCV(4.x) video.cpp:1: error: (-2:Unspecified error) encoder failed"
    assert list(tmp_path.iterdir()) == []
    assert not any(t.name.startswith("video writer") for t in threading.enumerate())


@pytest.mark.parametrize("threaded", [False, True])
def test_h264_encoder_error_is_one_line_and_leaves_no_file(tmp_path, monkeypatch, threaded):
    real = video_mod._PyAVWriter.write
    calls = []

    def write(self, frame):
        calls.append(1)
        if len(calls) == 4:
            raise ValueError("[Errno 22] Invalid argument:\n  avcodec_send_frame()")
        real(self, frame)

    monkeypatch.setattr(video_mod._PyAVWriter, "write", write)
    with pytest.raises(VideoError) as info:
        with VideoWriter(tmp_path / "run.mp4", (64, 48), 10, threaded=threaded) as w:
            for f in _frames(12):
                w.write(f)
    assert str(info.value) == f"writing frame 3 of {tmp_path / 'run.mp4'} failed: " \
                              "[Errno 22] Invalid argument: avcodec_send_frame()"
    assert list(tmp_path.iterdir()) == []
