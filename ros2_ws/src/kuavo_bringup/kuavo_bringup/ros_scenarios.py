"""Scenarios run as the real node graph (separate processes, DDS), recorded to a bag.

The ``hold`` scenario: sim + estimator + a standing controller + recorder, where the
controller is the joint-PD hold law (``controller="hold"``) or the paper's IK and WBC nodes
(``controller="wbc"``: ik_node + wbc_node, no MPC: the IK holds the standing posture).
The sim starts paused; the runner unpauses it once every subscription is matched, so the
bag holds every message the sim published, and stops the graph when the sim has run its
``duration``.

The ``jump`` scenario (:func:`run_jump_graph`): the whole jumping loop as processes, sim +
estimator + planner + supervisor + MPC + IK + WBC + recorder, in lockstep. The runner steps
the sim one tick (so the planner knows where the robot stands), commands the jump on
/cmd_jump, waits until the plan has reached the supervisor and the MPC, then starts the
clock: the plan's start time and placement do not depend on how long the planner took.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from geometry_msgs.msg import WrenchStamped
from std_srvs.srv import SetBool, Trigger

from kuavo_bringup.ros_graph import Graph, GraphError, NodeSpec, TopicExpectation
from kuavo_bringup.stand_loop import sim_config
from kuavo_description.ros_common import matched_publishers
from kuavo_description.typed_config import ConfigError, dotted, flatten, from_dict
from kuavo_sim_bridge.estimator import EstimatorConfig

SIM_TOPICS = (
    "/clock",
    "/joint_states",
    "/imu",
    "/ground_truth/odom",
    "/foot_contact/l_sole",
    "/foot_contact/r_sole",
    "/diagnostics",
)


@dataclass(frozen=True)
class DisturbanceSpec:
    """A torso wrench sent on /disturbance before the clock starts (world frame)."""

    start_time: float  # [s]
    duration: float  # [s]
    force_W: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_W: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class HoldScenario:
    duration: float = 10.0  # [s] sim time
    mode: str = "lockstep"
    seed: int = 0
    control_rate_hz: float = 500.0
    physics_rate_hz: float = 1000.0
    noise: bool = True
    disturbance: DisturbanceSpec | None = None
    record: bool = True
    estimator: bool = True
    controller: str = "hold"  # "hold" (joint PD) or "wbc" (ik_node + wbc_node; needs the estimator)
    sim_overrides: dict = field(default_factory=dict)  # other SimConfig fields, as a jump scenario's
    estimator_overrides: dict = field(default_factory=dict)  # EstimatorConfig fields

    def __post_init__(self) -> None:
        override_params(self)


def override_params(s) -> tuple[dict, dict]:
    """The sim node's and the estimator node's parameters for ``s.sim_overrides`` and
    ``s.estimator_overrides`` (dotted names, each value of its field's type: ROS will not
    declare a double parameter from an integer).

    Raises:
        ConfigError: an override the in-process loops would reject. A node ignores a
            parameter it does not declare, so a typo would pass unnoticed there, and one of the
            runner's own settings would be overridden.
    """
    sim = flatten(sim_config(s.control_rate_hz, s.physics_rate_hz, s.seed, s.noise, s.sim_overrides))
    estimator = flatten(from_dict(EstimatorConfig, s.estimator_overrides, "estimator_overrides: "))
    return (
        {k: sim[k] for k in dotted(s.sim_overrides)},
        {k: estimator[k] for k in dotted(s.estimator_overrides)},
    )


def ik_override_params(cmik_overrides: dict) -> dict:
    """ik_node's ``cmik.*`` parameters for ``cmik_overrides`` (CmikConfig fields).

    Raises:
        ConfigError: an unknown field or a value CmikConfig rejects.
    """
    from momentum_ik.config import CmikConfig

    cmik = flatten(from_dict(CmikConfig, cmik_overrides, "cmik_overrides: "))
    return {f"cmik.{k}": cmik[k] for k in dotted(cmik_overrides)}


def mpc_override_params(mpc_overrides: dict) -> dict:
    """mpc_node's ``mpc.*`` parameters for ``mpc_overrides`` (MpcConfig fields but the inertia
    model, mpc_node's ``inertia_model``), as the in-process loop takes them
    (:func:`kuavo_bringup.jump_loop.mpc_config`).

    Raises:
        ConfigError: an unknown field, the inertia model, or a value MpcConfig rejects.
    """
    from cdm_mpc.problem import MpcConfig
    from kuavo_bringup.jump_loop import mpc_overrides_config

    mpc = flatten(mpc_overrides_config(mpc_overrides))
    if mpc["dt"] != MpcConfig().dt:
        raise ConfigError(f"mpc_overrides: dt is mpc_node's period in the graph ({MpcConfig().dt} s), got {mpc['dt']}")
    return {f"mpc.{k}": mpc[k] for k in dotted(mpc_overrides)}


@dataclass(frozen=True)
class ScenarioResult:
    out_dir: Path
    bag: Path | None
    sim_summary: dict
    exit_codes: dict[str, int]
    wall_time: float
    output: dict[str, list[str]]


def hold_graph_nodes(s: HoldScenario, out: Path) -> list[NodeSpec]:
    sim_params, estimator_params = override_params(s)
    sim = NodeSpec(
        "sim_node",
        "kuavo_sim_bridge",
        "sim_node",
        overrides={
            "mode": s.mode,
            "seed": s.seed,
            "control_rate_hz": s.control_rate_hz,
            "physics_rate_hz": s.physics_rate_hz,
            "noise.enabled": s.noise,
            "start_paused": True,
            "duration": s.duration,
            "summary_path": str(out / "sim_summary.json"),
            "disturbance_duration": (s.disturbance.duration if s.disturbance else 0.1),
            **sim_params,
        },
    )
    if s.controller == "hold":
        nodes = [sim, NodeSpec("hold_controller_node", "kuavo_sim_bridge", "hold_controller_node")]
    elif s.controller == "wbc":
        if not s.estimator:
            raise ValueError("the wbc controller needs the estimator (/odom)")
        lockstep = s.mode == "lockstep"
        nodes = [
            sim,
            NodeSpec("ik_node", "momentum_ik", "ik_node", overrides={"control_period": 1.0 / s.control_rate_hz}),
            NodeSpec("wbc_node", "momentum_ik", "wbc_node", overrides={"lockstep": lockstep}),
        ]
    else:
        raise ValueError(f"controller must be 'hold' or 'wbc', got {s.controller!r}")
    if s.estimator:
        nodes.append(NodeSpec("estimator_node", "kuavo_sim_bridge", "estimator_node", overrides=estimator_params))
    if s.record:
        nodes.append(
            NodeSpec("recorder_node", "kuavo_sim_bridge", "recorder_node", overrides={"output": str(out / "bag")})
        )
    return nodes


MATCH_SETTLE = 0.5  # [s] between "graph up" and unpausing the sim


def expectations(s: HoldScenario) -> list[TopicExpectation]:
    rec = 1 if s.record else 0
    est = 1 if s.estimator else 0
    controllers = 2 if s.controller == "wbc" else 1  # subscribers of /joint_states
    out = [
        TopicExpectation("/joint_states", 1, controllers + est + rec),
        TopicExpectation("/joint_commands", 1, 1 + rec),
        TopicExpectation("/disturbance", 0, 1),
    ]
    if s.controller == "wbc":
        out.append(TopicExpectation("/ik/reference", 1, 1 + rec))
    if s.estimator:
        odom_readers = rec + (2 if s.controller == "wbc" else 0)
        out += [TopicExpectation("/imu", 1, est + rec), TopicExpectation("/odom", 1, odom_readers)]
        out += [TopicExpectation(f"/foot_contact/{side}", 1, est + rec) for side in ("l_sole", "r_sole")]
    if s.record:
        out += [
            TopicExpectation(t, 1, 1) for t in ("/clock", "/ground_truth/odom", "/diagnostics", "/robot_description")
        ]
    return out


def run_hold_scenario(
    s: HoldScenario,
    out: Path,
    log: TextIO | None = None,
    quiet: bool = True,
    inject: Callable[[Graph], None] | None = None,
) -> ScenarioResult:
    """Run the graph; ``inject(graph)`` runs after the graph is up and before the clock starts."""
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    graph = Graph(hold_graph_nodes(s, out), log=log, quiet=quiet)
    graph.start()
    try:
        graph.wait_until_up(expectations(s), timeout=60.0)
        # The observer sees a subscription in the graph before every publisher has matched it;
        # a reliable writer drops what it sends before the match (seen: 2 of 5000 /clock messages,
        # and under CI load the first 34 /ik/reference messages, missing from the bag). Wait until
        # every node's subscriptions have matched their publishers, then give the writers' side
        # of the match time before the clock starts.
        reporting = ["sim_node"] + (["estimator_node"] if s.estimator else [])
        reporting += ["ik_node", "wbc_node"] if s.controller == "wbc" else []  # the hold law has no diagnostics
        wait_for_matched(graph, expectations(s), tuple(reporting) + ((RECORDER,) if s.record else ()))
        graph.spin(MATCH_SETTLE)
        if s.disturbance is not None:
            _send_disturbance(graph, s.disturbance)
        if inject is not None:
            inject(graph)
        result = graph.call(SetBool, "/sim_node/pause", SetBool.Request(data=False))
        if not result.success:
            raise GraphError(f"could not start the sim: {result.message}")
        graph.wait_for_exit("sim_node", timeout=max(120.0, 20.0 * s.duration))
    finally:
        # Stop the producers first; the estimator and the recorder drain their queues, then stop.
        codes = graph.stop(last=("estimator_node", "recorder_node"), drain=wait_for_recorder_idle if s.record else None)
        write_logs(out, graph.output)
    summary_path = out / "sim_summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    return ScenarioResult(
        out, out / "bag" if s.record else None, summary, codes, time.perf_counter() - started, graph.output
    )


def write_logs(out: Path, output: dict[str, list[str]]) -> None:
    """Each node's console output (its log: rejections, timeouts, fallbacks) as ``out/logs/<node>.log``."""
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    for name, lines in output.items():
        (logs / f"{name}.log").write_text("".join(line + "\n" for line in lines))


