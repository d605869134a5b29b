"""Video files: codec choice, validation up front, and atomic writing.

A :class:`VideoWriter` checks everything that can go wrong before the first frame is
rendered (size, frame rate, codec, output folder, an existing file), writes into a hidden
temporary sibling with the same extension (OpenCV picks the container from it) and renames it
onto the requested path only when :meth:`VideoWriter.close` is called after success; on an
error (or :meth:`VideoWriter.abort`) the temporary file is removed, so no partial video is
ever left behind.

Encoding runs in a writer thread by default: :meth:`VideoWriter.write` copies the frame into a
bounded queue and returns, and one thread feeds the frames, in order, to OpenCV (which
releases the GIL while encoding), so drawing the next frame overlaps encoding the previous one.
An encoding error in that thread is raised in the caller at the next ``write`` or ``close``;
``threaded=False`` encodes in the caller's thread. Both give the same file.

Codecs. H.264 (``h264``, alias ``avc1``) is the default for .mp4/.mov/.mkv: browsers and
players play it. It is encoded with PyAV (the ``av`` package, whose wheels ship FFmpeg with
libx264), as yuv420p (even frame sides), preset ``veryfast``. When PyAV or its H.264 encoder
is missing and no codec was asked for, the writer logs a warning and falls back to OpenCV's
mp4v (MPEG-4 Part 2, which desktop players play but browsers do not); asking for ``h264``
explicitly without PyAV is an error. :attr:`VideoWriter.codec_name` says which codec was used.
The other codecs go through OpenCV (measured with opencv-python-headless, ``docs/physics.md``):
mp4v in .mp4/.mov/.avi, MJPG and XVID in .avi, FFV1 (lossless) in .mkv.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pssim.errors import PssimError

from ._deps import quiet_fds, require_cv2

log = logging.getLogger(__name__)


class VideoError(PssimError, ValueError):
    """A video option or output path is unusable (one-line message)."""


@dataclass(frozen=True)
class Codec:
    """A codec: its name, FourCC, the containers (file extensions) it is written into and the
    library that encodes it (``pyav`` or ``opencv``)."""

    fourcc: str
    extensions: tuple[str, ...]
    note: str
    backend: str = "opencv"
    name: str = ""


#: Known codecs by lower-case name. The first extension is the one used when none is given.
CODECS: dict[str, Codec] = {
    "h264": Codec("avc1", (".mp4", ".mov", ".mkv"), "H.264 through PyAV (libx264); plays in browsers; default",
                  "pyav", "h264"),
    "avc1": Codec("avc1", (".mp4", ".mov", ".mkv"), "H.264 through PyAV (libx264); same as h264", "pyav", "h264"),
    "mp4v": Codec("mp4v", (".mp4", ".mov", ".avi"), "MPEG-4 part 2 through OpenCV; the fallback without PyAV",
                  name="mp4v"),
    "mjpg": Codec("MJPG", (".avi",), "motion JPEG; large files, every frame a keyframe", name="mjpg"),
    "xvid": Codec("XVID", (".avi",), "MPEG-4 part 2 in AVI", name="xvid"),
    "ffv1": Codec("FFV1", (".mkv", ".avi"), "lossless; large, slow to write", name="ffv1"),
}
FALLBACK_CODEC = "mp4v"
_BY_EXTENSION = {".mp4": "h264", ".mov": "h264", ".avi": "mjpg", ".mkv": "h264"}
#: x264 settings: ``veryfast`` keeps encoding well under the renderer's time (benchmarks/bench_render.py)
X264_OPTIONS = {"preset": "veryfast", "crf": "23"}


def h264_encoder() -> tuple[object | None, str]:
    """(the ``av`` module, "") when PyAV with an H.264 encoder is importable, else (None, why not)."""
    try:
        import av  # noqa: PLC0415 - optional: the video extra
    except ImportError:
        return None, "PyAV (the av package) is not installed"
    try:
        av.codec.Codec("libx264", "w")
    except Exception:  # noqa: BLE001 - any failure means: no encoder
        return None, "PyAV has no libx264 H.264 encoder"
    return av, ""


def resolve_codec(path: str | Path, codec: str | None) -> Codec:
    """The codec for ``path``: the one asked for (checked against the extension), else by extension.

    H.264 is returned whether or not PyAV is present; :class:`VideoWriter` falls back (default)
    or refuses (asked for) when it is missing.
    """
    ext = Path(path).suffix.lower()
    if codec is None:
        if ext not in _BY_EXTENSION:
            raise VideoError(f"{path}: unknown video extension {ext or '(none)'!r}; "
                             f"use one of {', '.join(sorted(_BY_EXTENSION))}")
        return CODECS[_BY_EXTENSION[ext]]
    key = str(codec).lower()
    if key not in CODECS:
        raise VideoError(f"unknown codec {codec!r}; known: {', '.join(CODECS)}")
    c = CODECS[key]
    if ext not in c.extensions:
        raise VideoError(f"codec {key} writes {'/'.join(c.extensions)} files, not {ext or 'a file without extension'}"
                         f" ({path})")
    return c


class _PyAVWriter:
    """The OpenCV writer's interface (write, release) over a PyAV H.264 stream."""

    def __init__(self, av, path: Path, fps: float, size: tuple[int, int]):
        from fractions import Fraction  # noqa: PLC0415

        self.av = av
        opts = {"movflags": "+faststart"} if path.suffix.lower() in (".mp4", ".mov") else {}
        self.container = av.open(str(path), "w", options=opts)
        try:
            self.stream = self.container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
            self.stream.width, self.stream.height = size
            self.stream.pix_fmt = "yuv420p"
            self.stream.options = dict(X264_OPTIONS)
        except Exception:
            self.container.close()
            raise

    def write(self, frame: np.ndarray) -> None:
        vf = self.av.VideoFrame.from_ndarray(frame, format="bgr24")
        for packet in self.stream.encode(vf):
            self.container.mux(packet)

    def flush(self) -> None:
        for packet in self.stream.encode(None):
            self.container.mux(packet)

    def release(self) -> None:
        if self.container is not None:
            try:
                self.container.close()
            finally:
                self.container = None


