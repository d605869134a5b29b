"""The text of ``pssim bench`` (:func:`pssim.bench.format_bench`): one function per section of the
result dict, each returning its lines (empty where the run did not measure it)."""

from __future__ import annotations

COLUMNS = f"{'':28s}{'N=20':>14s}{'N=50':>14s}"


def kernel_lines(res: dict) -> list[str]:
    """The title, and the fast path against the reference model at N = 20 and 50."""
    isa = res["machine"].get("knn_isa")
    lines = [f"pssim bench ({'quick' if res['quick'] else 'full'}; {res['note']})"
             + (f"; brute-force kNN: compiled C, {isa}" if isa else ""), "",
             "agent-steps/s, m = 15, paper scenario (episodes include circling the target)", COLUMNS]
    k20, k50 = res["kernel"]
    r20, r50 = res["reference"]
    lines.append(f"{'fast path, learning':28s}{k20['train_agent_steps_per_s']:14,.0f}{k50['train_agent_steps_per_s']:14,.0f}")
    lines.append(f"{'fast path, frozen H':28s}{k20['frozen_agent_steps_per_s']:14,.0f}{k50['frozen_agent_steps_per_s']:14,.0f}")
    lines.append(f"{'reference model, learning':28s}{r20['agent_steps_per_s']:14,.0f}{r50['agent_steps_per_s']:14,.0f}")
    lines.append(f"{'fast path / reference':28s}{r20['kernel_train_over_reference']:14.0f}"
                 f"{r50['kernel_train_over_reference']:14.0f}")
    return lines


def knn_lines(res: dict) -> list[str]:
    """The compiled kNN's paths: the kNN alone and whole training episodes, per path."""
    if "knn_paths" not in res:
        return []
    kp = res["knn_paths"]
    lines = ["", f"the compiled kNN's paths, alternating ({kp[0]['steps']} steps from H = 1; CPU time): "
                 "kNN alone ns per agent-step, training agent-steps/s", COLUMNS]
    for p in kp[0]["paths"]:
        lines.append(f"{'kNN ' + p + ', ns':28s}" + "".join(f"{row['paths'][p]['knn_ns_per_agent_step']:14.1f}"
                                                        for row in kp))
        lines.append(f"{'training, ' + p:28s}" + "".join(f"{row['paths'][p]['train_agent_steps_per_s']:14,.0f}"
                                                        for row in kp))
    lines.append(f"{'same H on every path':28s}" + "".join(f"{str(row['same_H']):>14s}" for row in kp))
    return lines


def env_lines(res: dict) -> list[str]:
    """The PettingZoo env against the World-interface rollout (with the rl extra)."""
    if "env" not in res:
        return []
    e = res["env"]
    return ["", f"PettingZoo env, N = {e['N']}, shipped policy acting ({e['steps']} steps; CPU time): "
                f"{e['env_agent_steps_per_s']:,.0f} agent-steps/s; World-interface rollout "
                f"{e['world_rollout_agent_steps_per_s']:,.0f}; same positions: {e['same_positions']}"]


def baseline_lines(res: dict) -> list[str]:
    """This tree against ``--baseline``, training and frozen, per N."""
    if "baseline" not in res:
        return []
    lines = ["", f"against {res['baseline']['path']} (same run, alternating, H trained one episode first)"]
    for row in res["baseline"]["rows"]:
        lines.append(f"  N={row['N']:<3d} training {row['train_agent_steps_per_s']:12,.0f} vs "
                     f"{row['baseline_train_agent_steps_per_s']:12,.0f}  x{row['train_ratio']:.2f}   frozen "
                     f"{row['frozen_agent_steps_per_s']:12,.0f} vs {row['baseline_frozen_agent_steps_per_s']:12,.0f}"
                     f"  x{row['frozen_ratio']:.2f}   same H: {row['same_H']}")
    return lines