RECORDER = "recorder_node"


def _watch_diagnostics(
    graph: Graph,
    on_status: Callable,
    done: Callable[[], bool],
    timeout: float,
    failure: Callable[[], str],
    check_alive: bool = True,
) -> None:
    """Feed each /diagnostics status to ``on_status`` until ``done()``.

    Raises:
        GraphError: ``failure()``'s message, when ``done()`` is still false after ``timeout`` s.
    """
    from diagnostic_msgs.msg import DiagnosticArray

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            on_status(status)

    sub = graph.subscribe(DiagnosticArray, "/diagnostics", on_diag)
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if check_alive:
                graph.check_alive()
            graph.spin(0.1)
            if done():
                return
        raise GraphError(failure())
    finally:
        graph.observer.destroy_subscription(sub)


def wait_for_matched(
    graph: Graph, expected: list[TopicExpectation], nodes: tuple[str, ...], timeout: float = 60.0
) -> None:
    """Wait until each of ``nodes`` reports on /diagnostics (``publishers:<topic>``, see
    :func:`~kuavo_description.ros_common.diagnostic`) that every subscription it has matched
    the publishers ``expected`` lists for its topic.

    The observer sees a subscription in the graph before every publisher has matched it, and a
    reliable writer drops what it sends before the match: seen, 2 of 5000 /clock messages at
    the recorder and, under load, tick 0's input at the ik_node, whose missing reference then
    stalled the lockstep sim for its 30 s command timeout and gave that tick the fallback torque.
    """
    wanted = {e.topic: e.publishers for e in expected if e.publishers > 0}
    matched: dict[str, dict[str, int]] = {}

    def on_status(status) -> None:
        if status.name in nodes:
            matched[status.name] = matched_publishers(status)

    def short() -> dict[str, str]:
        missing = {n: "no diagnostics" for n in nodes if n not in matched}
        for node, topics in matched.items():
            # the recorder subscribes to what it discovers: it must have every expected topic
            required = wanted if node == RECORDER else {t: n for t, n in wanted.items() if t in topics}
            for topic, count in required.items():
                if topics.get(topic, 0) < count:
                    missing[f"{node} {topic}"] = f"{topics.get(topic, 0)}/{count}"
        return missing

    _watch_diagnostics(
        graph,
        on_status,
        lambda: not short(),
        timeout,
        lambda: f"subscriptions have not matched their publishers after {timeout:.0f} s: {short()}",
    )


