"""The robot backend chosen by configuration (SOFTGRASP_ROBOT, SOFTGRASP_ROBOT_IP)."""

from __future__ import annotations

import pytest

from app.config import load_settings
from collector.robot import robot_from_settings
from collector.robot.backends import RecordRobot, RobotUnavailable, SimRobot


def test_sim_and_record_backends_from_settings():
    assert isinstance(robot_from_settings(load_settings(robot="sim")), SimRobot)
    assert isinstance(robot_from_settings(load_settings(robot="record")), RecordRobot)


def test_franka_gets_the_ip_and_names_what_is_missing():
    with pytest.raises(RobotUnavailable) as info:  # no franky / panda_py on this machine
        robot_from_settings(load_settings(robot="franka", robot_ip="172.16.0.2"))
    text = str(info.value)
    assert "robot_ip" not in text  # the ip was passed through
    assert "franky" in text or "panda" in text
