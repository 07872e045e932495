"""``./kuavo graph`` and ``./kuavo cmd``: run the node graph and talk to it without ros2cli.

``./kuavo graph`` starts the hold scenario (sim, estimator, a standing controller —
the joint-PD hold law or, with ``--controller wbc``, ik_node + wbc_node — and the
recorder) as separate processes, streams their logs, and writes
``runs/<stamp>-graph/`` (bag, sim summary). ``./kuavo cmd`` publishes one
command into a running graph (same ``ROS_DOMAIN_ID``):

    ./kuavo cmd jump --vx 0.5              # geometry_msgs/Twist on /cmd_jump
    ./kuavo cmd jump --rise 0.2            # in place, 0.2 m CoM apex rise (linear.z)
    ./kuavo cmd disturbance --torque 0 20 0 [--force X Y Z] [--at T]
    ./kuavo cmd reset | pause | resume | step
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from datetime import datetime
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, WrenchStamped
from rclpy.duration import Duration
from std_srvs.srv import SetBool, Trigger

from cdm_planner.library import LibraryError
from kuavo_bringup.ros_scenarios import (
    DisturbanceSpec,
    HoldScenario,
    JumpGraphScenario,
    run_hold_scenario,
    run_jump_graph,
)
from kuavo_description.ros_common import GraphNode, matched_publishers
from kuavo_description.typed_config import parse_assignments


def graph_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="kuavo graph", description="Run the node graph (hold scenario).")
    parser.add_argument("--duration", type=float, default=10.0, help="sim seconds")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--control-rate", type=float, default=500.0, help="[Hz]")
    parser.add_argument(
        "--push",
        type=float,
        nargs=3,
        metavar=("TX", "TY", "TZ"),
        default=None,
        help="torque [N m] on the torso at t=1 s for 0.1 s",
    )
    parser.add_argument(
        "--controller", choices=("hold", "wbc"), default="hold", help="joint-PD hold law or ik_node + wbc_node"
    )
    parser.add_argument(
        "--push-force",
        type=float,
        nargs=3,
        metavar=("FX", "FY", "FZ"),
        default=None,
        help="force [N] on the torso at t=1 s for 0.1 s (with --push: both)",
    )
    parser.add_argument("--push-at", type=float, default=1.0, help="start of the push [s]")
    parser.add_argument(
        "--jumps",
        type=float,
        nargs="+",
        metavar="VX",
        default=None,
        help="run the jumping graph (planner, supervisor, MPC, IK, WBC; lockstep) with these /cmd_jump "
        "velocities [m/s], back to back; --duration, --mode and --controller do not apply",
    )
    parser.add_argument(
        "--apex-rise",
        type=float,
        default=0.0,
        metavar="M",
        help="jumping graph: the in-place jumps' CoM apex rise [m] (/cmd_jump linear.z; 0: the default in_place, "
        "0.10 m; the library spans 0.10-0.26 m)",
    )
    parser.add_argument("--noise", action="store_true", help="sensor noise on (jumping graph)")
    parser.add_argument(
        "--plan-timeout",
        type=float,
        default=180.0,
        metavar="S",
        help="jumping graph: wall seconds to wait for each plan (a chained 2.0 m/s re-solve takes minutes)",
    )
    parser.add_argument(
        "--chain",
        action="store_true",
        help="jumping graph: each later forward jump bounces from the landing before it (continuous jumping)",
    )
    parser.add_argument(
        "--keep",
        action="store_true",
        help="jumping graph: the planner's keep_jumping: one /cmd_jump per change of --jumps velocity, "
        "the planner plans every jump after the first itself (chained), then ~/stop",
    )
    parser.add_argument(
        "--chained-plans",
        choices=("solve", "library"),
        default="solve",
        help="jumping graph: re-solve each chained jump, or take the library's stored chained entry",
    )
    parser.add_argument(
        "--library",
        default=None,
        metavar="DIR",
        help="jumping graph: the planner's trajectory library (e.g. from ./kuavo plan-library --out DIR "
        "--extras chained_25ms); default: the installed one",
    )
    parser.add_argument(
        "--set-sim",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="another SimConfig field for sim_node (e.g. sole_contact_timeconst=0.005), as a scenario's "
        "sim_overrides; repeatable",
    )
    parser.add_argument(
        "--set-estimator",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="an EstimatorConfig field for estimator_node (e.g. velocity_gate=true); repeatable",
    )
    parser.add_argument(
        "--set-ik",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a CmikConfig field for ik_node's cmik.* parameters (e.g. stance_feet=held), as a scenario's "
        "cmik_overrides; repeatable",
    )
    parser.add_argument(
        "--set-mpc",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="an MpcConfig field for mpc_node's mpc.* parameters (e.g. swing_step=0.05), as a scenario's "
        "mpc_overrides; repeatable",
    )
    parser.add_argument("--no-record", action="store_true")
    parser.add_argument("--out", type=Path, default=Path("runs"))
    args = parser.parse_args(argv)
    out = args.out / f"{datetime.now().strftime('%Y%m%d-%H%M%S')}-graph"
    push = None
    if args.push or args.push_force:
        push = DisturbanceSpec(
            args.push_at,
            0.1,
            force_W=tuple(args.push_force or (0.0, 0.0, 0.0)),
            torque_W=tuple(args.push or (0.0, 0.0, 0.0)),
        )
    try:  # a bad override is the command line's error (ConfigError is a ValueError)
        overrides = {
            "sim_overrides": parse_assignments(args.set_sim),
            "estimator_overrides": parse_assignments(args.set_estimator),
        }
        if args.jumps is not None:
            overrides["cmik_overrides"] = parse_assignments(args.set_ik)
            overrides["mpc_overrides"] = parse_assignments(args.set_mpc)
            scenario = JumpGraphScenario(
                velocities=tuple(args.jumps),
                apex_rise=args.apex_rise,
                chain=args.chain,
                keep=args.keep,
                chained_plans=args.chained_plans,
                library=args.library,
                seed=args.seed,
                noise=args.noise,
                control_rate_hz=args.control_rate,
                disturbance=push,
                **overrides,
            )
        else:
            for flag, given in (("--set-ik", args.set_ik), ("--set-mpc", args.set_mpc), ("--library", args.library)):
                if given:
                    raise ValueError(f"{flag} needs a jumping graph (--jumps): the hold graph has no plan")
            scenario = HoldScenario(
                duration=args.duration,
                mode=args.mode,
                seed=args.seed,
                control_rate_hz=args.control_rate,
                disturbance=push,
                record=not args.no_record,
                controller=args.controller,
                **overrides,
            )
    except (ValueError, LibraryError) as e:
        parser.error(str(e))
    if isinstance(scenario, JumpGraphScenario):
        result = run_jump_graph(scenario, out, log=sys.stdout, quiet=False, plan_timeout=args.plan_timeout)
    else:
        result = run_hold_scenario(scenario, out, log=sys.stdout, quiet=False)
    return _report(result, out)


def _report(result, out: Path) -> int:
    s = result.sim_summary
    print(
        f"[graph] {s.get('ticks', 0)} ticks, sim {s.get('sim_time', 0):.2f} s in {result.wall_time:.1f} s wall, "
        f"RTF {s.get('rtf', 0):.2f}, timeouts {s.get('timeouts')}, late {s.get('late')}, "
        f"fallen: {s.get('fall_reason') or 'no'}"
    )
    print(f"[graph] exit codes {result.exit_codes}; results in {out}")
    return 0 if all(rc == 0 for rc in result.exit_codes.values()) and not s.get("fallen", True) else 1


def cmd_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="kuavo cmd", description="Send one command to a running graph.")
    sub = parser.add_subparsers(dest="what", required=True)
    jump = sub.add_parser("jump", help="jump velocity on /cmd_jump (geometry_msgs/Twist)")
    jump.add_argument("--vx", type=float, default=0.0, help="forward takeoff velocity [m/s]")
    jump.add_argument("--vy", type=float, default=0.0, help="lateral takeoff velocity [m/s]")
    jump.add_argument(
        "--rise", type=float, default=0.0, help="in place (--vx 0): CoM apex rise [m] (linear.z; 0: the default)"
    )
    dist = sub.add_parser("disturbance", help="torso wrench on /disturbance (world frame)")
    dist.add_argument("--force", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("FX", "FY", "FZ"))
    dist.add_argument("--torque", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("TX", "TY", "TZ"))
    dist.add_argument("--at", type=float, default=0.0, help="sim time to start [s] (0: now)")
    for name in ("reset", "pause", "resume", "step"):
        sub.add_parser(name, help=f"{name} the simulation (sim_node services)")
    sub.add_parser("stop", help="end keep_jumping: the planner plans no further jump (planner_node ~/stop)")
    parser.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    args = parser.parse_args(argv)

    values = [
        *getattr(args, "force", ()),
        *getattr(args, "torque", ()),
        getattr(args, "vx", 0.0),
        getattr(args, "vy", 0.0),
        getattr(args, "rise", 0.0),
        getattr(args, "at", 0.0),
    ]
    if not all(math.isfinite(v) for v in values):
        parser.error("values must be finite")
    rclpy.init(domain_id=args.domain_id)
    node = GraphNode("kuavo_cmd")
    try:
        if args.what == "jump":
            msg = Twist()
            msg.linear.x, msg.linear.y, msg.linear.z = args.vx, args.vy, args.rise
            return _publish_once(node, Twist, "/cmd_jump", msg)
        if args.what == "disturbance":
            from kuavo_sim_bridge.codec import to_time

            msg = WrenchStamped()
            msg.header.frame_id = "world"
            msg.header.stamp = to_time(args.at)
            msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = args.force
            msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = args.torque
            return _publish_once(node, WrenchStamped, "/disturbance", msg)
        if args.what in ("pause", "resume"):
            return _call(node, SetBool, "/sim_node/pause", SetBool.Request(data=args.what == "pause"))
        if args.what == "stop":
            return _call(node, Trigger, "/planner_node/stop", Trigger.Request())
        return _call(node, Trigger, f"/sim_node/{args.what}", Trigger.Request())
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _publish_once(node, msg_type, topic: str, msg, wait: float = 5.0) -> int:
    """Publish ``msg`` once on ``topic`` and return when the receivers have it (0) or not (1).

    Matched on our side need not mean matched on the subscriber's: a reader that has not yet
    matched our writer can drop the message while our writer still sees it acknowledged (a CI
    run saw that: exit 0, and sim_node never had the disturbance). So before publishing, wait
    until every receiver that reports its matches on /diagnostics (``publishers:<topic>``, as
    this project's nodes do) counts one publisher more than it did before our writer existed;
    receivers that do not report are covered by our side's match and the acknowledgement only.
    """
    before = _reported_publishers(node, topic, wait)
    pub = node.create_publisher(msg_type, topic, 10)
    deadline = time.monotonic() + wait
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if pub.get_subscription_count() == 0:
        print(
            f"no subscriber on {topic} after {wait:.0f} s (is the graph running, same ROS_DOMAIN_ID?)", file=sys.stderr
        )
        return 1
    if before:
        now = _reported_publishers(
            node, topic, wait, until=lambda seen: all(seen.get(n, 0) > c for n, c in before.items())
        )
        late = sorted(n for n, c in before.items() if now.get(n, 0) <= c)
        if late:
            print(f"{topic}: {', '.join(late)} did not match this publisher within {wait:.0f} s", file=sys.stderr)
            return 1
    pub.publish(msg)
    # A reliable writer keeps the message until every matched reader acknowledged it.
    if not pub.wait_for_all_acked(Duration(seconds=wait)):
        print(f"{topic}: the subscriber did not acknowledge the message within {wait:.0f} s", file=sys.stderr)
        return 1
    print(f"published on {topic}")
    return 0


def _reported_publishers(node, topic: str, wait: float, until=None) -> dict[str, int]:
    """{node name: its latest ``publishers:<topic>``} from /diagnostics, listening until
    ``until(seen)`` holds or, without ``until``, for 1.5 s after the first diagnostics of any
    node (the nodes publish them at 10 Hz, paused or not); at most ``wait`` seconds."""
    seen: dict[str, int] = {}
    heard: list[float] = []  # when the first diagnostics came

    def on_diagnostics(array: DiagnosticArray) -> None:
        heard[:] = heard or [time.monotonic()]
        for status in array.status:
            count = matched_publishers(status).get(topic)
            if count is not None:
                seen[status.name] = count

    sub = node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 50)
    try:
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if until is not None and until(seen):
                break
            if until is None and heard and time.monotonic() - heard[0] > 1.5:
                break
    finally:
        node.destroy_subscription(sub)
    return seen


def _call(node, srv_type, name: str, request, wait: float = 5.0) -> int:
    client = node.create_client(srv_type, name)
    if not client.wait_for_service(timeout_sec=wait):
        print(f"service {name} not available (is the graph running?)", file=sys.stderr)
        return 1
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=wait)
    result = future.result()
    print(json.dumps({"service": name, "success": result.success, "message": result.message}))
    return 0 if result.success else 1
