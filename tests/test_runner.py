"""pssim.runner.run_jobs: job order, sub-progress across processes, one-line errors, Ctrl-C."""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from pssim.config import ConfigError
from pssim.errors import PssimError
from pssim.runner import ClusterError, run_jobs


def square(x):
    time.sleep(0.05 * (3 - x % 3))  # finish out of order
    return x * x


def reporting(job, progress):
    for _ in range(job):
        progress(1)
    return job


def failing(x):
    if x == 2:
        raise ConfigError(f"agent.m must be odd, got {x}")
    return x


class _Bar:
    def __init__(self):
        self.n = 0

    def update(self, n=1):
        self.n += n

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


@pytest.mark.parametrize("workers", [1, 2])
def test_results_in_job_order(workers):
    assert run_jobs(square, range(6), workers=workers, progress=False) == [x * x for x in range(6)]


@pytest.mark.parametrize("workers", [1, 2])
def test_sub_progress_reaches_the_parent(workers, monkeypatch):
    import pssim.runner as R

    bars = []

    def spy(total, desc, unit, enabled):
        bars.append(_Bar())
        return bars[-1]

    monkeypatch.setattr(R, "_bar", spy)
    assert run_jobs(reporting, [3, 5, 7], workers=workers, report=True, total=15) == [3, 5, 7]
    assert bars[0].n == 15  # every progress(1) of every job, also from other processes


@pytest.mark.parametrize("workers", [1, 2])
def test_a_job_error_is_the_same_one_line_error(workers):
    with pytest.raises(ConfigError) as info:
        run_jobs(failing, range(4), workers=workers, progress=False)
    assert str(info.value) == "agent.m must be odd, got 2"
    assert "\n" not in str(info.value)
    if workers > 1:  # no pickled remote traceback attached
        assert info.value.__cause__ is None and info.value.__suppress_context__


def test_unreachable_scheduler_is_one_line():
    with pytest.raises(ClusterError, match="cannot reach the dask scheduler"):
        run_jobs(square, [1], scheduler="tcp://127.0.0.1:1", progress=False)
    assert issubclass(ClusterError, PssimError)


def test_ctrl_c_stops_the_workers(tmp_path):
    """SIGINT to the parent: it exits promptly with KeyboardInterrupt and no worker outlives it."""
    script = tmp_path / "long.py"
    script.write_text(textwrap.dedent("""
        import os, sys, time
        from pssim.runner import run_jobs

        def sleeper(x):
            os.write(1, f"{os.getpid()}\\n".encode())  # one write: two workers' lines never interleave
            time.sleep(60)

        if __name__ == "__main__":
            try:
                run_jobs(sleeper, range(2), workers=2, progress=False)
            except KeyboardInterrupt:
                print("interrupted", flush=True)
                sys.exit(130)
    """))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = [proc.stdout.readline() for _ in range(2)]
    if not all(line.strip() for line in lines):  # the script ended before its workers started
        proc.kill()
        raise AssertionError(f"no worker pids ({lines!r}); stderr: {proc.communicate()[1][-2000:]}")
    pids = [int(line) for line in lines]
    t0 = time.time()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "interrupted" in out, err
    assert time.time() - t0 < 15
    assert "Traceback" not in err, err
    time.sleep(0.5)
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_a_killed_parent_takes_its_workers_with_it(tmp_path):
    """SIGKILL to the parent (no cleanup can run there): the workers notice and exit, so no
    orphan goes on writing into the folder a resumed run writes too."""
    script = tmp_path / "long.py"
    script.write_text(textwrap.dedent("""
        import os, time
        from pssim.runner import run_jobs

        def sleeper(x):
            os.write(1, f"{os.getpid()}\\n".encode())
            time.sleep(60)

        if __name__ == "__main__":
            run_jobs(sleeper, range(2), workers=2, progress=False)
    """))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = [proc.stdout.readline() for _ in range(2)]
    if not all(line.strip() for line in lines):
        proc.kill()
        raise AssertionError(f"no worker pids ({lines!r}); stderr: {proc.communicate()[1][-2000:]}")
    pids = [int(line) for line in lines]
    proc.kill()
    proc.wait(timeout=10)
    deadline = time.time() + 10
    alive = pids
    while alive and time.time() < deadline:
        time.sleep(0.2)
        alive = []
        for pid in pids:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                continue
            # a zombie waiting for its reaper counts as gone
            try:
                with open(f"/proc/{pid}/stat") as fh:
                    if fh.read().split(")")[-1].split()[0] == "Z":
                        continue
            except OSError:
                continue
            alive.append(pid)
    for pid in alive:
        os.kill(pid, signal.SIGKILL)
    assert not alive, f"workers {alive} outlived their killed parent"


def _eta_seconds(line):
    import re

    m = re.search(r"<((?:\d+:)?\d+:\d+|\?)", line)
    assert m, line
    if m.group(1) == "?":
        return None
    parts = [int(x) for x in m.group(1).split(":")]
    return sum(v * 60 ** i for i, v in enumerate(reversed(parts)))


def test_the_bar_is_timed_from_its_first_unit(monkeypatch):
    """Issue 26, defect 4: on a cold numba cache the first step takes ~30 s (compiling); the bar
    showed an ETA of hours and the compile notice was printed into the bar's line."""
    import io

    import tqdm.std

    from pssim.runner import progress_bar

    clock = [1000.0]
    monkeypatch.setattr(tqdm.std, "time", lambda: clock[0])
    out = io.StringIO()
    bar = progress_bar(600, "point-agent twin", "step", file=out)
    clock[0] += 30.0  # the kernels compile before the first step is done
    assert out.getvalue() == ""  # nothing drawn yet: the compile notice printed now has its own line
    bar.update(1)
    assert "1/600" in out.getvalue() and _eta_seconds(out.getvalue().split("\r")[-1]) is None  # "?", not hours
    for _ in range(20):  # then 10 steps every 0.5 s: 20 steps/s
        clock[0] += 0.5
        bar.update(10)
    line = out.getvalue().split("\r")[-1]
    eta = _eta_seconds(line)
    assert eta == pytest.approx((600 - 201) / 20, abs=1.5), line
    assert "00:40<" in line  # elapsed is still the real time, start-up included
    bar.close()


def _double(x):
    return 2 * x


def test_a_dask_run_without_workers_warns_and_stops_at_its_deadline(monkeypatch, caplog):
    """Issue 25: with every worker gone the run says so after PSSIM_DASK_NO_WORKERS_S and stops
    at PSSIM_DASK_DEADLINE_S with one line, instead of waiting forever without a word."""
    from distributed import Client, LocalCluster

    from pssim.runner import ClusterError, _dask_map

    class Bar:
        def update(self, n):
            pass

    monkeypatch.setenv("PSSIM_DASK_NO_WORKERS_S", "1")
    monkeypatch.setenv("PSSIM_DASK_DEADLINE_S", "3")
    with LocalCluster(n_workers=0, dashboard_address=":0") as cluster, Client(cluster) as client:
        with caplog.at_level("WARNING"), pytest.raises(ClusterError, match="deadline of 3 s .* 2 of 2 jobs"):
            _dask_map(client, _double, [1, 2], False, Bar())
    assert "no dask worker has been connected" in caplog.text


def test_a_lost_scheduler_is_one_line():
    from pssim.runner import cluster_failure

    class CommClosedError(OSError):
        pass
    err = cluster_failure(CommClosedError("in <TCP>: Stream is closed"))
    assert "lost the dask scheduler (CommClosedError)" in str(err) and "--resume" in str(err)
    assert "\n" not in str(err)
