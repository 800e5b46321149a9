"""Robot executors: the simulated lift (MuJoCo, Fin-ray and rigid grippers), the
record-only backend and a real-arm adapter, behind the :class:`~collector.robot.base.Robot`
protocol (DESIGN §6).

``MUJOCO_GL`` defaults to ``egl`` (headless rendering; osmesa fails here) before MuJoCo is
imported anywhere in this package.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from collector.robot.base import ExecutionResult, Robot  # noqa: E402
from collector.robot.lift import LiftResult, simulate_lift  # noqa: E402

__all__ = ["ExecutionResult", "LiftResult", "Robot", "get_robot", "robot_from_settings",
           "simulate_lift"]


def get_robot(name: str, **kwargs):
    """Backend by name: ``"sim"``, ``"record"`` or ``"franka"`` (see :mod:`.backends`)."""
    from collector.robot.backends import get_robot as _get

    return _get(name, **kwargs)


def robot_from_settings(settings):
    """The backend ``settings.robot`` names, configured from the settings (see :mod:`.backends`)."""
    from collector.robot.backends import robot_from_settings as _from

    return _from(settings)