def wait_for_recorder_idle(graph: Graph, idle: float = 0.6, timeout: float = 30.0) -> None:
    """Wait until the recorder's data count (its /diagnostics, without /diagnostics) stops growing for ``idle`` s."""
    totals: list[tuple[float, int]] = []

    def on_status(status) -> None:
        if status.name == RECORDER:
            total = sum(int(kv.value) for kv in status.values if kv.key.startswith("/") and kv.key != "/diagnostics")
            if not totals or totals[-1][1] != total:
                totals.append((time.monotonic(), total))

    _watch_diagnostics(
        graph,
        on_status,
        lambda: bool(totals) and time.monotonic() - totals[-1][0] > idle,
        timeout,
        lambda: f"recorder still busy after {timeout:.0f} s",
        check_alive=False,
    )


def wait_for_recorded(graph: Graph, topic: str, count: int, timeout: float = 60.0) -> int:
    """Wait until the recorder reports (its /diagnostics) at least ``count`` messages of ``topic``; return its count.

    A condition on the bag's content instead of a wall-clock wait: how many messages a second
    of wall time brings depends on the machine's load.
    """
    seen = 0

    def on_status(status) -> None:
        nonlocal seen
        if status.name == RECORDER:
            seen = max([seen, *(int(kv.value) for kv in status.values if kv.key == topic)])

    _watch_diagnostics(
        graph,
        on_status,
        lambda: seen >= count,
        timeout,
        lambda: f"the recorder has {seen} of {count} {topic} messages after {timeout:.0f} s",
    )
    return seen


