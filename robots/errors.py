"""Errors of the robots package (user errors: the CLI prints one line and exits 2)."""

from pssim.errors import PssimError


class RobotError(PssimError, ValueError):
    """A URDF is unreadable, unsafe or not a differential-drive robot, or a robot cannot do a task."""


class SimulationError(PssimError, RuntimeError):
    """A physics run went wrong (non-finite state, a body thrown far away): the run is stopped."""
