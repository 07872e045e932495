"""``recorder_node``: records the graph into a rosbag2 (version 9) MCAP bag, like ``ros2 bag record``.

Subscribes with ``raw=True`` (CDR bytes, no deserialisation) to every topic it
discovers (or to the ``topics`` parameter's list), matching latched publishers
with transient-local QoS and writing that offered QoS into the bag so playback
re-latches /robot_description. The bag is written with ``rosbags`` (metadata.yaml
with type hashes, MCAP with statistics and message indexes).

Progress: /diagnostics at 5 Hz carries the per-topic counts (``total`` too), so a
runner can wait until the recorder has drained its queues before stopping it, and
``publishers:<topic>``, the publishers each subscription has matched, so a runner can
start the clock only once every writer is matched (a reliable writer drops what it
sends before the match).

Its periodic work (discovery, flushes, diagnostics) runs in its own loop between the
executor's ``spin_once`` calls (:meth:`RecorderNode.run`), not in timers. On rclpy's events
executor the timer version, whose discovery callback created the subscriptions, stalled
once in 16 graph tests: discovery stopped after one topic and no diagnostics came. The
cause inside the executor is not known; nothing here depends on its timers now.

Crash safety: every ``flush_period`` seconds the open MCAP chunk is closed and the
file flushed, so after SIGKILL the data file is readable (by a streaming MCAP
reader) up to the last flush. SIGINT/SIGTERM finalise the bag.
"""

from __future__ import annotations

import importlib
import json
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import Executor
from rclpy.qos import DurabilityPolicy
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from kuavo_description.ros_common import LATCHED_QOS, STREAM_QOS, GraphNode, diagnostic, run_node, running
from kuavo_sim_bridge.bag_format import offered_qos

DEFAULT_EXCLUDE = ("/rosout", "/parameter_events")
DIAGNOSTICS_PERIOD = 0.2  # [s]


def message_class(type_name: str) -> type:
    """'sensor_msgs/msg/JointState' -> the Python message class."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


class RecorderNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("recorder_node")
        ro = ParameterDescriptor(read_only=True)
        output = str(self.declare_parameter("output", "", ro).value)
        self.topics = list(self.declare_parameter("topics", [""], ro).value)
        self.topics = [t for t in self.topics if t]
        self.exclude = set(self.declare_parameter("exclude", list(DEFAULT_EXCLUDE), ro).value)
        discovery_period = float(self.declare_parameter("discovery_period", 0.1, ro).value)
        flush_period = float(self.declare_parameter("flush_period", 1.0, ro).value)
        if not output:
            raise ValueError("parameter output (bag directory) is required")
        self.path = Path(output)
        if self.path.exists():
            raise ValueError(f"bag directory {self.path} exists already; choose a new one")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.periodic = ((discovery_period, self._discover), (flush_period, self._flush),
                         (DIAGNOSTICS_PERIOD, self._diagnostics))  # fmt: skip
        self.get_logger().info(f"recording {'all topics' if not self.topics else self.topics} to {self.path}")

    def run(self, executor: Executor) -> None:
        """Deliver messages and, when each falls due, do the periodic work, until shutdown."""
        due = [time.monotonic()] * len(self.periodic)
        while running():
            for i, (period, work) in enumerate(self.periodic):
                if time.monotonic() >= due[i]:
                    work()
                    due[i] = time.monotonic() + period
            executor.spin_once(timeout_sec=max(0.0, min(due) - time.monotonic()))

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.connections or topic in self.exclude or (self.topics and topic not in self.topics):
                continue
            type_name = types[0]
            try:
                cls = message_class(type_name)
            except (ImportError, AttributeError, ValueError) as exc:
                self.get_logger().warning(f"cannot record {topic} ({type_name}): {exc}")
                self.exclude.add(topic)
                continue
            latched = any(
                info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                for info in self.get_publishers_info_by_topic(topic)
            )
            qos = LATCHED_QOS if latched else STREAM_QOS
            self.connections[topic] = self.writer.add_connection(
                topic,
                type_name,
                typestore=self.typestore,
                serialization_format="cdr",
                offered_qos_profiles=[offered_qos(latched)],
            )
            self.counts[topic] = 0
            self.create_subscription(cls, topic, lambda data, t=topic: self._write(t, data), qos, raw=True)
            self.get_logger().info(f"recording {topic} [{type_name}]{' (latched)' if latched else ''}")

    def _write(self, topic: str, data: bytes) -> None:
        self.writer.write(self.connections[topic], time.time_ns(), data)
        self.counts[topic] += 1

    def _diagnostics(self) -> None:
        total = sum(self.counts.values())
        self.pub_diag.publish(
            diagnostic(self, DiagnosticStatus.OK, f"{total} messages", {"total": total, **self.counts})
        )

    def _flush(self) -> None:
        storage = self.writer.storage
        if storage is not None and storage.chunk.bio.tell():
            storage.close_chunk()
        if storage is not None:
            storage.bio.flush()

    def close(self) -> None:
        self.writer.close()
        # After SIGINT the rclpy context is gone; print instead of logging to /rosout.
        print(f"[recorder_node] closed {self.path}; recorded " + json.dumps(self.counts), file=sys.stderr, flush=True)


def main(args: list[str] | None = None) -> None:
    run_node(RecorderNode, args, on_exit=RecorderNode.close, run=RecorderNode.run)


if __name__ == "__main__":
    main()