def _send_disturbance(graph: Graph, d: DisturbanceSpec) -> None:
    from kuavo_sim_bridge.codec import to_time

    msg = WrenchStamped()
    msg.header.frame_id = "world"
    msg.header.stamp = to_time(d.start_time)
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = d.force_W
    msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = d.torque_W
    pub = graph.publisher(WrenchStamped, "/disturbance")
    # Our side's match is not the sim's: its reader drops what arrives before it has matched us
    # (seen with ./kuavo cmd under CI load: acknowledged, never applied).
    wait_for_matched(graph, [TopicExpectation("/disturbance")], ("sim_node",), timeout=30.0)
    pub.publish(msg)
    deadline = time.monotonic() + 10.0
    while not any("disturbance at" in line for line in graph.output["sim_node"]):
        if time.monotonic() > deadline:
            raise GraphError("the sim did not acknowledge the disturbance")
        graph.spin(0.05)


@dataclass(frozen=True)
class JumpGraphScenario:
    """The jumping node graph (lockstep).

    Attributes:
        velocities: the /cmd_jump forward velocities [m/s] (0: in place), one jump each; the
            planner queues each behind the one executing, so they follow back to back.
        apex_rise: the in-place commands' CoM apex rise [m] (/cmd_jump linear.z; 0: the
            planner's default in-place jump, ``in_place``, 0.10 m).
        chain: the planner's ``chain_jumps``: each later forward command bounces from the
            landing before it into its launch (continuous jumping) instead of starting from
            standing after it (:attr:`duration` counts each chained jump from the touchdown
            it follows).
        keep: the planner's ``keep_jumping``: one command keeps the robot jumping; the runner
            sends /cmd_jump only where ``velocities`` changes, each command in force from the
            jump it is listed for, and ``~/stop`` after the last jump's plan (in-place jumps
            are queued from standing, forward ones chained as with ``chain``).
        chained_plans: the planner's ``chained_plans`` ("solve": re-solve each chained jump;
            "library": the stored chained entries, no solve).
        library: the planner's ``library_dir``, a trajectory library directory (e.g. one
            ``./kuavo plan-library --out DIR --extras chained_25ms`` wrote; None: the installed
            one). Checked when the scenario is made, so a bad one fails before any process starts.
        start: the first jump's plan start (sim time) [s] (the planner's ``start_delay`` after tick 0).
        rest: standing time after the last plan before the sim stops [s].
        horizon: the plan's duration [s] (the library's jumps: 2.0 s).
        inertia_model: "cdm" or "srbm".
        seed, noise: sensor noise.
        control_rate_hz, physics_rate_hz: loop rates [Hz].
        disturbance: a torso wrench sent on /disturbance before the clock starts.
        sim_overrides: other fields of the sim node's SimConfig (e.g. ``sole_contact_timeconst``),
            as :attr:`kuavo_bringup.jump_loop.JumpScenario.sim_overrides` in-process.
        estimator_overrides: fields of the estimator node's EstimatorConfig (e.g. ``velocity_gate``).
        cmik_overrides: fields of ik_node's CmikConfig (its ``cmik.*`` parameters, e.g.
            ``stance_feet``), as :attr:`kuavo_bringup.jump_loop.JumpScenario.cmik_overrides`.
        mpc_overrides: fields of mpc_node's MpcConfig (its ``mpc.*`` parameters, e.g.
            ``swing_step``), as :attr:`kuavo_bringup.jump_loop.JumpScenario.mpc_overrides`.

    Raises:
        ConfigError: an override the in-process loop would reject (unknown field, wrong type,
            or one of the fields above).
    """

    velocities: tuple[float, ...] = (0.0,)
    apex_rise: float = 0.0
    chain: bool = False
    keep: bool = False
    chained_plans: str = "solve"
    library: str | None = None
    start: float = 0.5
    rest: float = 0.8
    horizon: float = 2.0
    inertia_model: str = "cdm"
    seed: int = 0
    noise: bool = False
    control_rate_hz: float = 500.0
    physics_rate_hz: float = 1000.0
    disturbance: DisturbanceSpec | None = None
    sim_overrides: dict = field(default_factory=dict)
    estimator_overrides: dict = field(default_factory=dict)
    cmik_overrides: dict = field(default_factory=dict)
    mpc_overrides: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        override_params(self)
        ik_override_params(self.cmik_overrides)
        mpc_override_params(self.mpc_overrides)
        self.library_specs()  # raises LibraryError for a directory that is not a usable library

    def library_specs(self) -> tuple:
        """The jump specs of the planner's library (:attr:`library`, else the installed one's
        :data:`cdm_planner.jumps.LIBRARY`)."""
        from cdm_planner.jumps import LIBRARY
        from cdm_planner.library import TrajectoryLibrary

        if self.library is None:
            return LIBRARY
        return tuple(e.spec for e in TrajectoryLibrary.load(Path(self.library)).entries)

    @property
    def duration(self) -> float:
        """Sim time of the run [s]: ``start``, the jumps back to back, ``rest``.

        A jump from standing starts when the plan before it ends (``horizon``); a chained one
        (``chain`` or ``keep``: every forward jump after the first) starts at the planned
        touchdown of the jump before it, its launch + flight after that jump's start, from the
        schedule the planner takes for it (among :meth:`library_specs`:
        :func:`cdm_planner.online.command_spec` from standing, the chained entry nearest in
        velocity after a landing). The supervisor
        starts it at the measured touchdown instead, tens of ms either way; ``rest`` covers that.
        """
        v = self.velocities
        chained = [(self.chain or self.keep) and i > 0 and v[i] > 0.0 for i in range(len(v))]
        specs = self.library_specs()
        t = self.start
        for i in range(len(v) - 1):
            t += _touchdown_offset(specs, v[i], chained[i], self.rise_for(v[i])) if chained[i + 1] else self.horizon
        return t + self.horizon + self.rest

    def rise_for(self, velocity: float) -> float:
        """The apex rise of the command for a jump at ``velocity``: ``apex_rise`` in place, else 0."""
        return float(self.apex_rise) if velocity == 0.0 else 0.0


