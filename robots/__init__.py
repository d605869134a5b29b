"""Differential-drive robots for pssim: URDF introspection, steering-to-wheels maths, PyBullet.

- :mod:`robots.urdf_io`: safe parsing of untrusted URDF files (no entities, no network).
- :mod:`robots.spec`: :class:`RobotSpec` read from any differential-drive URDF
  (:func:`inspect_urdf`), and the shipped robots (:func:`shipped_robots`, :func:`resolve_robot`);
  the reading steps are :mod:`robots.urdf_reader`'s, the shape measurements :mod:`robots.urdf_geometry`'s.
- :mod:`robots.drive`: a heading change per control period turned into wheel speeds, with
  honest saturation at the robot's wheel limit.
- :mod:`robots.prepare`: vendor URDFs made loadable by PyBullet (missing meshes, massless links),
  written as a copy; the user's file is never edited.
- :mod:`robots.physics`: :class:`PhysicsConfig`, the physics settings (and monitor thresholds).
- :mod:`robots.monitors`: contacts, stuck and tipped robots, wheel saturation: rollout observers.
- :mod:`robots.world`: :class:`PyBulletWorld`, the ``World`` of physical robots, and
  ``robot_scenario`` (imports pybullet; import it explicitly); its set-up is
  :mod:`robots.world_build`'s, its numba kernels :mod:`robots.world_kernels`'.
- :mod:`robots.calibrate`: :func:`~robots.calibrate.calibrate`, one robot driven alone and
  measured: driving (:mod:`robots.calibration_drive`), figures (:mod:`robots.calibration_figures`),
  health checks (:mod:`robots.calibration_health`) and verdict lines (:mod:`robots.calibration_judge`).

This package may import the core (``pssim``); the core never imports it.
"""

from .errors import RobotError
from .spec import RobotSpec, inspect_urdf, resolve_robot, shipped_robots


def require_physics() -> None:
    """Import what the PyBullet features need (lxml, yourdfpy, pybullet: the ``physics`` extra);
    raises the ImportError of the first one missing (its ``name`` says which)."""
    import lxml  # noqa: F401, PLC0415
    import yourdfpy  # noqa: F401, PLC0415

    from ._pb import pb  # noqa: F401, PLC0415  (pybullet, without its banner)


__all__ = ["RobotError", "RobotSpec", "inspect_urdf", "resolve_robot", "shipped_robots", "require_physics"]
