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


def test_a_node_whose_teardown_hangs_prints_its_stacks_and_exits_1():
    """run_node bounds the clean-up after on_exit (TEARDOWN_TIMEOUT): here destroy_node blocks in
    a C call (``time.sleep``), as rclpy's did once in wbc_node, and SIGINT cannot end it."""
    import os
    import signal
    import subprocess
    import sys

    from kuavo_description.ros_common import TEARDOWN_TIMEOUT

    code = (
        "import time\n"
        "from rclpy.node import Node\n"
        "from kuavo_description.ros_common import run_node, running\n"
        "class Stuck(Node):\n"
        "    def __init__(self):\n"
        "        super().__init__('stuck')\n"
        "    def destroy_node(self):\n"
        "        time.sleep(120)\n"
        "def ready(node, executor):\n"
        "    print('ready', flush=True)\n"
        "    while running():\n"
        "        executor.spin_once(timeout_sec=0.1)\n"
        "run_node(Stuck, ['--ros-args', '-r', '__ns:=/teardown_test'], run=ready)\n"
    )
    env = {**os.environ, "ROS_DOMAIN_ID": str(random.randint(100, 200))}
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    try:
        assert proc.stdout.readline().strip() == "ready"
        proc.send_signal(signal.SIGINT)
        started = time.monotonic()
        status = proc.wait(timeout=TEARDOWN_TIMEOUT + 20.0)
        took = time.monotonic() - started
    finally:
        proc.kill()
        _, err = proc.communicate(timeout=10)
    assert status == 1, err
    assert TEARDOWN_TIMEOUT - 0.5 < took < TEARDOWN_TIMEOUT + 10.0
    assert "most recent call first" in err and "in destroy_node" in err, err


def test_a_node_exits_without_waiting_for_its_objects_finalisers():
    """After its clean-up the process exits 0 at once: a finaliser that would block (as rclpy's
    once did after the clean-up, deaf to signals) never runs."""
    code = (
        "import time\n"
        "from rclpy.node import Node\n"
        "from kuavo_description.ros_common import run_node, running\n"
        "class Lingers(Node):\n"
        "    def __init__(self):\n"
        "        super().__init__('lingers')\n"
        "    def __del__(self):\n"
        "        time.sleep(120)\n"
        "def ready(node, executor):\n"
        "    print('ready', flush=True)\n"
        "    while running():\n"
        "        executor.spin_once(timeout_sec=0.1)\n"
        "run_node(Lingers, on_exit=lambda node: print('exit', flush=True), run=ready)\n"
    )
    status, out = _interrupted(code, "ready", timeout=30.0)
    assert status == 0
    assert out.strip() == "exit"


def _interrupted(code: str, first_line: str, env: dict[str, str] | None = None, timeout: float = 10.0):
    """Run ``code`` (a script that calls ``run_node``) in a process of its own, on a domain of its
    own; after its first line of output (which must be ``first_line``) send it SIGINT, and
    return its exit status and the rest of its output."""
    import os
    import signal
    import subprocess
    import sys
    import threading

    env = {**os.environ, "ROS_DOMAIN_ID": str(random.randint(100, 200)), **(env or {})}
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=env)
    watchdog = threading.Timer(30.0, proc.kill)  # nothing printed: readline() returns "" instead of blocking
    watchdog.start()
    try:
        assert proc.stdout.readline().strip() == first_line
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=timeout)
    finally:
        watchdog.cancel()
        proc.kill()
    return proc.returncode, out


def test_the_executor_follows_the_environment(monkeypatch):
    from rclpy.executors import SingleThreadedExecutor

    from kuavo_description.ros_common import EXECUTOR_ENV, make_executor

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=random.randint(100, 200))
    try:
        monkeypatch.setenv(EXECUTOR_ENV, "single")
        assert isinstance(make_executor(context), SingleThreadedExecutor)
        monkeypatch.delenv(EXECUTOR_ENV)
        assert type(make_executor(context)).__name__ == "EventsExecutor"  # rclpy 7.1 has it
        assert isinstance(make_executor(context, kind="single"), SingleThreadedExecutor)
        monkeypatch.setenv(EXECUTOR_ENV, "multi")
        with pytest.raises(ValueError, match="must be 'events' or 'single'"):
            make_executor(context)
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize("executor", ["events", "single"])
def test_a_spun_node_runs_its_timers_and_stops_on_sigint(executor):
    """``run_node`` on either executor fires timers and returns on SIGINT: the events executor's
    own ``spin()`` did neither (rclpy 7.1.5), so ``spin`` loops on ``spin_once``."""
    from kuavo_description.ros_common import EXECUTOR_ENV

    code = (
        "from rclpy.node import Node\n"
        "from kuavo_description.ros_common import run_node, running\n"
        "class Ticker(Node):\n"
        "    def __init__(self):\n"
        "        super().__init__('ticker')\n"
        "        self.n = 0\n"
        "        self.create_timer(0.02, self.tick)\n"
        "    def tick(self):\n"
        "        self.n += 1\n"
        "        if self.n == 5:\n"
        "            print('five ticks', flush=True)\n"
        "run_node(Ticker, on_exit=lambda node: print('exit after', node.n, 'ticks', flush=True))\n"
    )
    status, out = _interrupted(code, "five ticks", env={EXECUTOR_ENV: executor})
    assert status == 0
    assert out.startswith("exit after")


def test_graph_nodes_give_their_topics_no_qos_event_handlers():
    """``GraphNode``: no event handler, so no waitable, per publisher or subscription (rclpy's
    default gives each two); a caller's own event callbacks are still honoured."""
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.node import Node
    from std_msgs.msg import String

    from kuavo_description.ros_common import STREAM_QOS, GraphNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=random.randint(100, 200))
    try:
        plain, graph = Node("plain", context=context), GraphNode("graph", context=context)
        for node in (plain, graph):
            node.create_publisher(String, "/a", STREAM_QOS)
            node.create_subscription(String, "/b", lambda _m: None, STREAM_QOS)
        # incompatible QoS and type per endpoint: these two and the node's own /parameter_events writer
        assert len(list(plain.waitables)) == 6
        assert list(graph.waitables) == []  # its /parameter_events writer included
        graph.create_subscription(
            String, "/c", lambda _m: None, STREAM_QOS, event_callbacks=SubscriptionEventCallbacks(matched=print)
        )
        assert len(list(graph.waitables)) == 3  # matched, and the two defaults it did not switch off
    finally:
        rclpy.shutdown(context=context)
