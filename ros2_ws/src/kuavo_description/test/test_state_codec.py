"""Robot state from /odom + /joint_states, and stamp matching."""

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from kuavo_description.model import load_kuavo
from kuavo_description.state_codec import StampMatcher, StateRejected, configuration


def messages(kuavo, q, v, t_ns=5_002_000_000):
    joints, odom = JointState(), Odometry()
    for m in (joints, odom):
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    joints.name = list(reversed(kuavo.joint_names))  # order must not matter
    joints.position = [float(x) for x in reversed(q[kuavo.pin_q_index])]
    joints.velocity = [float(x) for x in reversed(v[kuavo.pin_v_index])]
    p, o = odom.pose.pose.position, odom.pose.pose.orientation
    p.x, p.y, p.z = (float(x) for x in q[0:3])
    o.x, o.y, o.z, o.w = (float(x) for x in q[3:7])
    lin, ang = odom.twist.twist.linear, odom.twist.twist.angular
    lin.x, lin.y, lin.z = (float(x) for x in v[0:3])
    ang.x, ang.y, ang.z = (float(x) for x in v[3:6])
    return odom, joints


def test_configuration_round_trip_and_rejections():
    kuavo = load_kuavo()
    rng = np.random.default_rng(0)
    q, v = kuavo.random_configuration(rng), rng.normal(size=16)
    odom, joints = messages(kuavo, q, v)
    q2, v2 = configuration(kuavo, odom, joints)
    np.testing.assert_allclose(q2, q, atol=1e-12)
    np.testing.assert_allclose(v2, v, atol=1e-12)
    joints.name = joints.name[1:]
    with pytest.raises(StateRejected, match="lacks"):
        configuration(kuavo, odom, joints)
    odom, joints = messages(kuavo, q, v)
    joints.velocity = joints.velocity[:-1]
    with pytest.raises(StateRejected, match="velocities"):
        configuration(kuavo, odom, joints)
    odom, joints = messages(kuavo, q, v)
    odom.pose.pose.orientation.w = 3.0
    with pytest.raises(StateRejected, match="unit quaternion"):
        configuration(kuavo, odom, joints)
    odom, joints = messages(kuavo, q, v)
    odom.twist.twist.linear.x = float("inf")
    with pytest.raises(StateRejected, match="non-finite"):
        configuration(kuavo, odom, joints)


def test_stamp_matcher_pairs_by_stamp_in_any_order_and_drops_stale_ticks():
    kuavo = load_kuavo()
    q, v = kuavo.q_nominal, np.zeros(16)
    matcher = StampMatcher(("odom", "joints"), max_pending=2)
    o1, j1 = messages(kuavo, q, v, 1_000)
    o2, j2 = messages(kuavo, q, v, 2_000)
    assert matcher.add("joints", j1) is None
    assert matcher.add("odom", o2) is None
    stamp, msgs = matcher.add("joints", j2)
    assert stamp == 2_000 and msgs == {"odom": o2, "joints": j2}
    stamp, msgs = matcher.add("odom", o1)
    assert stamp == 1_000 and msgs["joints"] is j1
    for t in (3_000, 4_000, 5_000):
        matcher.add("odom", messages(kuavo, q, v, t)[0])
    assert matcher.dropped == 1 and sorted(matcher.pending) == [4_000, 5_000]