def _touchdown_offset(specs: tuple, velocity: float, chained: bool, apex_rise: float) -> float:
    """Launch + flight [s] of the library schedule a jump at ``velocity`` [m/s] takes, among
    ``specs``: a chained jump's if ``chained``, else the jump from standing the planner makes
    of the command (``apex_rise``: its linear.z)."""
    from cdm_planner.online import command_spec

    if chained:
        spec = min(
            (spec for spec in specs if spec.start_from is not None),
            key=lambda spec: abs(spec.takeoff_velocity_x - velocity),
        )
    else:
        spec = command_spec(specs, velocity, apex_rise=apex_rise)
    return spec.launch_duration + spec.flight_duration


def jump_graph_nodes(s: JumpGraphScenario, out: Path) -> list[NodeSpec]:
    control_period = 1.0 / s.control_rate_hz
    sim_params, estimator_params = override_params(s)
    return [
        NodeSpec(
            "sim_node",
            "kuavo_sim_bridge",
            "sim_node",
            overrides={
                "mode": "lockstep",
                "seed": s.seed,
                "control_rate_hz": s.control_rate_hz,
                "physics_rate_hz": s.physics_rate_hz,
                "noise.enabled": s.noise,
                "start_paused": True,
                "duration": s.duration,
                "summary_path": str(out / "sim_summary.json"),
                # lockstep: wait for the controllers however loaded the 2 cores are (8 processes)
                "command_timeout": 30.0,
                "disturbance_duration": s.disturbance.duration if s.disturbance else 0.1,
                **sim_params,
            },
        ),
        NodeSpec("estimator_node", "kuavo_sim_bridge", "estimator_node", overrides=estimator_params),
        NodeSpec(
            "planner_node",
            "cdm_planner",
            "planner_node",
            overrides={
                "start_delay": s.start,
                "warm_up": False,
                "chain_jumps": s.chain,
                "keep_jumping": s.keep,
                "chained_plans": s.chained_plans,
                **({"library_dir": str(Path(s.library).resolve())} if s.library else {}),
            },
        ),
        NodeSpec("supervisor_node", "cdm_planner", "supervisor_node"),
        NodeSpec(
            "mpc_node",
            "cdm_mpc",
            "mpc_node",
            overrides={"supervised": True, "inertia_model": s.inertia_model, **mpc_override_params(s.mpc_overrides)},
        ),
        NodeSpec(
            "ik_node",
            "momentum_ik",
            "ik_node",
            overrides={
                "supervised": True,
                "plan_delay": 0.0,
                "control_period": control_period,
                "plan_wait": 30.0,
                **ik_override_params(s.cmik_overrides),
            },
        ),
        NodeSpec("wbc_node", "momentum_ik", "wbc_node", overrides={"lockstep": True, "reference_wait": 30.0}),
        NodeSpec("recorder_node", "kuavo_sim_bridge", "recorder_node", overrides={"output": str(out / "bag")}),
    ]


