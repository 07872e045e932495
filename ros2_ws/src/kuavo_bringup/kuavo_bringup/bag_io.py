"""Read the project's bags without ROS: rosbags for decoding, mcap as an independent check.

ROS-free (``rosbags`` and ``mcap`` are plain Python packages).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


def mcap_file(bag: Path) -> Path:
    files = sorted(Path(bag).glob("*.mcap"))
    if not files:
        raise FileNotFoundError(f"no .mcap file in {bag}")
    return files[0]


def counts_rosbags(bag: Path) -> dict[str, int]:
    """Messages per topic, as rosbags reads the bag directory (metadata.yaml + MCAP)."""
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        return dict(Counter(c.topic for c, _, _ in reader.messages()))


def counts_mcap(bag: Path, stream: bool = False) -> dict[str, int]:
    """Messages per topic with the ``mcap`` package; ``stream`` reads record by record (no summary needed)."""
    from mcap.reader import make_reader
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    counts: Counter[str] = Counter()
    with open(mcap_file(bag), "rb") as f:
        if not stream:
            for _, channel, _ in make_reader(f).iter_messages():
                counts[channel.topic] += 1
            return dict(counts)
        channels: dict[int, str] = {}
        try:
            for record in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    counts[channels[record.channel_id]] += 1
        except Exception:  # truncated file: everything up to the last complete record counts
            pass
    return dict(counts)


def last_log_time_ns(bag: Path) -> int:
    """Newest message log time readable by streaming the MCAP file (works on a truncated file)."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    newest = 0
    with open(mcap_file(bag), "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Message):
                    newest = max(newest, record.log_time)
        except Exception:  # truncated file: stop at the last complete record
            pass
    return newest


def messages(bag: Path, topic: str) -> list:
    """Decoded messages of one topic, in bag order."""
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]


def timed_messages(bag: Path, topic: str) -> list[tuple[float, object]]:
    """(log time [s], decoded message) of one topic, in bag order."""
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t * 1e-9, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages(connections=conns)]


def joint_state_arrays(bag: Path, topic: str = "/joint_states") -> dict[str, np.ndarray]:
    """t [s], position, velocity, effort arrays of a JointState topic."""
    msgs = messages(bag, topic)
    return {
        "t": np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs]),
        "position": np.array([m.position for m in msgs]),
        "velocity": np.array([m.velocity for m in msgs]),
        "effort": np.array([m.effort for m in msgs]),
    }


def odometry_arrays(bag: Path, topic: str) -> dict[str, np.ndarray]:
    msgs = messages(bag, topic)
    return {
        "t": np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs]),
        "position": np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z] for m in msgs]),
        "linear": np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z] for m in msgs]),
    }
