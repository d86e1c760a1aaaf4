"""Adapters from the :class:`pegtube.control.Robot` protocol to real controllers (KUKA RSI, UR RTDE,
ROS 2 topics), and their peers."""

from pegtube.robots.kuka_rsi import RsiConfig, RsiError, RsiRobot
from pegtube.robots.ros2 import Ros2Config, Ros2Error, Ros2Robot
from pegtube.robots.ros2_peer import Ros2CellNode
from pegtube.robots.rsi_peer import RsiControllerEmulator
from pegtube.robots.rtde_peer import RtdeControllerEmulator
from pegtube.robots.ur_rtde import URSCRIPT, RtdeConfig, RtdeError, RtdeRobot, urscript

__all__ = [
    "URSCRIPT",
    "Ros2CellNode",
    "Ros2Config",
    "Ros2Error",
    "Ros2Robot",
    "RsiConfig",
    "RsiControllerEmulator",
    "RsiError",
    "RsiRobot",
    "RtdeConfig",
    "RtdeControllerEmulator",
    "RtdeError",
    "RtdeRobot",
    "urscript",
]