def jump_graph_expectations() -> list[TopicExpectation]:
    return [
        TopicExpectation("/joint_states", 1, 5),  # estimator, mpc, ik, wbc, recorder
        TopicExpectation("/imu", 1, 2),
        TopicExpectation("/foot_contact/l_sole", 1, 3),  # estimator, supervisor, recorder
        TopicExpectation("/foot_contact/r_sole", 1, 3),
        TopicExpectation("/odom", 1, 5),  # planner, mpc, ik, wbc, recorder
        TopicExpectation("/supervisor/phase", 1, 3),  # mpc, ik, recorder
        TopicExpectation("/supervisor/transition", 1, 1),  # recorder (and the planner with keep)
        TopicExpectation("/planner/reference", 1, 3),  # supervisor, mpc, recorder
        TopicExpectation("/mpc/plan", 1, 2),
        TopicExpectation("/ik/reference", 1, 2),
        TopicExpectation("/joint_commands", 1, 2),
        TopicExpectation("/cmd_jump", 0, 1),
        TopicExpectation("/disturbance", 0, 1),
        *(TopicExpectation(t, 1, 1) for t in ("/clock", "/ground_truth/odom", "/diagnostics", "/robot_description")),
    ]


def run_jump_graph(
    s: JumpGraphScenario, out: Path, log: TextIO | None = None, quiet: bool = True, plan_timeout: float = 180.0
) -> ScenarioResult:
    """Run the commanded jumps through the node graph; the bag is ``out/bag``.

    Each later command is sent while the previous jump executes, with the sim paused until
    its plan has reached the supervisor and the MPC (lockstep: the pause changes no trace),
    so every plan's start and placement are the planner's queue rule, not its solve time.
    With ``keep`` the planner plans each next jump itself when the last one starts; the
    runner pauses the sim there, until that plan has arrived, and changes the command in
    force while the sim is paused and the planner waits, so each jump's command is the
    one listed for it.
    """
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Float64MultiArray

    from kuavo_description.ros_common import LATCHED_QOS

    if not s.velocities:
        raise ValueError("a jump graph scenario needs at least one velocity")
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    graph = Graph(jump_graph_nodes(s, out), log=log, quiet=quiet)
    graph.start()
    try:
        expected = jump_graph_expectations()
        graph.wait_until_up(expected, timeout=90.0)
        wait_for_matched(graph, expected, tuple(graph.processes))  # every node of this graph reports
        graph.spin(MATCH_SETTLE)
        seen = {"odom": 0, "reference": 0}
        graph.subscribe(Odometry, "/odom", lambda _m: seen.__setitem__("odom", seen["odom"] + 1))
        graph.subscribe(
            Float64MultiArray,
            "/planner/reference",
            lambda _m: seen.__setitem__("reference", seen["reference"] + 1),
            LATCHED_QOS,
        )
        if s.disturbance is not None:
            _send_disturbance(graph, s.disturbance)
        result = graph.call(Trigger, "/sim_node/step", Trigger.Request())  # tick 0: the planner learns the pose
        if not result.success:
            raise GraphError(f"could not step the sim: {result.message}")
        _wait(graph, lambda: seen["odom"] >= 1, 30.0, "no /odom after the first tick")
        publisher = graph.publisher(Twist, "/cmd_jump")
        wait_for_matched(graph, [TopicExpectation("/cmd_jump")], ("planner_node",), timeout=30.0)  # its side too
        jumps = _keep_jumping if s.keep else _command_each_jump
        jumps(graph, s, publisher, seen, plan_timeout)
        graph.wait_for_exit("sim_node", timeout=max(300.0, 60.0 * s.duration))
    finally:
        codes = graph.stop(last=("estimator_node", "recorder_node"), drain=wait_for_recorder_idle)
        write_logs(out, graph.output)
    summary_path = out / "sim_summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    return ScenarioResult(out, out / "bag", summary, codes, time.perf_counter() - started, graph.output)


