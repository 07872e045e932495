"""ROS-layer helpers shared by the nodes: QoS profiles, typed config <-> ROS parameters, diagnostics,
and the spin/main boilerplate.

Part of the thin ROS layer (like the ``*_node.py`` files): it imports rclpy.
"""

from __future__ import annotations

import faulthandler
import signal
import time
from typing import Any, TypeVar

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from kuavo_description.typed_config import ConfigError, flatten, from_dict, unflatten

T = TypeVar("T")

STREAM_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Sensor/command streams: reliable with a deep history, so a consumer that lags (2 cores,
several Python processes) is delayed, never silently dropped."""

LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""/robot_description and other once-published state: late joiners get the last message."""


def declare_config(node: Node, cls: type[T], prefix: str = "") -> T:
    """Declare one parameter per (nested) field of ``cls`` and build the config from their values.

    A value of the wrong type or out of range raises :class:`ConfigError` naming the parameter.
    Names are ``prefix + field`` with nested dataclasses dotted (``noise.gyro``).
    """
    defaults = flatten(cls())
    for name, default in defaults.items():
        node.declare_parameter(
            prefix + name, default, ParameterDescriptor(description=_field_doc(cls, name), read_only=True)
        )
    values = {name: node.get_parameter(prefix + name).value for name in defaults}
    return from_dict(cls, unflatten(values), prefix)


def _field_doc(cls: type, dotted: str) -> str:
    """The attribute line of the dataclass docstring, for the parameter descriptor."""
    *parents, leaf = dotted.split(".")
    for p in parents:
        cls = type(getattr(cls(), p))
    doc = cls.__doc__ or ""
    for line in doc.splitlines():
        if line.strip().startswith(f"{leaf}:"):
            return line.strip()
    return leaf


def diagnostic(node: Node, level: bytes, message: str, values: dict[str, Any]) -> DiagnosticArray:
    """One DiagnosticStatus named after the node, stamped with the node clock.

    Besides ``values`` it carries ``publishers:<topic>``, the publishers each of the node's
    subscriptions has matched: a reliable writer drops what it sends before the match, so a
    lockstep runner starts the clock only once every reader has matched its writers.
    """
    array = DiagnosticArray()
    array.header.stamp = node.get_clock().now().to_msg()
    status = DiagnosticStatus(level=level, name=node.get_name(), message=message, hardware_id="kuavo")
    matched = {f"publishers:{sub.topic_name}": sub.get_publisher_count() for sub in node.subscriptions}
    status.values = [KeyValue(key=k, value=_text(v)) for k, v in {**values, **matched}.items()]
    array.status = [status]
    return array


def spin(node: Node) -> None:
    """``rclpy.spin`` that ends quietly on SIGINT/SIGTERM.

    rclpy can raise ``RCLError`` ("context is not valid") instead of
    ``ExternalShutdownException`` when a signal shuts the context down while the
    executor builds its wait set; that is a shutdown, not a failure.
    """
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok():
            raise


STACK_DUMP_SIGNAL = signal.SIGUSR1
"""A node prints every thread's Python stack on this signal (:func:`enable_stack_dump`)."""


def enable_stack_dump() -> None:
    """On :data:`STACK_DUMP_SIGNAL` print every thread's Python stack to stderr (``faulthandler``:
    it works while the main thread is blocked in C code). The graph runner sends it to a node
    still running 10 s after SIGINT, before SIGTERM, so the node's log says where it hung."""
    faulthandler.register(STACK_DUMP_SIGNAL, all_threads=True)


def run_node(node_class: type[Node], args: list[str] | None = None, on_exit=None) -> None:
    """The Jazzy ``main``: init, construct, spin until SIGINT/SIGTERM, ``on_exit(node)``, clean up."""
    rclpy.init(args=args)
    enable_stack_dump()
    node = None
    try:
        node = node_class()
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()


class ReasonLog:
    """Log every distinct rejection reason, each at most once per ``period`` seconds.

    Garbage arriving at 500 Hz must not flood the log, but a new kind of
    problem is always reported (the reason's text up to its first digit is the key).
    """

    def __init__(self, node: Node, period: float = 1.0) -> None:
        self.node = node
        self.period = period
        self.last: dict[str, float] = {}
        self.suppressed: dict[str, int] = {}

    def warn(self, what: str, reason: str) -> None:
        key = what + ":" + "".join(ch for ch in reason[:60] if not ch.isdigit())
        now = time.monotonic()
        if now - self.last.get(key, -1e9) >= self.period:
            extra = self.suppressed.pop(key, 0)
            suffix = f" ({extra} more like it suppressed)" if extra else ""
            self.node.get_logger().warning(f"rejected {what}: {reason}{suffix}")
            self.last[key] = now
        else:
            self.suppressed[key] = self.suppressed.get(key, 0) + 1


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


__all__ = [
    "LATCHED_QOS",
    "STREAM_QOS",
    "ConfigError",
    "ReasonLog",
    "declare_config",
    "diagnostic",
    "run_node",
    "spin",
]
