"""The shared ROS layer's diagnostics report what each subscription has matched."""

import random
import time

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")


def test_diagnostics_carry_each_subscriptions_matched_publishers():
    from diagnostic_msgs.msg import DiagnosticStatus
    from std_msgs.msg import String

    from kuavo_description.ros_common import STREAM_QOS, diagnostic

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=random.randint(100, 200))
    try:
        reader = rclpy.create_node("reader", context=context)
        writer = rclpy.create_node("writer", context=context)
        reader.create_subscription(String, "/a", lambda _m: None, STREAM_QOS)
        reader.create_subscription(String, "/b", lambda _m: None, STREAM_QOS)

        def matched() -> dict[str, str]:
            (status,) = diagnostic(reader, DiagnosticStatus.OK, "ok", {"count": 3}).status
            return {kv.key: kv.value for kv in status.values}

        assert matched() == {"count": "3", "publishers:/a": "0", "publishers:/b": "0"}
        writer.create_publisher(String, "/a", STREAM_QOS)
        deadline = time.monotonic() + 10.0
        while matched()["publishers:/a"] != "1" and time.monotonic() < deadline:
            time.sleep(0.05)
        assert matched() == {"count": "3", "publishers:/a": "1", "publishers:/b": "0"}
    finally:
        rclpy.shutdown(context=context)
