"""Write the three robot files of docs/results/calibration/robots.md (tests/robot_urdfs.py builders).

Run from the repository root: python docs/results/calibration/robot_files/make_robot_files.py
"""
import sys
from pathlib import Path
sys.path.insert(0, "tests")
from robot_urdfs import support, variant_robot

out = Path("docs/results/calibration/robot_files")
# 1. sphere wheels whose axle is 20 mm ahead of the root origin (the spin-circle robot)
t = variant_robot(name="sphere_ahead", kind="sphere", y_joint=0.05,
                  supports=[support("rear_caster", -0.03), support("front_caster", 0.045)])
for y in ("0.05", "-0.05"):
    t = t.replace(f'<origin xyz="0 {y} 0.02"', f'<origin xyz="0.02 {y} 0.02"')
(out / "sphere_ahead.urdf").write_text(t)
# 2. xacro-style frames: wheel joints rolled 90 degrees (axis 0 0 1), cylinders 4 mm outboard
(out / "xacro_rolled.urdf").write_text(variant_robot(name="xacro_rolled", rolled=True, offset=0.004))
# 3. unequal wheels (30 and 35 mm) on parallel axles, a TurtleBot3-like body box behind the axle
t = variant_robot(name="unequal_box", y_joint=0.08, radius=0.030, radius_right=0.035, body_radius=0.03,
                  supports=[support("rear_caster", -0.08, clearance=0.001)])
box = '<origin xyz="-0.032 0 0.07"/><geometry><box size="0.14 0.14 0.06"/></geometry>'
t = t.replace('<link name="base_link">', f'<link name="base_link"><visual>{box}</visual><collision>{box}</collision>', 1)
(out / "unequal_box.urdf").write_text(t)
