"""description_node as a real process, started the way `ros2 run` starts it."""

import os
import random
import shutil
import signal
import subprocess
import time

import pytest

from kuavo_description.model import package_share_dir, urdf_path

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")


def executable(package: str, name: str) -> str:
    """install/<pkg>/lib/<pkg>/<name>, as `ros2 run <pkg> <name>` resolves it."""
    prefix = package_share_dir().parents[1]
    path = prefix / "lib" / package / name
    if not path.exists():
        found = shutil.which(name)
        pytest.fail(f"{path} not installed (workspace not built?); on PATH: {found}")
    return str(path)


@pytest.fixture
def domain_id():
    return random.randint(100, 200)


def start(args, domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stop(proc):
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def receive_latched(domain_id, timeout=20.0):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        node = rclpy.create_node("test_description_listener", context=context)
        received = []
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(String, "/robot_description", lambda m: received.append(m.data), qos)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + timeout
        while not received and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        node.destroy_node()
        return received
    finally:
        rclpy.try_shutdown(context=context)


def test_latches_the_urdf_for_late_joiners(domain_id):
    params = package_share_dir() / "config" / "description_node.yaml"
    proc = start(
        [executable("kuavo_description", "description_node"), "--ros-args", "--params-file", str(params)], domain_id
    )
    try:
        time.sleep(1.0)  # subscribe after the one publication: transient-local must replay it
        assert proc.poll() is None, stop(proc)
        received = receive_latched(domain_id)
    finally:
        log = stop(proc)
    assert received, f"no /robot_description within 20 s; node log:\n{log}"
    assert received[0] == urdf_path().read_text()
    assert "latched urdf" in log


def test_rejects_an_unknown_format(domain_id):
    proc = start([executable("kuavo_description", "description_node"), "--ros-args", "-p", "format:=sdf"], domain_id)
    out, _ = proc.communicate(timeout=20)
    assert proc.returncode != 0
    assert "format must be one of" in out
