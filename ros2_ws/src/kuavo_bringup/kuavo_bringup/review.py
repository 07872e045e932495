"""``./kuavo review PATH``: plots and a jump summary from any bag of this project (no ROS needed).

ROS-free: reads the bag with ``rosbags`` (node-graph bags and in-process bags have the
same topics). From /ground_truth/odom and /joint_states at each common stamp, Pinocchio
gives the whole-body CoM, its velocity (A_G q̇ / m) and the heel/toe heights; the feet's
contact comes from /foot_contact/{l,r}_sole (normal force above ``CONTACT_FORCE``). The
estimated velocity is /odom's, and a /cmd_jump stream (if any) is the command; each jump's
takeoff target is its plan's (/planner/reference, node-graph bags) or else the command in
force at its takeoff.

Jumps are found from the measured contact: a flight is both feet unloaded for at least
``MIN_FLIGHT``. Per jump the summary gives takeoff, touchdown, the CoM rise above its
height before the jump (apex − before), the foot clearance (the lower foot's lowest point
at its highest), the distance travelled, the peak torso tilt and whether it landed:

    landed = both feet loaded again, no fall before the next jump (or the end), and
             the peak torso tilt from takeoff to the next jump below ``LANDED_TILT``.

The run ends *standing still* when the CoM speed stays below ``STILL_SPEED`` over the last
``STILL_WINDOW`` seconds with both feet loaded.

Outputs, next to each bag (or in ``--out``): ``review.png`` (CoM height and x, torso tilt
and pitch, hip and knee pitch, foot heights, contact, velocity against the command) and
``review.json``; the table is printed.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from cdm_planner import reference_codec
from cdm_planner.phase_codec import msg_to_phase
from kuavo_bringup import bag_io
from kuavo_bringup.outcome import LANDED_TILT, STILL_SPEED, end_state, standing_still
from kuavo_bringup.outcome import landed as outcome_landed
from kuavo_description.model import KuavoModel, load_kuavo
from kuavo_description.state_codec import configuration, stamp_ns

CONTACT_FORCE = 5.0  # [N] normal force above which a foot counts as loaded
MIN_FLIGHT = 0.02  # [s]
FALL_TILT = 60.0  # [deg] (the sim's fall detection)
FALL_HEIGHT = 0.35  # [m] base height below which the robot has fallen (the sim's)


@dataclass(frozen=True)
class RunSeries:
    """A bag's whole-body trajectory at the common stamps of /ground_truth/odom and /joint_states."""

    t: np.ndarray  # (n,) [s]
    p_W_com: np.ndarray  # (n, 3)
    v_W_com: np.ndarray  # (n, 3)
    base_height: np.ndarray  # (n,)
    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    tilt_deg: np.ndarray
    joints: dict[str, np.ndarray]  # name -> (n,) [rad]
    sole_height: np.ndarray  # (n, 2) lowest heel/toe point per foot [m]
    p_W_feet_x: np.ndarray  # (n, 2) mean heel/toe x per foot [m]
    contact: np.ndarray  # (n, 2) bool
    v_est: np.ndarray | None  # (m, 3) /odom linear velocity in the world, with t_est
    t_est: np.ndarray | None
    command: np.ndarray | None  # (k, 3): t, v_x, v_y of /cmd_jump
    launches: np.ndarray | None = None  # [s] where the supervisor's phase turned to "launch" (:func:`launch_starts`)
    chained_launches: np.ndarray | None = None  # [s] chained jumps' launches, straight from flight
    plan_targets: np.ndarray | None = None  # (p, 2): t_start [s], takeoff v_x [m/s] of each /planner/reference


@dataclass
class JumpSummary:
    index: int
    takeoff: float
    touchdown: float | None
    flight_time: float | None
    com_rise: float
    foot_clearance: float
    distance: float
    peak_tilt_deg: float
    landed: bool


def _stamps(msgs) -> np.ndarray:
    return np.array([stamp_ns(m) for m in msgs], dtype=np.int64)


