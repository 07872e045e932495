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


def test_a_node_prints_its_stacks_on_the_stack_dump_signal():
    """What the graph runner sends a node that ignores SIGINT, before SIGTERM: the node's log then
    shows where it hung, even in a blocking C call (here ``time.sleep``)."""
    import subprocess
    import sys

    from kuavo_description.ros_common import STACK_DUMP_SIGNAL

    code = (
        "import time\n"
        "from kuavo_description.ros_common import enable_stack_dump\n"
        "enable_stack_dump()\n"
        "def hang():\n"
        "    print('ready', flush=True)\n"  # inside hang(): the signal cannot come before it
        "    time.sleep(60)\n"
        "hang()\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        proc.send_signal(STACK_DUMP_SIGNAL)
        time.sleep(1.0)
        assert proc.poll() is None  # the dump does not end the process
    finally:
        proc.kill()
        _, err = proc.communicate(timeout=10)
    assert "most recent call first" in err and "in hang" in err, err
