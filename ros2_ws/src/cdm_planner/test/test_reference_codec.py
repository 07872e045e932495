"""The centroidal-trajectory encoding round-trips exactly and rejects malformed messages with the reason."""

import copy

import numpy as np
import pytest

from cdm_planner import reference_codec as codec
from cdm_planner.library import TrajectoryLibrary, source_library_dir


@pytest.fixture(scope="module", params=["in_place", "forward_1.0", "in_place_0.26", "chained_2.0"])
def trajectory(request):
    return TrajectoryLibrary.load(source_library_dir()).trajectory(request.param)


def test_round_trip_is_exact(trajectory):
    """Knots and spec alike: the schedule, the targets and the planner's bounds (chained_2.0:
    tilt bound and sagittal; in_place_0.26: momentum bound)."""
    msg = codec.trajectory_to_msg(trajectory, t_start=12.345678901, jump_id=7)
    back, header = codec.msg_to_trajectory(msg)
    assert header.jump_id == 7 and header.t_start == 12.345678901
    assert back.spec == trajectory.spec
    for name in ("t", "q", "v", "r", "rd", "rdd", "h", "hd", "rho", "f", "beta", "stance"):
        np.testing.assert_array_equal(getattr(back, name), getattr(trajectory, name), err_msg=name)


def test_a_chained_jump_says_which_touchdown_it_starts_from(trajectory):
    import dataclasses

    spec = dataclasses.replace(trajectory.spec, name="chained", apex_rise=None, start_from=trajectory.spec.name)
    back, _ = codec.msg_to_trajectory(codec.trajectory_to_msg(dataclasses.replace(trajectory, spec=spec), 1.0, 2))
    assert back.spec.start_from == trajectory.spec.name
    start_from = codec.msg_to_trajectory(codec.trajectory_to_msg(trajectory, 1.0, 2))[0].spec.start_from
    assert start_from == trajectory.spec.start_from  # None from standing, forward_1.5 for chained_2.0


def test_layout_is_self_describing(trajectory):
    msg = codec.trajectory_to_msg(trajectory, t_start=0.0, jump_id=1)
    knots, channels = msg.layout.dim
    assert knots.label.startswith("cdm_trajectory;version=1;") and knots.size == len(trajectory.t)
    assert channels.label.startswith("t[1],stance[4],r[3],rd[3]")
    assert channels.size == sum(w for _, w in codec.TRAJECTORY_CHANNELS) == 93
    assert len(msg.data) == knots.size * channels.size


def test_decoder_finds_channels_by_name():
    msg = codec.encode_channels({"t": np.arange(3.0), "h": np.ones((3, 3))}, {"jump_id": 1})
    channels, meta = codec.decode_channels(msg)
    assert set(channels) == {"t", "h"} and meta["jump_id"] == "1" and channels["h"].shape == (3, 3)


def corrupt(msg, what):
    bad = copy.deepcopy(msg)
    if what == "nan":
        data = list(bad.data)
        data[5] = float("nan")
        bad.data = data
    elif what == "short":
        bad.data = list(bad.data)[:-1]
    elif what == "version":
        bad.layout.dim[0].label = bad.layout.dim[0].label.replace("version=1", "version=2")
    elif what == "encoding":
        bad.layout.dim[0].label = "something_else;version=1"
    elif what == "channel":
        bad.layout.dim[1].label = bad.layout.dim[1].label.replace("rho[12]", "rho[11],x[1]")
    elif what == "empty":
        bad.layout.dim[0].size = 0
        bad.layout.dim[0].stride = 0
        bad.data = []
    elif what == "dims":
        bad.layout.dim = bad.layout.dim[:1]
    return bad


@pytest.mark.parametrize(
    ("what", "match"),
    [
        ("nan", "non-finite"),
        ("short", "values for"),
        ("version", "version 2"),
        ("encoding", "not 'cdm_trajectory'"),
        ("channel", "channel widths"),
        ("empty", "empty trajectory"),
        ("dims", "2 layout dimensions"),
    ],
)
def test_malformed_messages_are_rejected(trajectory, what, match):
    msg = codec.trajectory_to_msg(trajectory, t_start=1.0, jump_id=1)
    with pytest.raises(codec.ReferenceRejected, match=match):
        codec.msg_to_trajectory(corrupt(msg, what))


def test_non_finite_values_are_never_encoded(trajectory):
    import dataclasses

    bad = dataclasses.replace(trajectory, r=trajectory.r.copy())
    bad.r[3, 0] = np.inf
    with pytest.raises(codec.ReferenceRejected, match="non-finite"):
        codec.trajectory_to_msg(bad, 0.0, 1)


def test_path_follows_the_com(trajectory):
    path = codec.trajectory_to_path(trajectory, t_start=2.5)
    assert len(path.poses) == len(trajectory.t) and path.header.frame_id == "odom"
    last = path.poses[-1]
    assert last.pose.position.x == pytest.approx(trajectory.r[-1, 0])
    assert last.header.stamp.sec + last.header.stamp.nanosec * 1e-9 == pytest.approx(2.5 + trajectory.t[-1])