def load_series(bag: Path, kuavo: KuavoModel) -> RunSeries:
    """The trajectory of one bag directory; raises ValueError if the topics are missing."""
    counts = bag_io.counts_rosbags(bag)
    for topic in ("/ground_truth/odom", "/joint_states"):
        if not counts.get(topic):
            raise ValueError(f"{bag} has no {topic} messages (topics: {sorted(counts)})")
    timed_odom = bag_io.timed_messages(bag, "/ground_truth/odom")
    odom = [m for _, m in timed_odom]
    joints = bag_io.messages(bag, "/joint_states")
    t_odom, t_joints = _stamps(odom), _stamps(joints)
    common, i_odom, i_joints = np.intersect1d(t_odom, t_joints, return_indices=True)
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    n = common.size
    com, vcom, rpy = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    soles, feet_x, base_z = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n)
    q_joints = np.zeros((n, len(kuavo.joint_names)))
    for k, (a, b) in enumerate(zip(i_odom, i_joints, strict=True)):
        q, v = configuration(kuavo, odom[a], joints[b])
        h = pin.computeCentroidalMomentum(model, data, q, v)
        com[k], vcom[k] = data.com[0], h.linear / kuavo.total_mass
        pin.framesForwardKinematics(model, data, q)
        points = np.array([data.oMf[i].translation for i in kuavo.contact_frame_ids])
        soles[k] = points[:2, 2].min(), points[2:, 2].min()
        feet_x[k] = points[:2, 0].mean(), points[2:, 0].mean()
        R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        rpy[k] = pin.rpy.matrixToRpy(R)
        base_z[k] = q[2]
        q_joints[k] = q[kuavo.pin_q_index]
    t = common * 1e-9
    contact = np.zeros((n, 2), dtype=bool)
    for side, sole in enumerate(("l_sole", "r_sole")):
        wrenches = bag_io.messages(bag, f"/foot_contact/{sole}") if counts.get(f"/foot_contact/{sole}") else []
        if wrenches:
            t_w = _stamps(wrenches) * 1e-9
            fz = np.array([m.wrench.force.z for m in wrenches])
            idx = np.clip(np.searchsorted(t_w, t), 0, len(t_w) - 1)
            contact[:, side] = np.abs(fz[idx]) > CONTACT_FORCE
        else:  # no force topic: kinematic contact
            contact[:, side] = soles[:, side] < 0.005
    v_est = t_est = None
    if counts.get("/odom"):
        est = bag_io.messages(bag, "/odom")
        t_est = _stamps(est) * 1e-9
        v_est = np.zeros((len(est), 3))
        for k, m in enumerate(est):
            o, lin = m.pose.pose.orientation, m.twist.twist.linear
            v_est[k] = pin.Quaternion(o.w, o.x, o.y, o.z).toRotationMatrix() @ [lin.x, lin.y, lin.z]
    command = None
    if counts.get("/cmd_jump"):
        # Twist has no stamp: the log time is when the command was sent, in the recorder's clock
        # (wall time in the node graph, sim time in-process), mapped onto the sim's stamps through
        # /ground_truth/odom's (log time, stamp) pairs.
        t_log = np.array([t for t, _ in timed_odom])
        t_sim = t_odom * 1e-9
        command = np.array(
            [[np.interp(t, t_log, t_sim), m.linear.x, m.linear.y] for t, m in bag_io.timed_messages(bag, "/cmd_jump")]
        )
    tilt = np.degrees(np.arccos(np.clip(np.cos(rpy[:, 0]) * np.cos(rpy[:, 1]), -1.0, 1.0)))
    launches, chained_launches = launches_by_kind(bag, counts)
    return RunSeries(
        launches=launches,
        chained_launches=chained_launches,
        plan_targets=plan_targets(bag) if counts.get("/planner/reference") else None,
        t=t,
        p_W_com=com,
        v_W_com=vcom,
        base_height=base_z,
        roll_deg=np.degrees(rpy[:, 0]),
        pitch_deg=np.degrees(rpy[:, 1]),
        tilt_deg=tilt,
        joints={name: q_joints[:, i] for i, name in enumerate(kuavo.joint_names)},
        sole_height=soles,
        p_W_feet_x=feet_x,
        contact=contact,
        v_est=v_est,
        t_est=t_est,
        command=command,
    )


def plan_targets(bag: Path) -> np.ndarray:
    """(t_start [s], takeoff v_x [m/s]) of every plan on /planner/reference, from its metadata."""
    rows = []
    for msg in bag_io.messages(bag, "/planner/reference"):
        _, meta = reference_codec.decode_channels(msg)
        rows.append((float(meta["t_start"]), float(meta["takeoff_velocity_x"])))
    return np.array(rows).reshape(-1, 2)


def launch_starts(bag: Path, counts: dict[str, int] | None = None, chained: bool = False) -> np.ndarray | None:
    """Sim-time stamps [s] at which the jump supervisor's phase turns to "launch" from standing
    (``chained``: instead the chained jumps' launches, straight from flight); None if the bag
    has no phases (:func:`launches_by_kind`)."""
    return launches_by_kind(bag, counts)[1 if chained else 0]