def evaluate_path_lines(res: dict) -> list[str]:
    """Frozen rollouts as ``pssim evaluate`` runs them, against the kernel and the World interface."""
    if "evaluate_path" not in res:
        return []
    ev = res["evaluate_path"]
    lines = ["", f"frozen rollouts as `pssim evaluate` runs them (shipped policy, {ev[0]['steps']} steps, "
                 f"alternating on the same {ev[0]['reps']} seeds; medians)", COLUMNS]
    for key, label in (("kernel_frozen_agent_steps_per_s", "kernel, frozen episode"),
                       ("evaluate_agent_steps_per_s", "evaluate path (fused)"),
                       ("world_agent_steps_per_s", "World interface")):
        lines.append(f"{label:28s}" + "".join(f"{row[key]:14,.0f}" for row in ev))
    lines.append(f"{'evaluate path / kernel':28s}" + "".join(f"{row['evaluate_over_kernel']:14.2f}" for row in ev))
    lines.append(f"{'World interface / kernel':28s}" + "".join(f"{row['world_over_kernel']:14.2f}" for row in ev))
    return lines


def scaling_lines(res: dict) -> list[str]:
    """Frozen H at large N: the grid index against brute force."""
    lines = ["", "frozen H at large N (agent-steps/s; grid index vs brute force)"]
    for row in res["scaling"]:
        b = row.get("brute_agent_steps_per_s")
        lines.append(f"  N={row['N']:<7d} grid {row['grid_agent_steps_per_s']:12,.0f}   "
                     f"steps/s {row['grid_steps_per_s']:10,.1f}" + (f"   brute {b:12,.0f}" if b else ""))
    return lines


def perception_lines(res: dict) -> list[str]:
    """What the perception models cost: end to end, their random numbers, the sensing alone."""
    lines: list[str] = []
    if res.get("perception"):
        pc = res["perception"]
        lines += ["", f"perception models in the fused training loop (N={pc['N']}, {pc['steps']} steps, alternating, "
                      "medians; extra cost over the exact percept)"]
        for k, v in pc["train_cost"].items():
            lines.append(f"  {k:<24s} {v * 100:+6.0f}%")
        lines.append(f"  frozen loop, all of them {pc['frozen_cost_all'] * 100:+6.0f}%")
    if res.get("perception_draws"):
        lines.append("  of which their random numbers alone (SFC64 words and table lookups), share of an exact episode:")
        for k, v in res["perception_draws"]["share_of_episode"].items():
            lines.append(f"    {k:<36s} {v * 100:5.1f}%")
    if res.get("perception_sensing"):
        ps = res["perception_sensing"]
        lines += [f"  sensing alone, on one trajectory (uniform H, frozen; same trajectory: {ps['same_trajectory']}): "
                  "ns per agent-step, share of an exact learning episode"]
        for k, v in ps["ns_per_agent_step"].items():
            lines.append(f"    {k:<24s} {v:+7.1f} ns {ps['share_of_training'][k] * 100:+6.0f}%")
    return lines


def large_lines(res: dict) -> list[str]:
    """Very large swarms, each N in a fresh process (``--large``)."""
    if not res.get("large"):
        return []
    lines = ["", "very large swarms, frozen H, grid index (each N in a fresh process; marginal cost per step)"]
    for row in res["large"]:
        if "error" in row:
            lines.append(f"  N={row['N']:<8d} failed: {row['error']}")
            continue
        lines.append(f"  N={row['N']:<8d} {row['step_s']:8.3f} s/step  {row['agent_steps_per_s']:12,.0f} "
                     f"agent-steps/s  peak {row['peak_rss_mib']:7.0f} MiB")
    return lines


def closing_lines(res: dict) -> list[str]:
    """Memory, the paper protocol's extrapolated wall time and the bench's own time."""
    lines: list[str] = []
    mem = res["memory"]
    if "peak_rss_mib_process" in mem:
        lines += ["", f"memory: one N=50 training episode peaks at {mem['peak_rss_mib_process']:.0f} MiB resident "
                      f"({mem['rss_mib_after_imports']:.0f} MiB after imports)"]
    pr = res["protocol"]
    lines.append(f"paper protocol ({pr['runs']} runs x {pr['episodes']} episodes x {pr['steps']} steps, N={pr['N']}) "
                 f"on {pr['cores']} cores: {pr['extrapolated_wall_hours']:.2f} h (extrapolated)")
    lines.append(f"bench took {res['bench_seconds']:.0f} s")
    return lines


#: the sections of the text, in order
SECTIONS = (kernel_lines, knn_lines, env_lines, baseline_lines, evaluate_path_lines, scaling_lines, perception_lines,
            large_lines, closing_lines)

__all__ = ["SECTIONS", "kernel_lines", "knn_lines", "env_lines", "baseline_lines", "evaluate_path_lines",
           "scaling_lines", "perception_lines", "large_lines", "closing_lines"]
