"""Write standard ROS 2 messages into a rosbag2 (version 9) MCAP bag without rclpy.

ROS-free: the in-process loop builds its messages with the same codecs the nodes use
(the message packages' Python classes, no middleware), and this module converts them
field by field into ``rosbags`` messages and serialises them to CDR. The bag therefore
has the topics, types and QoS the node graph's recorder writes, and ``./kuavo review``,
rosbag2 and Foxglove read both alike.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

_ZERO = QosTime(sec=0, nsec=0)


def offered_qos(latched: bool) -> Qos:
    """What the graph's publishers offer: reliable, volatile depth 10 (latched: transient-local depth 1)."""
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=1 if latched else 10,
        reliability=QosReliability.RELIABLE,
        durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        deadline=_ZERO,
        lifespan=_ZERO,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_ZERO,
        avoid_ros_namespace_conventions=False,
    )


def type_name(msg: object) -> str:
    """'sensor_msgs/msg/JointState' of a message-package object (module ``sensor_msgs.msg._joint_state``)."""
    package, kind = type(msg).__module__.split(".")[:2]
    return f"{package}/{kind}/{type(msg).__name__}"


class BagWriter:
    """A bag directory being written; :meth:`write` takes message-package objects.

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"bag directory {self.path} exists already; choose a new one")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}

    def write(self, topic: str, msg: object, t_ns: int, latched: bool = False) -> None:
        """Append ``msg`` on ``topic`` with log time ``t_ns`` [ns]."""
        name = type_name(msg)
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(
                topic,
                name,
                typestore=self.typestore,
                serialization_format="cdr",
                offered_qos_profiles=[offered_qos(latched)],
            )
            self.counts[topic] = 0
        data = self.typestore.serialize_cdr(self._convert(msg, name), name)
        self.writer.write(self.connections[topic], int(t_ns), data)
        self.counts[topic] += 1

    def _convert(self, msg: object, name: str) -> object:
        cls = self.typestore.types[name]
        fields = {}
        for field, kind in msg.get_fields_and_field_types().items():
            value = getattr(msg, field)
            if hasattr(value, "get_fields_and_field_types"):
                value = self._convert(value, type_name(value))
            elif kind.startswith("sequence<") and value and hasattr(value[0], "get_fields_and_field_types"):
                value = [self._convert(v, type_name(v)) for v in value]
            elif kind.startswith(("double", "sequence<double")) and not isinstance(value, float):
                value = np.asarray(value, dtype=np.float64)  # double[N] and sequence<double>
            elif kind.startswith(("float", "sequence<float")) and not isinstance(value, float):
                value = np.asarray(value, dtype=np.float32)
            elif kind in ("octet", "byte") and isinstance(value, bytes):
                value = value[0]
            fields[field] = value
        return cls(**fields)

    def close(self) -> None:
        self.writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
