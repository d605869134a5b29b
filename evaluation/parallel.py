"""One way to run independent jobs in parallel with a progress bar.

Jobs run in spawned local processes (``workers``), or on a dask.distributed cluster when a
scheduler is given (the ``cluster`` extra): ``"local"`` starts a cluster on this machine,
any other value is a scheduler address such as ``tcp://10.0.0.5:8786``. Remote workers need
pssim installed at the same version; results come back in job order either way.
"""

from __future__ import annotations

import contextlib
import contextvars
import multiprocessing as mp
from typing import Any, Callable, Iterator, Sequence

from pssim.errors import PssimError

_SCHEDULER: contextvars.ContextVar[str | None] = contextvars.ContextVar("pssim_scheduler", default=None)


class ClusterError(PssimError):
    """dask.distributed is missing or its scheduler cannot be reached."""


@contextlib.contextmanager
def use_scheduler(address: str | None) -> Iterator[None]:
    """Within the block, :func:`pmap` sends its jobs to this dask scheduler (None: local processes)."""
    token = _SCHEDULER.set(address)
    try:
        yield
    finally:
        _SCHEDULER.reset(token)


@contextlib.contextmanager
def dask_client(address: str, workers: int = 1):
    """A dask.distributed Client: a local cluster of ``workers`` processes, or the scheduler at ``address``."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ClusterError("--scheduler needs dask.distributed: pip install 'pssim[cluster]'") from None
    try:
        if address == "local":
            cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, dashboard_address=None)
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


def dask_map(fn: Callable[[Any], Any], jobs: Sequence[Any], address: str, *, workers: int = 1,
             on_done: Callable[[], None] | None = None) -> list[Any]:
    """``[fn(j) for j in jobs]`` on a dask cluster, in job order; ``on_done`` after each finished job."""
    with dask_client(address, workers) as client:
        return _client_map(client, fn, jobs, on_done)


def _client_map(client, fn, jobs, on_done) -> list[Any]:
    from distributed import as_completed

    futures = [client.submit(fn, j, pure=False) for j in jobs]
    index = {f.key: i for i, f in enumerate(futures)}
    out: list[Any] = [None] * len(jobs)
    for fut in as_completed(futures):
        out[index[fut.key]] = fut.result()
        if on_done is not None:
            on_done()
    return out


def pmap(fn: Callable[[Any], Any], jobs: Sequence[Any], *, workers: int = 1, desc: str = "", unit: str = "job",
         progress: bool = True, scheduler: str | None = None) -> list[Any]:
    """``[fn(j) for j in jobs]``, in up to ``workers`` spawned processes (or on a dask cluster), in order.

    ``fn`` must be a module-level function and the jobs plain picklable data. ``scheduler``
    defaults to the one set by :func:`use_scheduler`.
    """
    from tqdm import tqdm

    scheduler = scheduler or _SCHEDULER.get()
    if scheduler:  # connect first, so that an unreachable scheduler fails before any progress output
        with dask_client(scheduler, workers) as client:
            with tqdm(total=len(jobs), unit=unit, desc=desc, disable=not progress, dynamic_ncols=True) as bar:
                return _client_map(client, fn, jobs, lambda: bar.update(1))
    out: list[Any] = []
    with tqdm(total=len(jobs), unit=unit, desc=desc, disable=not progress, dynamic_ncols=True) as bar:
        if workers > 1 and len(jobs) > 1:
            with mp.get_context("spawn").Pool(min(workers, len(jobs))) as pool:
                for r in pool.imap(fn, jobs):
                    out.append(r)
                    bar.update(1)
        else:
            for j in jobs:
                out.append(fn(j))
                bar.update(1)
    return out
