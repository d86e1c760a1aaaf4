"""External force/torque sensors, separate from the robot link: ATI Net F/T, OnRobot / OptoForce.

``SensorRobot(link, open_sensor(FtSensorConfig(...)))`` is a robot whose wrench comes from the
sensor. A sensor box on 127.0.0.1 for dry runs and tests is the simulation's
(``RdtSensorEmulator`` in ``sim/peers``).
"""

from pegtube.sensors.combined import SensorRobot, tool_from_sensor
from pegtube.sensors.netft import (
    AtiNetFt,
    FtSample,
    FtSensor,
    FtSensorConfig,
    FtStats,
    RdtClient,
    SensorError,
    open_sensor,
)

__all__ = [
    "AtiNetFt",
    "FtSample",
    "FtSensor",
    "FtSensorConfig",
    "FtStats",
    "RdtClient",
    "SensorError",
    "SensorRobot",
    "open_sensor",
    "tool_from_sensor",
]