def launches_by_kind(
    bag: Path, counts: dict[str, int] | None = None
) -> tuple[np.ndarray, np.ndarray] | tuple[None, None]:
    """(from standing, chained) launch stamps [s] from one pass over the bag's phases.

    From /supervisor/phase where the bag has it (the node graph's ``supervisor_node``: one
    message per control tick, ``stamp_ns`` the state tick it answers), else from /diagnostics
    statuses with a ``phase`` value (the in-process recorder's, stamped in sim time). Not
    from the graph's /diagnostics: its nodes stamp those with their own clock, wall time,
    and a jump's window then never found the next launch (the first jump of a 0.5 → 1.0 m/s
    graph run was scored over the next launch: 0.318 m instead of 0.223 m).
    """
    counts = bag_io.counts_rosbags(bag) if counts is None else counts
    if counts.get("/supervisor/phase"):
        phases = sorted((msg_to_phase(m) for m in bag_io.messages(bag, "/supervisor/phase")), key=lambda p: p[0])
        ticks = [(stamp * 1e-9, state.phase) for stamp, state in phases]
    elif counts.get("/diagnostics"):
        ticks = []
        for array in bag_io.messages(bag, "/diagnostics"):
            for status in array.status:
                phase = next((kv.value for kv in status.values if kv.key == "phase"), None)
                if phase is not None:
                    ticks.append((stamp_ns(array) * 1e-9, phase))
    else:
        return None, None
    if not ticks:
        return None, None
    standing, chained, previous = [], [], None
    for t_stamp, phase in ticks:
        # A launch straight from flight is a chained jump's, whose launch is the landing of the
        # jump before: that jump's window runs on to the next takeoff.
        if phase == "launch" and previous != "launch":
            (chained if previous == "flight" else standing).append(t_stamp)
        previous = phase
    return np.array(standing), np.array(chained)


def detect_jumps(s: RunSeries) -> list[JumpSummary]:
    """Flights (both feet unloaded ≥ MIN_FLIGHT) and what each jump achieved.

    A jump's window (peak tilt, feet down, distance) runs from its takeoff to the start of the
    next jump's launch when the bag has the supervisor's phases, as the loop's own records
    count it, else to the next takeoff (which adds the next launch's lean).
    """
    air = ~s.contact.any(axis=1)
    edges = np.diff(np.r_[0, air.astype(int), 0])
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)  # ends: first loaded index
    flights = [(a, b) for a, b in zip(starts, ends, strict=True) if s.t[min(b, len(s.t) - 1)] - s.t[a] >= MIN_FLIGHT]
    fallen = (s.tilt_deg > FALL_TILT) | (s.base_height < FALL_HEIGHT)
    jumps = []
    chained = s.chained_launches if s.chained_launches is not None else np.zeros(0)
    for j, (a, b) in enumerate(flights):
        before = s.t >= s.t[a] - 1.0
        launch = np.flatnonzero(before & (s.t <= s.t[a]))
        z_before = float(s.p_W_com[launch[0], 2]) if launch.size else float(s.p_W_com[a, 2])
        until = flights[j + 1][0] if j + 1 < len(flights) else len(s.t)
        touchdown = float(s.t[b]) if b < len(s.t) else None
        if s.launches is not None and touchdown is not None:
            t_next = s.t[until] if until < len(s.t) else np.inf
            nxt = s.launches[(s.launches > touchdown) & (s.launches < t_next)]
            if nxt.size:
                until = max(int(np.searchsorted(s.t, nxt[0])), b + 1)
        # A chained jump's cycle runs from the touchdown it started at to the next one's (the
        # loop's JumpRecord.distance); a jump whose landing is a chained launch has both feet
        # down at some tick of that stance, not necessarily at the tick before the next takeoff.
        start = launch[0] if launch.size else a
        end, feet_down = until, bool(s.contact[until - 1].all())
        if chained.size:
            before_takeoff = chained[(chained <= s.t[a]) & (chained > s.t[a] - 1.0)]
            if before_takeoff.size:
                start = int(np.searchsorted(s.t, before_takeoff[-1]))
            if touchdown is not None:
                after = chained[(chained >= touchdown) & (chained < (s.t[until] if until < len(s.t) else np.inf))]
                if after.size:
                    end = int(np.searchsorted(s.t, after[0]))
                    feet_down = bool(s.contact[b:until].all(axis=1).any())
        window = slice(a, until)
        peak_tilt = float(s.tilt_deg[window].max())
        no_fall = touchdown is not None and not fallen[window].any()
        landed = outcome_landed(no_fall, peak_tilt, feet_down)
        jumps.append(
            JumpSummary(
                index=j,
                takeoff=float(s.t[a]),
                touchdown=touchdown,
                flight_time=None if touchdown is None else touchdown - float(s.t[a]),
                com_rise=float(s.p_W_com[a:b, 2].max() - z_before),
                foot_clearance=float(s.sole_height[a:b].min(axis=1).max()),
                distance=float(s.p_W_com[end - 1, 0] - s.p_W_com[start, 0]),
                peak_tilt_deg=peak_tilt,
                landed=landed,
            )
        )
    return jumps


