"""The other side of every wire, for dry runs and tests: a KUKA KRC's RSI, a UR controller's RTDE
server, a ROS 2 driver and an F/T sensor box, each driving (or reading) a backend robot, usually
the simulated cell. They are pegtube's own reading of the protocols; the tests also run the links
against peers pegtube did not write (RSIPI, ur-rtde, pynetft, rclpy).

Nothing under :mod:`pegtube.robots` or :mod:`pegtube.sensors` imports these: the real links do
not know about them.
"""

from pegtube.sim.peers.rdt import EmulatorFaults, RdtSensorEmulator, SimBlockSource, sim_source
from pegtube.sim.peers.ros2 import Ros2CellNode
from pegtube.sim.peers.rsi import RsiControllerEmulator
from pegtube.sim.peers.rtde import RtdeControllerEmulator

__all__ = [
    "EmulatorFaults",
    "RdtSensorEmulator",
    "Ros2CellNode",
    "RsiControllerEmulator",
    "RtdeControllerEmulator",
    "SimBlockSource",
    "sim_source",
]
