"""The ROS 2 message definitions an episode log uses, as ``ros2 bag`` stores them in MCAP.

The definitions are the standard ones of ROS 2 (comments dropped); a test compares them with
the ``.msg`` files of the ROS 2 wheels and with ``rosbags``' type store. :func:`msgdef` gives a
type's definition followed by those of the types it uses, the ``ros2msg`` schema encoding.
"""

from __future__ import annotations

#: pkg/msg/Type: the fields, one per line
DEFINITIONS = {
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec",
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "std_msgs/msg/String": "string data",
    "std_msgs/msg/Float64": "float64 data",
    "geometry_msgs/msg/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/msg/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/msg/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
    "geometry_msgs/msg/Pose": "Point position\nQuaternion orientation",
    "geometry_msgs/msg/PoseStamped": "std_msgs/Header header\nPose pose",
    "geometry_msgs/msg/PointStamped": "std_msgs/Header header\nPoint point",
    "geometry_msgs/msg/Wrench": "Vector3 force\nVector3 torque",
    "geometry_msgs/msg/WrenchStamped": "std_msgs/Header header\nWrench wrench",
    "geometry_msgs/msg/Transform": "Vector3 translation\nQuaternion rotation",
    "geometry_msgs/msg/TransformStamped":
        "std_msgs/Header header\nstring child_frame_id\nTransform transform",
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms",
}

_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
               "uint32", "int64", "uint64", "string", "wstring"}
_SEPARATOR = "=" * 80


def _field_types(name: str) -> list[str]:
    """The full names of the message types ``name``'s fields use."""
    pkg = name.split("/")[0]
    out = []
    for line in DEFINITIONS[name].splitlines():
        t = line.split()[0].split("[")[0]
        if t in _PRIMITIVES:
            continue
        p, _, typ = t.rpartition("/")
        out.append(f"{p or pkg}/msg/{typ}")
    return out


def msgdef(name: str) -> str:
    """``name``'s definition followed by every type it uses (each once), as ros2 bag writes it.

    >>> print(msgdef("std_msgs/msg/Header"))
    builtin_interfaces/Time stamp
    string frame_id
    ================================================================================
    MSG: builtin_interfaces/Time
    int32 sec
    uint32 nanosec
    """
    seen: list[str] = []
    todo = _field_types(name)
    while todo:
        t = todo.pop(0)
        if t not in seen:
            seen.append(t)
            todo.extend(_field_types(t))
    parts = [DEFINITIONS[name]]
    for t in seen:
        pkg, _, typ = t.split("/")
        parts.append(f"{_SEPARATOR}\nMSG: {pkg}/{typ}\n{DEFINITIONS[t]}")
    return "\n".join(parts)
