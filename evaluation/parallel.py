"""Deprecated shim: use :func:`pssim.runner.run_jobs`. Kept only until evaluation/experiments
and pssim/cli/experiments.py switch (then delete this file)."""
import contextlib
import contextvars

from pssim.runner import ClusterError, run_jobs  # noqa: F401

_SCHEDULER: contextvars.ContextVar = contextvars.ContextVar("pssim_scheduler", default=None)


@contextlib.contextmanager
def use_scheduler(address):
    token = _SCHEDULER.set(address)
    try:
        yield
    finally:
        _SCHEDULER.reset(token)


def pmap(fn, jobs, *, workers=1, desc="", unit="job", progress=True, scheduler=None):
    return run_jobs(fn, jobs, workers=workers, scheduler=scheduler or _SCHEDULER.get(), desc=desc, unit=unit,
                    progress=progress)
