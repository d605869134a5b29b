"""One way to run independent jobs in parallel, with one progress bar (train, evaluate, rank,
experiment and validate all use it).

API (stable; other modules code against it)::

    from pssim.runner import run_jobs, ClusterError

    results = run_jobs(fn, jobs, workers=1, scheduler=None, desc="", unit="job",
                       progress=True, total=None, report=False)

- ``fn`` must be a module-level function and every job plain picklable data (dicts, lists,
  numbers, strings: use ``Config.to_dict()`` / ``ScenarioConfig.to_dict()`` /
  ``Policy.to_dict()`` for configs and policies). Results come back **in job order**.
- ``workers``: up to this many spawned local processes (``spawn`` context). With
  ``workers=1`` or a single job, jobs run in this process, one after the other.
- ``scheduler``: ``None`` (local processes), ``"local"`` (a dask.distributed cluster of
  ``workers`` processes on this machine) or a scheduler address such as
  ``"tcp://10.0.0.5:8786"`` (workers need pssim installed at the same version, and the
  file system of any folder a job writes). dask is imported only when a scheduler is given;
  an unreachable scheduler or a missing dask raises :class:`ClusterError` before any job runs.
- Progress: one tqdm bar on stderr (``progress=False`` hides it; :func:`progress_bar`: not drawn before
  its first unit, its ETA timed from it, so a cold numba cache does not show hours) of ``total`` units
  (default ``len(jobs)``), labelled ``desc`` and ``unit``. Without ``report`` the bar
  advances by one per finished job. With ``report=True`` the job function is called as
  ``fn(job, progress)`` where ``progress(n=1)`` advances the bar by ``n`` units (an episode,
  a step); it works in-process and across local processes (a queue to the parent). On a
  dask cluster a job's reports are counted where it runs and the bar advances by that count
  when the job finishes.
- Errors: a :class:`pssim.errors.PssimError` raised in a job is raised again in the parent
  as the same class with the same one-line message (no remote traceback attached); the
  other jobs are stopped. Any other exception is a bug and propagates with its traceback.
- Ctrl-C (``KeyboardInterrupt``) in the parent stops every worker process (workers ignore
  SIGINT themselves, so they print nothing) and re-raises ``KeyboardInterrupt``.
- A parent that dies any other way (``kill``, the session ending) takes its local workers
  with it within about half a second: each watches its parent and exits when it is gone, so
  no orphan keeps writing into a training folder that a resumed run writes too.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import queue as queue_mod
import signal
from typing import Any, Callable, Sequence

from .errors import PssimError

__all__ = ["run_jobs", "ClusterError", "dask_client", "progress_bar"]


class ClusterError(PssimError):
    """dask.distributed is missing or its scheduler cannot be reached."""


# -- what runs in a worker ----------------------------------------------------------------
_QUEUE = None  # the progress queue of a local worker process (set by _init_worker)


def _init_worker(q) -> None:
    global _QUEUE
    _QUEUE = q
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    _watch_parent(os.getppid())


def _watch_parent(parent: int, period_s: float = 0.5) -> None:
    """Exit this worker when its parent is gone (killed, not Ctrl-C'd): an orphan would go on
    writing into a folder that a resumed run then writes too."""
    import threading
    import time

    def watch():
        while True:
            time.sleep(period_s)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="pssim-parent-watch", daemon=True).start()


class _Failed:
    """A PssimError raised by a job, sent back as plain data (class and message)."""

    def __init__(self, exc: PssimError):
        self.cls = type(exc)
        self.args = exc.args
        self.message = str(exc)

    def reraise(self):
        try:
            exc = self.cls(*self.args)
        except Exception:  # noqa: BLE001 - an odd constructor: keep the message
            exc = PssimError(self.message)
        raise exc from None


class _Reporter:
    """``progress(n)`` in a local worker: counts, and streams (job index, n) to the parent's bar."""

    def __init__(self, index: int):
        self.index = index
        self.n = 0

    def __call__(self, n: int = 1) -> None:
        n = int(n)
        if n:
            self.n += n
            if _QUEUE is not None:
                _QUEUE.put((self.index, n))


def _local_call(fn, job, report: bool, index: int):
    rep = _Reporter(index)
    try:
        res = fn(job, rep) if report else fn(job)
    except PssimError as exc:
        res = _Failed(exc)
    return res, rep.n  # the exact count: queued reports may still be in flight


class _Counter:
    def __init__(self):
        self.n = 0

    def __call__(self, n: int = 1) -> None:
        self.n += int(n)


def _dask_call(fn, job, report: bool):
    counter = _Counter()
    try:
        res = fn(job, counter) if report else fn(job)
    except PssimError as exc:
        return _Failed(exc), counter.n
    return res, counter.n


# -- the parent ---------------------------------------------------------------------------
_BAR_CLASS = None

#: seconds a bar waits before it is first drawn (a notice printed meanwhile gets its own line)
BAR_DELAY_S = 0.5


def _bar_class():
    """tqdm's bar, timed from its first unit (made once; tqdm is imported where used)."""
    global _BAR_CLASS
    if _BAR_CLASS is None:
        from tqdm import tqdm
        from tqdm.std import EMA

        class StartupTimedBar(tqdm):
            """A tqdm bar whose rate and ETA leave out the time before its first unit.

            The first unit of a pssim job carries the start-up: numba compiling the kernels on a
            cold cache (~30 s), worker processes spawning, PyBullet loading. A plain bar divides
            by that and shows an ETA of hours; this one counts the first unit, restarts the rate's
            clock (elapsed stays the real time since the start) and shows "?" until the next
            refresh has a rate of the work itself. It is not drawn before its first unit or
            :data:`BAR_DELAY_S`, whichever is later, so a line printed while the kernels compile
            (``pssim: compiling the numba kernels ...``) is not written into the bar's line.
            """

            _timed = False

            def update(self, n=1):
                if self._timed or self.disable or not n:
                    return super().update(n)
                self._timed = True
                self.n += n
                self.initial = self.n  # the fallback rate, (n - initial) / elapsed, starts at 0: "?"
                self.last_print_n = self.n
                self.last_print_t = self._time()
                self._ema_dn, self._ema_dt = EMA(self.smoothing), EMA(self.smoothing)
                self.refresh(lock_args=self.lock_args)
                return True

        _BAR_CLASS = StartupTimedBar
    return _BAR_CLASS


def progress_bar(total: int, desc: str = "", unit: str = "it", enabled: bool = True, **kw):
    """The progress bar of every pssim command: tqdm on stderr, timed from its first unit (see
    ``StartupTimedBar`` in :func:`_bar_class`), drawn after :data:`BAR_DELAY_S`; ``kw`` go to tqdm."""
    kw.setdefault("dynamic_ncols", True)
    kw.setdefault("smoothing", 0.1)
    kw.setdefault("mininterval", 0.5)
    kw.setdefault("delay", BAR_DELAY_S)
    return _bar_class()(total=total, desc=desc or None, unit=unit, disable=not enabled, **kw)


def _bar(total: int, desc: str, unit: str, enabled: bool):
    return progress_bar(total, desc, unit, enabled)


def run_jobs(fn: Callable[..., Any], jobs: Sequence[Any], *, workers: int = 1, scheduler: str | None = None,
             desc: str = "", unit: str = "job", progress: bool = True, total: int | None = None,
             report: bool = False) -> list[Any]:
    """``[fn(job) for job in jobs]`` (or ``fn(job, progress)`` with ``report``), in parallel, in job order.

    See the module docstring for processes, dask, progress, errors and Ctrl-C.
    """
    jobs = list(jobs)
    workers = int(workers)
    if workers < 1:
        raise PssimError(f"workers must be >= 1, got {workers}")
    total = len(jobs) if total is None else int(total)
    if scheduler:  # connect first, so that an unreachable scheduler fails before any progress output
        with dask_client(scheduler, workers) as client:
            with _bar(total, desc, unit, progress) as bar:
                return _dask_map(client, fn, jobs, report, bar)
    with _bar(total, desc, unit, progress) as bar:
        if workers == 1 or len(jobs) <= 1:
            out = []
            for job in jobs:
                out.append(fn(job, bar.update) if report else fn(job))
                if not report:
                    bar.update(1)
            return out
        return _local_map(fn, jobs, min(workers, len(jobs)), report, bar)


def _local_map(fn, jobs, workers: int, report: bool, bar) -> list[Any]:
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = mp.get_context("spawn")
    q = ctx.Queue() if report else None
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(q,))
    out: list[Any] = [None] * len(jobs)
    ok = False
    try:
        futures = {ex.submit(_local_call, fn, job, report, i): i for i, job in enumerate(jobs)}
        seen = [0] * len(jobs)  # units shown per job; None once finished
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            _drain(q, bar, seen)
            for f in done:
                res, n = f.result()
                if isinstance(res, _Failed):
                    res.reraise()
                i = futures[f]
                out[i] = res
                bar.update(n - seen[i] if report else 1)
                seen[i] = None
        ok = True
        return out
    finally:
        if ok:
            ex.shutdown(wait=True)
        else:  # an error or Ctrl-C: stop the workers now, do not wait for their jobs
            procs = list((getattr(ex, "_processes", None) or {}).values())
            ex.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                with contextlib.suppress(Exception):
                    p.terminate()
            for p in procs:
                with contextlib.suppress(Exception):
                    p.join(timeout=5)
        if q is not None:
            q.close()
            q.cancel_join_thread()