def summarize(s: RunSeries, jumps: list[JumpSummary]) -> dict:
    fallen = bool(((s.tilt_deg > FALL_TILT) | (s.base_height < FALL_HEIGHT)).any())
    speed = np.linalg.norm(s.v_W_com, axis=1)
    still = standing_still(s.t, speed, s.contact)
    max_speed, feet_down = end_state(s.t, speed, s.contact)
    summary = {
        "duration_s": float(s.t[-1] - s.t[0]),
        "jumps": [asdict(j) for j in jumps],
        "all_landed": bool(jumps) and all(j.landed for j in jumps),
        "fallen": fallen,
        "standing_still_at_end": still,
        "end_state": {  # over the last STILL_WINDOW: what standing_still_at_end judged
            "max_com_speed_mps": max_speed,
            "feet_down": {"left": bool(feet_down[0]), "right": bool(feet_down[1])},
        },
        "peak_tilt_deg": float(s.tilt_deg.max()),
        "bounds": {"landed_tilt_deg": LANDED_TILT, "still_speed_mps": STILL_SPEED, "contact_force_N": CONTACT_FORCE},
    }
    targets = jump_targets(s, jumps)
    if targets is not None:
        # Tracking: the command is a takeoff velocity; per jump, the CoM's forward velocity at
        # takeoff against the velocity that jump was planned for.
        errors = []
        for j, target in zip(jumps, targets, strict=True):
            if np.isfinite(target):
                k = min(int(np.searchsorted(s.t, j.takeoff)), len(s.t) - 1)
                errors.append(float(s.v_W_com[k, 0] - target))
        summary["takeoff_velocity_error_mps"] = errors
    return summary


def jump_targets(s: RunSeries, jumps: list[JumpSummary]) -> list[float] | None:
    """The takeoff velocity each jump was planned for (NaN where none is known); None without commands.

    The planner's plans (/planner/reference, in node-graph bags) say it exactly: the plan that
    started last before the takeoff. Without them, the /cmd_jump in force at the takeoff: an
    in-process bag writes each jump's command as the jump starts. (The node graph's commands
    are not that: the planner queues each behind the jump executing, so a command sent during
    a launch is the next jump's.)
    """
    if s.plan_targets is not None and len(s.plan_targets):
        source = s.plan_targets
    elif s.command is not None and len(s.command):
        source = s.command[:, :2]
    else:
        return None
    targets = []
    for j in jumps:
        before = source[source[:, 0] <= j.takeoff]
        targets.append(float(before[-1, 1]) if before.size else float("nan"))
    return targets