def _wait_for_plan(graph: Graph, k: int, seen: dict, plan_timeout: float) -> None:
    """Until plan k is published and has reached the supervisor and the MPC."""
    _wait(graph, lambda: seen["reference"] >= k, plan_timeout, f"the planner published no plan {k}", "planner_node")
    for node, text in (("supervisor_node", f"jump {k} ("), ("mpc_node", f"received jump {k} ")):
        got = lambda n=node, x=text: any(x in line for line in graph.output[n])  # noqa: E731
        _wait(graph, got, 30.0, f"{node}: no plan {k}", node)


def _wait_for_launch(graph: Graph, s: JumpGraphScenario, k: int) -> None:
    """Until the supervisor has started jump k."""
    launched = f"→ launch (jump {k})"
    _wait(
        graph,
        lambda: any(launched in line for line in graph.output["supervisor_node"]),
        max(300.0, 60.0 * s.duration),
        f"jump {k} did not start",
    )


def _command_each_jump(graph: Graph, s: JumpGraphScenario, publisher, seen: dict, plan_timeout: float) -> None:
    """One command per jump, each later one while the jump before it executes (sim paused)."""
    for k, velocity in enumerate(s.velocities, start=1):
        if k > 1:  # while jump k−1 executes: pause, command, wait for the plan
            _wait_for_launch(graph, s, k - 1)
            _set_paused(graph, True)
        publisher.publish(_command(s, velocity))
        _wait_for_plan(graph, k, seen, plan_timeout)
        _set_paused(graph, False)