def _drain(q, bar, seen: list) -> None:
    if q is None:
        return
    n = 0
    try:
        while True:
            i, k = q.get_nowait()
            if seen[i] is not None:  # a finished job's late reports are already counted
                seen[i] += k
                n += k
    except (queue_mod.Empty, EOFError, OSError):
        pass
    if n:
        bar.update(n)


#: seconds without a single dask worker before the run says so (``PSSIM_DASK_NO_WORKERS_S``)
NO_WORKERS_WARN_S = 60.0


def _env_seconds(name: str, default: float | None) -> float | None:
    raw = os.environ.get(name)
    if raw is None or raw == "":
        return default
    try:
        val = float(raw)
    except ValueError:
        raise ClusterError(f"{name} must be a number of seconds, got {raw!r}") from None
    if not val > 0:
        raise ClusterError(f"{name} must be > 0 seconds, got {raw!r}")
    return val


def cluster_failure(exc: BaseException) -> ClusterError:
    """A lost scheduler or connection as one line (the jobs that finished are kept where they write)."""
    return ClusterError(f"lost the dask scheduler ({exc.__class__.__name__}); the jobs that finished are kept: "
                        "run the same command again with --resume once the cluster is back")


def _dask_map(client, fn, jobs, report: bool, bar) -> list[Any]:
    """Submit every job, collect results in job order. While no worker is connected for
    ``PSSIM_DASK_NO_WORKERS_S`` seconds (default 60) it warns once on the log; past
    ``PSSIM_DASK_DEADLINE_S`` (default: none) it stops with a :class:`ClusterError`; a lost
    scheduler is a :class:`ClusterError` too (:func:`cluster_failure`)."""
    import logging
    import time

    from distributed import wait

    log = logging.getLogger(__name__)
    warn_after = _env_seconds("PSSIM_DASK_NO_WORKERS_S", NO_WORKERS_WARN_S)
    deadline = _env_seconds("PSSIM_DASK_DEADLINE_S", None)
    t0 = time.monotonic()
    idle_since: float | None = None
    warned = False
    futures = [client.submit(_dask_call, fn, job, report, pure=False) for job in jobs]
    index = {f.key: i for i, f in enumerate(futures)}
    out: list[Any] = [None] * len(jobs)
    pending = set(futures)
    try:
        while pending:
            try:
                done, pending = wait(list(pending), timeout=1.0, return_when="FIRST_COMPLETED")
            except TimeoutError:  # nothing finished within the second: check the cluster below
                done = set()
            for fut in done:
                res, n = fut.result()
                if isinstance(res, _Failed):
                    res.reraise()
                out[index[fut.key]] = res
                bar.update(n if report else 1)
            if not pending:
                break
            now = time.monotonic()
            if not client.scheduler_info().get("workers"):
                idle_since = now if idle_since is None else idle_since
                if not warned and now - idle_since >= warn_after:
                    log.warning("no dask worker has been connected for %.0f s; %d jobs wait (start workers, or stop "
                                "with Ctrl-C: the folder resumes)", now - idle_since, len(pending))
                    warned = True
            else:
                idle_since = None
            if deadline is not None and now - t0 > deadline:
                raise ClusterError(f"the dask run passed its deadline of {deadline:g} s (PSSIM_DASK_DEADLINE_S) with "
                                   f"{len(pending)} of {len(jobs)} jobs unfinished; run it again with --resume")
    except (PssimError, KeyboardInterrupt):
        with contextlib.suppress(Exception):
            client.cancel(futures, force=True)
        raise
    except (OSError, TimeoutError) as exc:  # distributed's CommClosedError is an OSError
        raise cluster_failure(exc) from None
    except Exception as exc:
        if exc.__class__.__name__ in ("CommClosedError", "StreamClosedError", "CancelledError"):
            raise cluster_failure(exc) from None
        with contextlib.suppress(Exception):
            client.cancel(futures, force=True)
        raise
    return out


@contextlib.contextmanager
def dask_client(address: str, workers: int = 1):
    """A dask.distributed Client: a local cluster of ``workers`` processes, or the scheduler at ``address``."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ClusterError("--scheduler needs dask.distributed: pip install 'pssim[cluster]'") from None
    try:
        if address == "local":
            cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, dashboard_address=":0")
            client = Client(cluster)
        else:
            cluster, client = None, Client(address, timeout="5s")
    except OSError as exc:
        raise ClusterError(f"cannot reach the dask scheduler at {address}: {exc}") from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