def plot(s: RunSeries, jumps: list[JumpSummary], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(6, 1, figsize=(9, 12), sharex=True, constrained_layout=True)
    for a in ax:
        for j in jumps:
            a.axvspan(j.takeoff, j.touchdown or s.t[-1], color="tab:orange", alpha=0.15, lw=0)
        a.grid(alpha=0.3)
    ax[0].plot(s.t, s.p_W_com[:, 2], label="CoM z")
    ax[0].plot(s.t, s.base_height, label="base z", alpha=0.6)
    ax[0].set_ylabel("height [m]")
    ax[1].plot(s.t, s.p_W_com[:, 0], label="CoM x")
    ax[1].plot(s.t, s.p_W_feet_x[:, 0], label="left foot x", alpha=0.7)
    ax[1].plot(s.t, s.p_W_feet_x[:, 1], label="right foot x", alpha=0.7)
    ax[1].set_ylabel("x [m]")
    ax[2].plot(s.t, s.pitch_deg, label="torso pitch")
    ax[2].plot(s.t, s.roll_deg, label="torso roll")
    ax[2].plot(s.t, s.tilt_deg, label="tilt", color="k", lw=0.8)
    ax[2].set_ylabel("[deg]")
    for name in ("l_hip_pitch", "l_knee_pitch", "r_hip_pitch", "r_knee_pitch"):
        if name in s.joints:
            ax[3].plot(s.t, np.degrees(s.joints[name]), label=name)
    ax[3].set_ylabel("joint [deg]")
    ax[4].plot(s.t, s.sole_height[:, 0] * 100, label="left foot")
    ax[4].plot(s.t, s.sole_height[:, 1] * 100, label="right foot")
    ax[4].step(s.t, s.contact[:, 0] * 1.0 - 2, where="post", label="left loaded", lw=0.8)
    ax[4].step(s.t, s.contact[:, 1] * 1.0 - 3.5, where="post", label="right loaded", lw=0.8)
    ax[4].set_ylabel("sole [cm]")
    ax[5].plot(s.t, s.v_W_com[:, 0], label="CoM v_x (truth)")
    if s.v_est is not None:
        ax[5].plot(s.t_est, s.v_est[:, 0], label="base v_x estimated (/odom)", alpha=0.6)
    if s.command is not None and len(s.command):
        ax[5].step(
            np.r_[s.command[:, 0], s.t[-1]], np.r_[s.command[:, 1], s.command[-1, 1]], where="post", label="command"
        )
    targets = jump_targets(s, jumps)
    if targets is not None:
        ax[5].plot([j.takeoff for j in jumps], targets, "kx", label="each jump's takeoff target")
    ax[5].set_ylabel("v_x [m/s]")
    ax[5].set_xlabel("time [s]")
    for a in ax:
        a.legend(loc="upper left", fontsize=7, ncol=3)
    fig.suptitle(title)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def find_bags(path: Path) -> list[Path]:
    """The bag directories at or under ``path`` (a directory with metadata.yaml)."""
    path = Path(path)
    if (path / "metadata.yaml").exists():
        return [path]
    return sorted(p.parent for p in path.rglob("metadata.yaml"))


def format_table(name: str, summary: dict) -> str:
    lines = [
        f"{name}: {len(summary['jumps'])} jump(s), fallen: {summary['fallen']}, "
        f"standing still at the end: {summary['standing_still_at_end']}"
    ]
    lines.append(
        f"  {'#':>2} {'takeoff':>8} {'flight':>7} {'CoM rise':>9} {'clearance':>9} {'distance':>9} {'tilt':>6} landed"
    )
    for j in summary["jumps"]:
        flight = f"{j['flight_time']:.3f}" if j["flight_time"] is not None else "-"
        lines.append(
            f"  {j['index']:>2} {j['takeoff']:>8.3f} {flight:>7} {j['com_rise']:>9.3f} {j['foot_clearance']:>9.3f} "
            f"{j['distance']:>+9.3f} {j['peak_tilt_deg']:>6.1f} {'yes' if j['landed'] else 'NO'}"
        )
    return "\n".join(lines)


def review(path: Path, out: Path | None = None, kuavo: KuavoModel | None = None, quiet: bool = False) -> dict:
    """Review every bag at or under ``path``; returns {bag: summary}."""
    kuavo = kuavo or load_kuavo()
    bags = find_bags(path)
    if not bags:
        raise FileNotFoundError(f"no rosbag2 directory (metadata.yaml) at or under {path}")
    results = {}
    for bag in bags:
        series = load_series(bag, kuavo)
        jumps = detect_jumps(series)
        summary = summarize(series, jumps)
        target = Path(out) / bag.parent.name if out else bag.parent
        target.mkdir(parents=True, exist_ok=True)
        plot(series, jumps, target / "review.png", f"{bag.parent.name}/{bag.name}")
        (target / "review.json").write_text(json.dumps(summary, indent=2) + "\n")
        results[str(bag)] = summary
        if not quiet:
            print(format_table(str(bag), summary))
            print(f"  wrote {target / 'review.png'} and {target / 'review.json'}")
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="kuavo review", description=__doc__.splitlines()[0])
    parser.add_argument("path", type=Path, help="a bag directory, or a run folder holding bags")
    parser.add_argument("--out", type=Path, default=None, help="write plots here instead of next to each bag")
    args = parser.parse_args(argv)
    try:
        review(args.path, args.out)
    except (FileNotFoundError, ValueError) as exc:
        print(f"kuavo review: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
