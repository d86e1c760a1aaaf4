"""Adapters from the :class:`pegtube.control.Robot` protocol to real controllers."""

from pegtube.robots.kuka_rsi import RsiConfig, RsiError, RsiRobot
from pegtube.robots.rsi_peer import RsiControllerEmulator

__all__ = ["RsiConfig", "RsiControllerEmulator", "RsiError", "RsiRobot"]
