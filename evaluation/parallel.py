"""One way to run independent jobs in processes with a progress bar (each process its own state)."""

from __future__ import annotations

import multiprocessing as mp
from typing import Any, Callable, Sequence


def pmap(fn: Callable[[Any], Any], jobs: Sequence[Any], *, workers: int = 1, desc: str = "", unit: str = "job",
         progress: bool = True) -> list[Any]:
    """``[fn(j) for j in jobs]``, in up to ``workers`` spawned processes, in order, with a tqdm bar.

    ``fn`` must be a module-level function and the jobs plain picklable data.
    """
    from tqdm import tqdm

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