def check_size(width: int, height: int) -> tuple[int, int]:
    """Validate a frame size; codecs want even sides, so odd ones are refused with the reason."""
    for name, val in (("width", width), ("height", height)):
        if not isinstance(val, (int, np.integer)) or isinstance(val, bool):
            raise VideoError(f"video {name} must be an integer, got {val!r}")
        if val <= 0:
            raise VideoError(f"video {name} must be positive, got {val}")
        if val % 2:
            raise VideoError(f"video {name} must be even (the video codecs need it), got {val}")
        if val > 8192:
            raise VideoError(f"video {name} {val} is too large (at most 8192)")
    return int(width), int(height)


def check_output_path(path: str | Path, *, overwrite: bool = False) -> Path:
    """Refuse an existing file (unless ``overwrite``), a folder, or a missing/unwritable parent."""
    path = Path(path)
    if path.is_dir():
        raise VideoError(f"output {path} is a folder, not a video file name")
    if path.exists() and not overwrite:
        raise VideoError(f"output {path} exists; pass --force to overwrite it")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise VideoError(f"cannot write {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise VideoError(f"cannot write {path}: folder {parent} is not writable")
    return path


class _Encoder:
    """Feeds frames to an OpenCV writer in order: directly, or from a queue in its own thread.

    Holds no reference to the :class:`VideoWriter`, so a writer dropped without ``close()``
    is still collected (and its ``__del__`` removes the temporary file).
    """

    def __init__(self, cv_writer, path: Path, queue_frames: int | None):
        self.cv_writer = cv_writer
        self.path = path
        self.frames = 0  # frames encoded
        self.seconds = 0.0  # time spent in OpenCV's write, whichever thread
        self.error: VideoError | None = None
        self._discard = False
        self._queue: queue.Queue | None = None
        self._thread: threading.Thread | None = None
        if queue_frames is not None:
            self._queue = queue.Queue(maxsize=queue_frames)
            self._thread = threading.Thread(target=self._run, name=f"video writer {path.name}", daemon=True)
            self._thread.start()

    def submit(self, frame: np.ndarray) -> None:
        if self._queue is None:
            self.encode(frame)
        else:
            self._queue.put(frame.copy())  # the caller may reuse or change its array afterwards

    def encode(self, frame: np.ndarray) -> None:
        if self.error is not None or self._discard:
            return
        t0 = time.perf_counter()
        try:
            self.cv_writer.write(frame)
        except Exception as exc:  # noqa: BLE001 - reported to the caller as one line
            msg = " ".join(str(exc).split()) or type(exc).__name__
            self.error = VideoError(f"writing frame {self.frames} of {self.path} failed: {msg}")
        else:
            self.frames += 1
        self.seconds += time.perf_counter() - t0

    def finish(self, discard: bool = False) -> None:
        """Encode what is queued (or drop it, with ``discard``), end the thread and flush the
        encoder's delayed frames (H.264 keeps a few for its look-ahead)."""
        self._discard = self._discard or discard
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        flush = getattr(self.cv_writer, "flush", None)
        if flush is not None and self.error is None and not self._discard:
            t0 = time.perf_counter()
            try:
                flush()
            except Exception as exc:  # noqa: BLE001 - reported to the caller as one line
                msg = " ".join(str(exc).split()) or type(exc).__name__
                self.error = VideoError(f"finishing {self.path} failed: {msg}")
            self.seconds += time.perf_counter() - t0

    def _run(self) -> None:
        while (frame := self._queue.get()) is not None:
            self.encode(frame)


class VideoWriter:
    """Write BGR uint8 frames of a fixed size into a video file, atomically.

    Args:
        path: output file; its extension picks the container (.mp4, .avi, .mkv, .mov).
        size: (width, height) in pixels, both positive and even.
        fps: frames per second of the file.
        codec: a key of :data:`CODECS`; None picks one from the extension (H.264 for .mp4,
            or mp4v with a warning when PyAV or its H.264 encoder is missing).
        overwrite: replace an existing file (the CLI's ``--force``).
        threaded: encode in a writer thread (the default) rather than in the caller's.
        queue_frames: most frames waiting for the writer thread; ``write`` blocks when full.

    Raises:
        VideoError: for any of the problems above, or a codec that cannot be opened here
            (``h264`` asked for without PyAV included).

    Use as a context manager: leaving the block normally keeps the file, an exception drops it.
    ``write_seconds`` accumulates the caller's time in ``write`` and ``close`` (encoding, or with
    the thread: waiting for room in the queue and for the last frames at ``close``), for the
    write share; ``encode_seconds`` is the time OpenCV spent encoding, in whichever thread.
    An encoding error is a :class:`VideoError` (one line) from the next ``write`` or ``close``;
    the temporary file is removed then.
    """

    def __init__(self, path: str | Path, size: tuple[int, int], fps: float = 30.0,
                 codec: str | None = None, *, overwrite: bool = False, threaded: bool = True,
                 queue_frames: int = 8):
        self.codec = resolve_codec(path, codec)
        self.fallback_reason = ""
        av = None
        if self.codec.backend == "pyav":
            av, why = h264_encoder()
            if av is None:
                if codec is not None:
                    raise VideoError(f"codec {codec} needs PyAV with libx264 ({why}); install it with "
                                     f"pip install av, or use --codec mp4v")
                self.fallback_reason = why
                self.codec = CODECS[FALLBACK_CODEC]
                log.warning("writing %s with mp4v (MPEG-4 Part 2, not playable in browsers) instead of H.264: %s; "
                            "pip install av for H.264", path, why)
        self.width, self.height = check_size(*size)
        if not (isinstance(fps, (int, float)) and np.isfinite(fps) and 0 < fps <= 240):
            raise VideoError(f"frame rate must be in (0, 240] frames per second, got {fps!r}")
        self.path = check_output_path(path, overwrite=overwrite)
        self.fps = float(fps)
        self.frames = 0
        self.write_seconds = 0.0
        self._tmp = self.path.with_name(f".{self.path.stem}.part{os.getpid()}{self.path.suffix}")
        if av is not None:
            try:
                self._writer = _PyAVWriter(av, self._tmp, self.fps, (self.width, self.height))
            except Exception as exc:  # noqa: BLE001 - one line for the caller
                self._writer = None
                self._remove_tmp()
                msg = " ".join(str(exc).split()) or type(exc).__name__
                raise VideoError(f"cannot open an H.264 stream for {self.path}: {msg}") from None
            self._encoder = _Encoder(self._writer, self.path, max(int(queue_frames), 1) if threaded else None)
            log.info("writing %s (h264 via PyAV, %dx%d, %g fps)", self.path, self.width, self.height, self.fps)
            return
        cv2 = require_cv2()
        fourcc = cv2.VideoWriter_fourcc(*self.codec.fourcc)
        with quiet_fds(2):  # FFmpeg reports a missing encoder on stderr from C
            self._writer = cv2.VideoWriter(str(self._tmp), fourcc, self.fps, (self.width, self.height))
        if not self._writer.isOpened():
            self._writer.release()
            self._writer = None
            self._remove_tmp()
            working = ", ".join(k for k in ("mp4v", "mjpg", "xvid", "ffv1") if k != self.codec.fourcc.lower())
            raise VideoError(f"codec {self.codec.fourcc} cannot be opened for {self.path.suffix} files by this OpenCV "
                             f"build; codecs that work here: {working}")
        self._encoder = _Encoder(self._writer, self.path, max(int(queue_frames), 1) if threaded else None)
        log.info("writing %s (%s, %dx%d, %g fps)", self.path, self.codec.fourcc, self.width, self.height, self.fps)

    @property
    def size(self) -> tuple[int, int]:
        return self.width, self.height

    @property
    def codec_name(self) -> str:
        """The codec written: ``h264``, ``mp4v``, ``mjpg``, ``xvid`` or ``ffv1``."""
        return self.codec.name

    @property
    def encode_seconds(self) -> float:
        return self._encoder.seconds

    def _raise_if_failed(self) -> None:
        if self._encoder.error is not None:
            error = self._encoder.error
            self.abort()
            raise error

    def write(self, frame: np.ndarray) -> None:
        """Append one (height, width, 3) uint8 BGR frame."""
        if self._writer is None:
            raise RuntimeError("video writer is closed")
        if frame.shape != (self.height, self.width, 3) or frame.dtype != np.uint8:
            raise ValueError(f"frame of shape {frame.shape} {frame.dtype}, expected "
                             f"({self.height}, {self.width}, 3) uint8")
        self._raise_if_failed()
        t0 = time.perf_counter()
        self._encoder.submit(frame)
        self.write_seconds += time.perf_counter() - t0
        self.frames += 1
        self._raise_if_failed()

    def close(self) -> Path:
        """Finish the file and move it onto ``path``. A video with no frames is an error."""
        if self._writer is None:
            return self.path
        t0 = time.perf_counter()
        self._encoder.finish()
        self._raise_if_failed()
        self._writer.release()
        self.write_seconds += time.perf_counter() - t0
        self._writer = None
        if self.frames == 0:
            self._remove_tmp()
            raise VideoError(f"no frames were rendered for {self.path}")
        os.replace(self._tmp, self.path)
        log.info("wrote %s: %d frames", self.path, self.frames)
        return self.path

    def abort(self) -> None:
        """Drop the partial file."""
        if self._writer is not None:
            self._encoder.finish(discard=True)
            self._writer.release()
            self._writer = None
        self._remove_tmp()

    def _remove_tmp(self) -> None:
        try:
            self._tmp.unlink()
        except FileNotFoundError:
            pass

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __del__(self):  # a writer dropped without close() must not leave a .part file
        try:
            if getattr(self, "_writer", None) is not None:
                self.abort()
        except Exception:  # pragma: no cover - interpreter shutdown
            pass


def probe_video(path: str | Path) -> dict:
    """Codec name, frame size and the number of frames decoded, read with PyAV (tests, checks)."""
    av, why = h264_encoder()
    if av is None:
        raise VideoError(f"cannot probe {path}: {why}")
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            n = sum(1 for _ in container.decode(stream))
            return {"codec": stream.codec_context.name, "width": stream.width, "height": stream.height,
                    "frames": n, "pix_fmt": stream.codec_context.pix_fmt}
    except Exception as exc:  # noqa: BLE001 - one line for the caller
        raise VideoError(f"cannot read video {path}: {' '.join(str(exc).split())}") from None


def read_video(path: str | Path, max_frames: int | None = None) -> tuple[list[np.ndarray], float]:
    """Decode a video back into BGR frames (for tests and checks); returns (frames, fps)."""
    cv2 = require_cv2()
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise VideoError(f"cannot open video {path}")
    fps = float(cap.get(cv2.CAP_PROP_FPS))
    frames = []
    try:
        while max_frames is None or len(frames) < max_frames:
            ok, frame = cap.read()
            if not ok:
                break
            frames.append(frame)
    finally:
        cap.release()
    return frames, fps
