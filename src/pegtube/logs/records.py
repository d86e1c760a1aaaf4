"""The records the control loop hands the log writer: a kind, a length, a payload.

Fixed binary records for the cycles (packing one costs about a microsecond), JSON for the
events. Units are the controller's (mm, deg, N, N m, the robot's clock in s).
"""

from __future__ import annotations

import struct

CYCLE, POSE, PROFILE, NOTE = 1, 2, 3, 4
#: kind, payload length
HEADER = struct.Struct("<BI")
#: time; measured x, y, z, tilt, azimuth; commanded (the same); raw wrench as read (6);
#: filtered wrench as read (6); the bias the tare and gravity model subtract (6); true force
CYCLE_RECORD = struct.Struct("<30d")
#: time; measured pose (5); commanded pose (5)
POSE_RECORD = struct.Struct("<11d")
#: time; azimuth; depth
PROFILE_RECORD = struct.Struct("<3d")
#: the note's topic
NOTE_TOPICS = ("phase", "event", "estimate", "safety", "episode", "log")
