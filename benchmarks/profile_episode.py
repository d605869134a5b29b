"""Where a training episode's time goes, by function, from Linux perf samples (numba code included).

    python benchmarks/profile_episode.py --n 50 --seconds 10           # needs `perf` (linux-tools)
    python benchmarks/profile_episode.py --n 20 --precision float32 --seconds 10
    python benchmarks/profile_episode.py --n 50 --perception "all of them"   # a model of pssim.bench_perception

perf cannot name numba's compiled functions by itself: they live in anonymous memory. This script
compiles the fused episode into a fresh numba cache (so each compiled library still holds its
module), writes their addresses to /tmp/perf-PID.map (perf's map format for JIT code), then runs
training episodes (paper agent, from H = 1, N agents, 10,000 steps) while ``perf record`` samples
this process, and prints each function's share of the samples and, from the episodes' CPU time,
its ns per agent-step. Functions numba inlined are counted in their caller (the fused loop's own
share is the per-agent passes: draw, counts, move, reward, glow). Run it on an idle core
(``taskset -c 1``): other load on the machine moves the shares. docs/speed.md lists what it found.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time


def _die(msg: str) -> None:
    print(f"profile_episode: {msg}", file=sys.stderr)
    sys.exit(2)


def _write_perf_map(path: str) -> int:
    """The addresses of every compiled function of the loaded episode loops into perf's map file."""
    import pssim.fast.episode as fe

    syms = []
    for cr in fe.episode_loop.overloads.values():
        mod = cr.library._final_module  # present after a fresh compile (not after a cache load)
        for f in mod.functions:
            if f.is_declaration:
                continue
            try:
                addr = cr.library.get_pointer_to_function(f.name)
            except Exception:  # noqa: BLE001 - a symbol without code
                continue
            if addr:
                syms.append((addr, f.name))
    syms.sort()
    with open(path, "w") as fh:
        for (a, name), nxt in zip(syms, syms[1:] + [(syms[-1][0] + 0x10000, "")] if syms else []):
            fh.write(f"{a:x} {min(nxt[0] - a, 0x100000):x} {_short(name)}\n")
    return len(syms)


def _short(name: str) -> str:
    """A readable name for a numba symbol: _ZN5pssim4fast4step8h_update...  ->  pssim.fast.step.h_update."""
    rest = name[len("cfunc."):] if name.startswith("cfunc.") else name
    if not rest.startswith("_ZN"):
        return name[:80]
    rest = rest[3:]
    prefix = ""
    if rest.startswith("7cpython"):
        prefix, rest = "cpython wrapper of ", rest[8:]
    parts = []
    while rest[:1].isdigit():
        digits = re.match(r"\d+", rest).group(0)
        ln = int(digits)
        parts.append(rest[len(digits):len(digits) + ln])
        rest = rest[len(digits) + ln:]
    return prefix + ".".join(parts) if parts else name[:80]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--steps", type=int, default=10000)
    ap.add_argument("--seconds", type=float, default=10.0, help="how long perf samples")
    ap.add_argument("--precision", choices=["float64", "float32"], default="float64")
    ap.add_argument("--top", type=int, default=12)
    ap.add_argument("--perception", metavar="NAME", help="train with this perception model of "
                                                          "pssim.bench_perception.BENCH_PERCEPTIONS (default: the exact percept)")
    a = ap.parse_args()
    if shutil.which("perf") is None:
        _die("perf is not installed (Debian: apt install linux-perf)")
    cache = tempfile.mkdtemp(prefix="pssim-prof-cache-")
    os.environ["NUMBA_CACHE_DIR"] = cache  # before numba is imported: a fresh compile keeps the modules
    import numpy as np

    from pssim.config import AgentConfig, ScenarioConfig
    from pssim.episode import train_episode

    ag, sc = AgentConfig(precision=a.precision), ScenarioConfig(N=a.n, steps=a.steps)
    perception = None
    if a.perception is not None:
        from pssim.bench_perception import BENCH_PERCEPTIONS, _perception_cases

        if a.perception not in BENCH_PERCEPTIONS:
            _die(f"--perception must be one of {', '.join(repr(k) for k in BENCH_PERCEPTIONS)}")
        perception = _perception_cases()[a.perception]
    print(f"compiling the episode loop into {cache} (about a minute) ...", flush=True)
    train_episode(np.ones((9, ag.m)), ag, sc, 0, steps=50, perception=perception)
    nsym = _write_perf_map(f"/tmp/perf-{os.getpid()}.map")
    data = os.path.join(cache, "perf.data")
    rec = subprocess.Popen(["perf", "record", "-q", "-F", "4000", "-p", str(os.getpid()), "-o", data, "--",
                            "sleep", str(a.seconds)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(0.5)
    cpu, agent_steps, ep = 0.0, 0, 0
    t_end = time.perf_counter() + a.seconds - 0.5
    while time.perf_counter() < t_end:
        H = np.ones((9, ag.m))
        c0 = time.thread_time()
        train_episode(H, ag, sc, np.random.SeedSequence([1, 0, ep]), perception=perception)
        cpu += time.thread_time() - c0
        agent_steps += a.n * a.steps
        ep += 1
    err = rec.communicate()[1].decode(errors="replace")
    if rec.returncode != 0 or not os.path.exists(data):
        _die(f"perf record failed: {err.strip().splitlines()[-1] if err.strip() else rec.returncode}")
    rep = subprocess.run(["perf", "report", "-i", data, "--no-children", "--sort", "sym", "--stdio"],
                         capture_output=True, text=True).stdout
    rows = []
    for line in rep.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+\[[.k]\]\s+(.*?)\s*$", line)
        if m:
            rows.append((float(m.group(1)), m.group(2)))
    ns = cpu / agent_steps * 1e9
    print(f"N = {a.n}, {a.precision}: {ep} episodes of {a.steps} steps, {agent_steps / cpu / 1e6:.2f} M agent-steps/s "
          f"by CPU time ({ns:.1f} ns per agent-step); {nsym} compiled functions named")
    print(f"{'share':>7} {'ns/agent-step':>14}  function")
    for pct, name in rows[:a.top]:
        print(f"{pct:6.2f}% {pct / 100 * ns:14.1f}  {_short(name)}")
    shutil.rmtree(cache, ignore_errors=True)
    try:
        os.remove(f"/tmp/perf-{os.getpid()}.map")
    except OSError:
        pass


if __name__ == "__main__":
    main()
