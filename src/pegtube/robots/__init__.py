"""Adapters from the :class:`pegtube.control.Robot` protocol to real controllers (KUKA RSI, UR RTDE,
ROS 2 topics), their limits, the cell file and the robot-side files. The controllers' side, for dry
runs and tests, is the simulation's (``sim/peers``): nothing here imports the simulation."""

from pegtube.robots.guard import GuardLimits
from pegtube.robots.kuka_rsi import RsiConfig, RsiError, RsiRobot
from pegtube.robots.ros2 import Ros2Config, Ros2Error, Ros2Robot
from pegtube.robots.ur_rtde import URSCRIPT, RtdeConfig, RtdeError, RtdeRobot, urscript

__all__ = [
    "URSCRIPT",
    "GuardLimits",
    "Ros2Config",
    "Ros2Error",
    "Ros2Robot",
    "RsiConfig",
    "RsiError",
    "RsiRobot",
    "RtdeConfig",
    "RtdeError",
    "RtdeRobot",
    "urscript",
]
