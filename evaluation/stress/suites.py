"""The shipped stress suites, as TOML text (the format of a user's suite file).

``pssim stress --show-suite NAME`` prints one; copy it, edit the levels and pass the file with
``--suite FILE.toml``. The TOML lives here, in Python, so that it ships with every install.
"""

from __future__ import annotations

DEFAULT = '''\
# pssim stress default suite: about ten perturbations x 4 levels, each a config override of one
# field of [perception], [actuation], [faults] or [arena], run in PyBullet on the nominal run's seeds.
#   pssim stress --robot epuck --suite default --seeds 10 --out DIR
# Levels go from mild to severe. A level equal to the field's default runs the nominal
# configuration itself (the perturbation's `base` settings only serve to give the field an effect).
# scale = "diameter": the levels are in body diameters of the robot (range_m 5 = 5 diameters).
name = "default"
description = "perception, actuation and fault perturbations at 4 levels each, 20 robots"

[settings]
n = 20          # robots
seeds = 10      # seeds 0..seeds-1, the same for every level (--seeds wins)
steps = 0       # 0: pssim validate's run length for the robot (twice what the twin needs to arrive)

[thresholds]    # a number, or {times_nominal = x}: x times the nominal run's figure
healthy_arrived = 0.9                   # share of the healthy (not stopped) robots that arrive, at least
healthy_success = 0.8                   # share of seeds in which every healthy robot arrives, at least
arrival_time = { times_nominal = 1.5 }  # first arrival, at most 1.5 x the nominal run's
contacts = { times_nominal = 2.0 }      # robot-robot contacts per robot-minute while navigating, at most
impact_speed = 1.0                      # 95th percentile impact speed, at most this x v
min_distance = 0.9                      # 5th percentile closest centre distance, at least this x diameter
stuck = 0.05                            # share of robot time stuck while navigating, at most
tipped = 0                              # tipped robots, all seeds together, at most

[[perturbation]]
name = "packet_loss"
label = "packet loss"
field = "perception.packet_loss"
levels = [0.0, 0.2, 0.4, 0.6]
percent = true
base = { perception = { model = "range_bearing", range_m = 1000.0 } }

[[perturbation]]
name = "range"
label = "range-and-bearing range"
field = "perception.range_m"
levels = [20.0, 10.0, 5.0, 2.5]
scale = "diameter"
base = { perception = { model = "range_bearing" } }

[[perturbation]]
name = "latency"
label = "percept latency"
field = "perception.latency_steps"
levels = [0, 1, 2, 4]
unit = "periods"

[[perturbation]]
name = "bearing_noise"
label = "neighbour bearing noise"
field = "perception.bearing_noise_deg"
levels = [0.0, 10.0, 20.0, 40.0]
unit = "deg"
base = { perception = { model = "range_bearing", range_m = 1000.0 } }

[[perturbation]]
name = "wheel_gain_noise"
label = "wheel gain noise"
field = "actuation.wheel_gain_noise_pct"
levels = [0.0, 5.0, 10.0, 20.0]
unit = "%"

[[perturbation]]
name = "wheel_radius_bias"
label = "wheel radius bias"
field = "actuation.wheel_radius_bias_pct"
levels = [0.0, 1.0, 2.0, 5.0]
unit = "%"

[[perturbation]]
name = "speed_drop"
label = "battery speed drop (final speed)"
field = "actuation.final_speed_frac"
levels = [1.0, 0.8, 0.6, 0.4]
percent = true

[[perturbation]]
name = "stopped"
label = "stopped robots"
field = "faults.stop_share"
levels = [0.0, 0.1, 0.2, 0.3]
percent = true
base = { faults = { stop_time_s = 20.0 } }
skip_checks = ["stuck"]   # a stopped robot is stuck by definition; success counts healthy robots

[[perturbation]]
name = "one_way"
label = "one-way turners"
field = "faults.one_way_share"
levels = [0.0, 0.1, 0.2, 0.3]
percent = true

[[perturbation]]
name = "push"
label = "sideways push of 20% of the robots"
field = "faults.push_speed_m_s"
levels = [0.0, 0.25, 0.5, 1.0]
unit = "m/s"
base = { faults = { push_share = 0.2, push_time_s = 20.0, push_direction_deg = 90.0 } }

[[perturbation]]
name = "dense_start"
label = "dense start (hexagonal lattice at the start spacing)"
field = "arena.dense_start"
levels = [false, true]
'''

QUICK = '''\
# pssim stress quick suite: 2 perturbations x 2 levels, 8 robots, a near target; about a minute.
#   pssim stress --robot epuck --quick --out DIR
name = "quick"
description = "latency and stopped robots at 2 levels, 8 robots, 3 seeds, a target 10 s away"

[settings]
n = 8
seeds = 3
steps = 0             # 0: twice what the twin needs to arrive
target_seconds = 10   # the target at (a, a), a = max(v x 10 s, 1.41 (R0 + arrival radius))

[thresholds]
healthy_arrived = 0.9
healthy_success = 0.8
arrival_time = { times_nominal = 1.5 }
contacts = { times_nominal = 2.0 }
impact_speed = 1.0
min_distance = 0.9
stuck = 0.05
tipped = 0

[[perturbation]]
name = "latency"
label = "percept latency"
field = "perception.latency_steps"
levels = [2, 8]
unit = "periods"

[[perturbation]]
name = "stopped"
label = "stopped robots"
field = "faults.stop_share"
levels = [0.25, 0.5]
percent = true
base = { faults = { stop_time_s = 5.0 } }
skip_checks = ["stuck"]
'''

SHIPPED = {"default": DEFAULT, "quick": QUICK}
