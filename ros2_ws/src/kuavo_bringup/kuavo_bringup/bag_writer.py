"""Write standard ROS 2 messages into a rosbag2 (version 9) MCAP bag without rclpy.

ROS-free: the in-process loop builds its messages with the same codecs the nodes use
(the message packages' Python classes, no middleware), and this module converts them
field by field into ``rosbags`` messages and serialises them to CDR. The bag therefore
has the topics, types and QoS the node graph's recorder writes, and ``./kuavo review``,
rosbag2 and Foxglove read both alike. :class:`RunRecorder` is the in-process loop's use of it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from kuavo_description.model import KuavoModel
from kuavo_sim_bridge import codec
from kuavo_sim_bridge.bag_format import offered_qos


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


class RunRecorder:
    """The in-process run as the node graph would record it (the sim bridge's codecs).

    Topics: /joint_states, /ground_truth/odom, /odom (the estimate the controllers used),
    /foot_contact/{l,r}_sole, /joint_commands (applied torques) at the control rate;
    /diagnostics from ``jump_supervisor`` (phase, jump number) on every change and at 20 Hz;
    /cmd_jump (geometry_msgs/Twist, :meth:`command`) as each jump starts: the command (velocity,
    and an in-place jump's apex rise) its library entry answers, so ``./kuavo review`` plots
    and scores velocity tracking as for a graph run; /robot_description (latched).
    """

    def __init__(self, path: Path, kuavo: KuavoModel) -> None:
        self.kuavo = kuavo
        self.bag = BagWriter(path)
        self.bag.write("/robot_description", String(data=kuavo.urdf_path.read_text()), 0, latched=True)
        self._last_status: tuple | None = None
        self._last_status_time = -np.inf

    def tick(self, frame, q, v, tau, phase: str, jump: int, fall_reason: str) -> None:
        t = frame.time
        ns = round(t * 1e9)
        write = self.bag.write
        write("/joint_states", codec.joint_state(frame, self.kuavo.joint_names), ns)
        write("/ground_truth/odom", codec.ground_truth_odometry(frame), ns)
        write("/odom", codec.odometry(t, q[0:3], q[3:7], v[0:3], v[3:6], "odom"), ns)
        for sole in ("l_sole", "r_sole"):
            write(f"/foot_contact/{sole}", codec.foot_wrench(frame, sole), ns)
        command = JointState(name=list(self.kuavo.joint_names), effort=np.asarray(tau, dtype=float).tolist())
        command.header.stamp = codec.to_time(t)
        write("/joint_commands", command, ns)
        key = (phase, jump, fall_reason)
        if key != self._last_status or t - self._last_status_time >= 0.05 - 1e-9:
            level = DiagnosticStatus.ERROR if fall_reason else DiagnosticStatus.OK
            status = DiagnosticStatus(level=level, name="jump_supervisor", message=fall_reason or phase)
            status.values = [KeyValue(key="phase", value=phase), KeyValue(key="jump", value=str(jump))]
            array = DiagnosticArray(status=[status])
            array.header.stamp = codec.to_time(t)
            write("/diagnostics", array, ns)
            self._last_status, self._last_status_time = key, t

    def command(self, t: float, velocity_x: float, velocity_y: float = 0.0, apex_rise: float = 0.0) -> None:
        """The jump command in force from sim time t [s] (/cmd_jump's Twist: linear x and y, and
        linear z, an in-place jump's apex rise)."""
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.linear.z = float(velocity_x), float(velocity_y), float(apex_rise)
        self.bag.write("/cmd_jump", msg, round(t * 1e9))

    def close(self) -> None:
        self.bag.close()
