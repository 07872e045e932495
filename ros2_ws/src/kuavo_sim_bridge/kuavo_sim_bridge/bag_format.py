"""What this project's bags declare about their topics (ROS-free; ``rosbags`` types).

One place for the offered QoS written into metadata.yaml, shared by the graph's recorder
(:mod:`kuavo_sim_bridge.recorder_node`) and the in-process writer
(:mod:`kuavo_bringup.bag_writer`), so playback re-creates the graph's QoS either way.
"""

from __future__ import annotations

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

_ZERO = QosTime(sec=0, nsec=0)


def offered_qos(latched: bool) -> Qos:
    """The graph's publishers: reliable, volatile depth 10; latched ones transient-local depth 1."""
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