def _keep_jumping(graph: Graph, s: JumpGraphScenario, publisher, seen: dict, plan_timeout: float) -> None:
    """``keep``: one command per change of velocity; the planner plans each next jump when the
    supervisor starts the last one, and the sim waits for it there."""

    def command(velocity: float, accepted: str) -> None:
        """Publish, and wait for the planner's log line that it took the command (it names
        v_x first, then the end ``accepted``)."""
        log = graph.output["planner_node"]
        seen_lines = len(log)
        publisher.publish(_command(s, velocity))
        said = f"v_x={velocity} m/s"
        got = lambda: any(said in line and accepted in line for line in log[seen_lines:])  # noqa: E731
        _wait(graph, got, 30.0, f"the planner did not take v_x={velocity}", "planner_node")

    velocities = [float(v) for v in s.velocities]
    command(velocities[0], "accepted")
    _wait_for_plan(graph, 1, seen, plan_timeout)
    for k in range(2, len(velocities) + 1):
        if velocities[k - 1] != velocities[k - 2]:  # the planner waits for jump k−1 to start
            command(velocities[k - 1], "in force from the next jump planned")
        _set_paused(graph, False)
        _wait_for_launch(graph, s, k - 1)
        _set_paused(graph, True)
        _wait_for_plan(graph, k, seen, plan_timeout)
    result = graph.call(Trigger, "/planner_node/stop", Trigger.Request())
    if not result.success:
        raise GraphError(f"could not stop the planner: {result.message}")
    _set_paused(graph, False)


def _command(s: JumpGraphScenario, velocity: float):
    """The /cmd_jump message of one jump: v_x, and the scenario's apex rise if in place."""
    from geometry_msgs.msg import Twist

    msg = Twist()
    msg.linear.x = float(velocity)
    msg.linear.z = s.rise_for(velocity)
    return msg


def _set_paused(graph: Graph, paused: bool) -> None:
    result = graph.call(SetBool, "/sim_node/pause", SetBool.Request(data=paused))
    if not result.success:
        raise GraphError(f"could not {'pause' if paused else 'start'} the sim: {result.message}")


def _wait(graph: Graph, condition: Callable[[], bool], timeout: float, what: str, node: str | None = None) -> None:
    """Spin until ``condition()``; on timeout the error carries ``node``'s last output lines."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            tail = "" if node is None else f"\n--- {node} ---\n" + "\n".join(graph.output[node][-15:])
            raise GraphError(f"{what} within {timeout:.0f} s{tail}")
        graph.check_alive()
        graph.spin(0.05)
