"""The text of ``pssim bench`` (pssim.bench_format): every section in order, optional ones only when measured."""

from pssim.bench import format_bench
from pssim.bench_format import SECTIONS


def _result(**extra):
    paths = {"avx2": {"knn_ns_per_agent_step": 12.5, "train_agent_steps_per_s": 8e6}}
    res = {"quick": True, "note": "one core", "machine": {"knn_isa": "avx2"},
           "kernel": [{"train_agent_steps_per_s": 9e6, "frozen_agent_steps_per_s": 1.2e7}] * 2,
           "reference": [{"agent_steps_per_s": 2e5, "kernel_train_over_reference": 45.0}] * 2,
           "knn_paths": [{"steps": 2000, "paths": paths, "same_H": True}] * 2,
           "evaluate_path": [{"steps": 2000, "reps": 3, "kernel_frozen_agent_steps_per_s": 1e7,
                              "evaluate_agent_steps_per_s": 7e6, "world_agent_steps_per_s": 5e5,
                              "evaluate_over_kernel": 0.7, "world_over_kernel": 0.05}] * 2,
           "scaling": [{"N": 100, "grid_agent_steps_per_s": 3e6, "grid_steps_per_s": 3e4,
                        "brute_agent_steps_per_s": 1.4e7}],
           "perception": {"N": 50, "steps": 2000, "train_cost": {"latency 2": -0.07}, "frozen_cost_all": 0.12},
           "perception_draws": {"share_of_episode": {"target (N words per step)": 0.01}},
           "perception_sensing": {"same_trajectory": True, "ns_per_agent_step": {"latency 2": 1.5},
                                  "share_of_training": {"latency 2": 0.02}},
           "memory": {"peak_rss_mib_process": 168.0, "rss_mib_after_imports": 167.0},
           "protocol": {"runs": 30, "episodes": 5000, "steps": 10000, "N": 50, "cores": 2,
                        "extrapolated_wall_hours": 1.36},
           "bench_seconds": 42.0}
    res.update(extra)
    return res


def test_every_section_in_order():
    res = _result(env={"N": 1000, "steps": 20, "env_agent_steps_per_s": 1e6, "world_rollout_agent_steps_per_s": 2e6,
                       "same_positions": True},
                  baseline={"path": "/old", "rows": [{"N": 20, "train_agent_steps_per_s": 1.0,
                                                      "baseline_train_agent_steps_per_s": 2.0, "train_ratio": 0.5,
                                                      "frozen_agent_steps_per_s": 3.0,
                                                      "baseline_frozen_agent_steps_per_s": 4.0, "frozen_ratio": 0.75,
                                                      "same_H": True}]},
                  large=[{"N": 10_000, "step_s": 0.004, "agent_steps_per_s": 2.5e6, "peak_rss_mib": 200.0},
                         {"N": 100_000, "error": "out of memory"}])
    text = format_bench(res)
    marks = ["pssim bench (quick; one core); brute-force kNN: compiled C, avx2", "fast path / reference",
             "the compiled kNN's paths", "PettingZoo env, N = 1000", "against /old", "frozen rollouts as `pssim evaluate`",
             "frozen H at large N", "perception models in the fused training loop", "their random numbers alone",
             "sensing alone", "very large swarms", "failed: out of memory", "memory: one N=50 training",
             "paper protocol (30 runs", "bench took 42 s"]
    at = [text.find(m) for m in marks]
    assert all(i >= 0 for i in at), [m for m, i in zip(marks, at) if i < 0]
    assert at == sorted(at)
    assert text == "\n".join(line for section in SECTIONS for line in section(res))


def test_sections_not_measured_are_left_out():
    res = _result(memory={}, machine={"knn_isa": None})
    for key in ("knn_paths", "evaluate_path", "perception", "perception_draws", "perception_sensing"):
        del res[key]
    text = format_bench(res)
    assert text.startswith("pssim bench (quick; one core)\n")
    for gone in ("kNN's paths", "PettingZoo", "against ", "`pssim evaluate`", "perception", "very large", "memory:"):
        assert gone not in text, gone
    assert "frozen H at large N" in text and text.endswith("bench took 42 s")
