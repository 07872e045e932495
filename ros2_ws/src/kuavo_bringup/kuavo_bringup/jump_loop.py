"""In-process jumping loop: library plan → CDM-MPC → CMIK + landing → WBC → MuJoCo (ROS-free).

The same core objects the nodes wrap, composed with :class:`KuavoSim` directly (no DDS):

* every control tick (500 Hz): sensors → estimator → (q, v); the supervisor's phase;
  :class:`~momentum_ik.ik_controller.CentroidalIkController` on the newest MPC plan;
  :class:`~momentum_ik.wbc.WholeBodyController` → torques;
* every MPC tick (10 ms) while a jump runs: one real-time SQP iteration of
  :class:`~cdm_mpc.fast_solver.FastMpc` from the estimated state, reference = the jump's
  plan placed where the robot stands (:func:`cdm_planner.online.place_in_world`).

The supervisor (:class:`JumpSupervisor`) owns the jump sequence and the phases stance →
launch → flight → landing → stance, switched by *measured* foot contact: the WBC's stance
set is the plan's during launch, the measured one from takeoff on (an early or late
touchdown is a touchdown). Between jumps the IK holds the standing posture.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np

from cdm_mpc.fast_solver import FastMpc
from cdm_mpc.inertia_model import InertiaModelConfig
from cdm_mpc.jump_stage import JumpMpc, plan_channels
from cdm_mpc.problem import MpcConfig
from cdm_mpc.state_adapter import StateAdapter
from cdm_planner.kinodynamic import Trajectory, ground_shift
from cdm_planner.library import TrajectoryLibrary
from cdm_planner.online import place_in_world
from cdm_planner.supervisor import PHASES, JumpRecord, JumpSupervisor
from kuavo_bringup import outcome
from kuavo_bringup.stand_loop import EstimatedState, make_sim, sim_config
from kuavo_description.model import KuavoModel, load_kuavo, pitch_deg, tilt_deg
from kuavo_description.typed_config import from_dict
from kuavo_sim_bridge.estimator import EstimatorConfig
from kuavo_sim_bridge.simulation import Disturbance
from momentum_ik.ik_controller import CentroidalIkController
from momentum_ik.jump_stage import JumpIk
from momentum_ik.plan_sampling import MpcPlan
from momentum_ik.reference_wire import through_the_wire
from momentum_ik.wbc import WbcFailed, WholeBodyController

__all__ = [
    "PHASES",
    "JumpRecord",
    "JumpScenario",
    "JumpSupervisor",
    "JumpTrace",
    "check_scenario",
    "run_jumps",
    "standing_still",
]

STAGES = ("mpc_state", "ik", "wbc", "sim", "estimator")
"""The per-tick stages :attr:`JumpTrace.stage_time` times: the MPC's state (the CCRBI and the
rest of :class:`~cdm_mpc.state_adapter.StateAdapter`, on the MPC's ticks, zero on the others),
the IK, the WBC, the simulator's step and sensing, the estimator (the MPC's solves: ``mpc_time``)."""


@dataclass(frozen=True)
class JumpScenario:
    """Attributes:
    jumps: library entries to jump, in order (e.g. ``("in_place",) * 3``).
    first_jump_at: sim time of the first jump's plan start [s].
    rest: standing time between the end of one plan and the start of the next [s].
    inertia_model: "cdm" or "srbm" (the MPC's option; the baseline of Case 1).
    control_rate_hz, physics_rate_hz: loop rates [Hz].
    seed, noise: sensor noise.
    disturbances: torso wrenches.
    ground_truth_state: feed the controllers MuJoCo's state instead of the estimator's
        (a debugging aid; off in every scenario of the paper).
    duration: stop after this sim time [s] (None: when the last plan and its rest are over).
    wbc_overrides, cmik_overrides, landing_overrides: fields of WbcConfig / CmikConfig / LandingGains to change.
    mpc_overrides: fields of the MPC's MpcConfig to change (e.g. ``swing_step``); not its inertia
        model, which is ``inertia_model``.
    estimator_overrides: fields of the state estimator's EstimatorConfig to change (e.g. ``velocity_gate``).
    sim_overrides: fields of the simulator's SimConfig to change (e.g. ``sole_contact_timeconst``, the
        ground's softness under the soles); not its rates, seed or noise, which are fields here.
    force_feedforward: phases in which the WBC tracks the MPC's contact forces (``w_force_plan``).
    momentum_task: phases in which the WBC tracks the plan's angular momentum (``w_angular_momentum``).
    ik_follows_measured: phases in which the IK's configuration relaxes toward the measured one
        (:meth:`~momentum_ik.ik_controller.CentroidalIkController.follow`).
    """

    jumps: tuple[str, ...] = ("in_place",)
    first_jump_at: float = 0.5
    rest: float = 0.3
    inertia_model: str = "cdm"
    control_rate_hz: float = 500.0
    physics_rate_hz: float = 1000.0
    seed: int = 0
    noise: bool = False
    disturbances: tuple[Disturbance, ...] = ()
    ground_truth_state: bool = False
    duration: float | None = None
    wbc_overrides: dict = field(default_factory=dict)
    cmik_overrides: dict = field(default_factory=dict)
    landing_overrides: dict = field(default_factory=dict)
    mpc_overrides: dict = field(default_factory=dict)
    estimator_overrides: dict = field(default_factory=dict)
    sim_overrides: dict = field(default_factory=dict)
    force_feedforward: tuple[str, ...] = ("launch", "landing")
    momentum_task: tuple[str, ...] = ("launch", "landing")
    ik_follows_measured: tuple[str, ...] = ("landing",)


@dataclass(frozen=True)
class JumpTrace:
    t: np.ndarray  # (n,)
    p_W_com: np.ndarray  # ground truth (n, 3)
    k_W: np.ndarray  # ground truth: the angular momentum about the CoM, world axes (n, 3) [N·m·s]
    tilt_deg: np.ndarray  # (n,)
    pitch_deg: np.ndarray  # ground truth: the torso's Z-Y-X Euler pitch, + leaning toward +x (n,)
    phase: np.ndarray  # index into PHASES (n,)
    contact: np.ndarray  # measured foot contact (n, 2)
    sole_height: np.ndarray  # lowest contact point per foot (n, 2) [m]
    tau: np.ndarray  # (n, 10)
    jumps: list[JumpRecord]
    fallen: bool
    reason: str
    mpc_time: np.ndarray  # per MPC solve [s]
    control_time: np.ndarray  # IK + WBC per tick [s]
    stage_time: dict[str, np.ndarray]  # wall time per tick [s] of each of STAGES
    wbc_failures: int


def angular_momentum_W(sim) -> np.ndarray:
    """The robot's true angular momentum about its CoM, world axes [N·m·s] (3,): MuJoCo's
    ``subtree_angmom`` of the floating base (``mj_subtreeVel``, ~3 µs; Pinocchio's
    ``computeCentroidalMomentum`` on the converted state costs ~35 µs a tick)."""
    mujoco.mj_subtreeVel(sim.model, sim.data)
    return sim.data.subtree_angmom[sim.kuavo.base_body_id].copy()


def standing_still(trace: JumpTrace) -> bool:
    """The run ends standing still (:func:`kuavo_bringup.outcome.standing_still`; CoM speed
    from the ground-truth CoM's differences, both feet's measured contact)."""
    speed = np.linalg.norm(np.diff(trace.p_W_com, axis=0), axis=1) / np.diff(trace.t)
    return outcome.standing_still(trace.t[1:], speed, trace.contact[1:])


def placement(trajectory: Trajectory, q: np.ndarray) -> tuple[np.ndarray, float]:
    """(ground shift, yaw) of :func:`~cdm_planner.online.place_in_world` that starts the library
    jump where the robot stands at ``q`` (x, y of the base; heading of the torso)."""
    x, y, z, w = q[3:7]
    yaw = float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    return q[0:3] - np.r_[trajectory.q[0, 0:2], 0.0], yaw


def queue_jumps(library: TrajectoryLibrary, names: tuple[str, ...], q: np.ndarray, t_first: float, rest: float):
    """The scenario's jumps as (name, placed plan, t_start), and the time after the last one's rest.

    A jump from standing starts ``rest`` after the one before it ends, placed where that one
    ends (the first where the robot stands at ``q``). A chained jump
    (:attr:`~cdm_planner.jumps.JumpSpec.start_from`) follows a jump with a flight: it is
    planned to start at that jump's touchdown, placed with its heading so that the chained
    plan's feet at knot 0 are that jump's at its touchdown knot. After the entry it was solved
    from this is exact; after another (itself, say, in a run of chained jumps) its start state
    is the nominal touchdown of a similar jump, and the MPC, anchored to the measured feet at
    the touchdown, starts from the measured state either way.
    """
    jumps, t_next, q_place, previous = [], t_first, q.copy(), None
    for name in names:
        trajectory = library.trajectory(name)
        if trajectory.spec.start_from is None:
            where = placement(trajectory, q_place)
            t_start = t_next
        else:
            if previous is None or previous[1].stance.all():
                raise ValueError(f"{name} starts at a touchdown, so it must follow a jump")
            _, placed_before, t_before, yaw = previous
            td = placed_before.spec.touchdown_knot
            turned = place_in_world(trajectory, np.zeros(3), yaw)
            where = (ground_shift(turned.rho[0], placed_before.rho[td]), yaw)
            t_start = t_before + placed_before.t[td]
        placed = place_in_world(trajectory, *where)
        jumps.append((name, placed, t_start))
        previous = (name, placed, t_start, where[1])
        t_next = t_start + placed.t[-1] + rest
        q_place = placed.q[-1].copy()
    return jumps, t_next


def run_jumps(
    scenario: JumpScenario,
    kuavo: KuavoModel | None = None,
    library: TrajectoryLibrary | None = None,
    bag: Path | None = None,
    progress: Callable[[float, str, int], None] | None = None,
    plans: list[tuple[str, Trajectory, float]] | None = None,
):
    """Run the scenario; deterministic for a given scenario (lockstep by construction).

    ``plans``: (name, placed plan, t_start) to jump instead of the scenario's library entries
    placed where the robot stands (e.g. the plans a node graph's planner published, to run
    the identical jumps in-process); the run then lasts until the last one's end + ``rest``.

    ``bag``: also record the run there as a rosbag2 MCAP bag with the node graph's topics
    (:class:`kuavo_bringup.bag_writer.RunRecorder`), for ``./kuavo review``, rosbag2 and Foxglove. ``progress(t, phase,
    jump)`` is called every control tick (a caller that prints throttles itself).
    """
    kuavo = kuavo or load_kuavo()
    library = library or TrajectoryLibrary.load()
    s = scenario
    sim = make_sim(kuavo, s.control_rate_hz, s.physics_rate_hz, s.seed, s.noise, s.disturbances, s.sim_overrides)
    dt = 1.0 / s.control_rate_hz
    config = mpc_config(s)
    mpc_every = round(config.dt / dt)
    mpc = FastMpc(config, kuavo)
    adapter = StateAdapter(kuavo)
    ik = CentroidalIkController(
        kuavo, _config("CmikConfig", s.cmik_overrides), _config("LandingGains", s.landing_overrides)
    )
    wbc = WholeBodyController(kuavo, _config("WbcConfig", s.wbc_overrides), kinematics=(ik.measured, ik.ik.kin))

    frame = sim.sense()
    estimated = EstimatedState(kuavo, dt, frame, from_dict(EstimatorConfig, s.estimator_overrides))

    def measure(frame):
        q, v = estimated.update(frame)  # the estimator runs either way, so traces match
        if s.ground_truth_state:
            d = sim.data
            return kuavo.pin_q_from_mj(d.qpos), kuavo.pin_v_from_mj(d.qpos, d.qvel)
        return q, v

    q, v = measure(frame)
    recorder = None
    if bag is not None:
        from kuavo_bringup.bag_writer import RunRecorder

        recorder = RunRecorder(bag, kuavo)
    # Plans placed where the robot stands now; later jumps start from the same spot (in place)
    # or where the previous one ends, a chained jump at the previous one's touchdown.
    jumps, t_next = queue_jumps(library, s.jumps, q, s.first_jump_at, s.rest) if plans is None else ([], 0.0)
    if plans is not None:
        jumps = list(plans)
        t_next = max(t0 + plan.t[-1] for _, plan, t0 in jumps) + s.rest if jumps else s.first_jump_at
    supervisor = JumpSupervisor(jumps)
    jump_mpc = JumpMpc(mpc)
    jump_ik = JumpIk(ik, s.force_feedforward, s.momentum_task, s.ik_follows_measured)

    rec = {k: [] for k in ("t", "com", "k", "quat", "phase", "contact", "sole", "tau", *STAGES)}
    mpc_times, failures, fallen = [], 0, None
    plan: MpcPlan | None = None
    n_ticks = round((t_next if s.duration is None else s.duration) / dt)
    for tick in range(n_ticks):
        t = round(frame.time * 1e9) / 1e9  # the frame's stamp in seconds, as every node converts it
        contact = np.array([frame.feet["l_sole"].in_contact, frame.feet["r_sole"].in_contact])
        phase = supervisor.update(t, contact)
        decision = supervisor.state(t, contact)
        mpc_tick = decision.active and tick % mpc_every == 0
        starting = decision.active and decision.active_since == t
        # The MPC's state (CCRBI and all) only on the ticks that use it, once.
        state_started = time.perf_counter()
        state = adapter.state(q, v) if mpc_tick or starting else None
        rec["mpc_state"].append(time.perf_counter() - state_started)
        if starting:
            supervisor.records[-1].com_height_before = float(state.r[2])  # estimated CoM height
            if recorder is not None:
                spec = supervisor.current.plan.spec
                recorder.command(t, spec.takeoff_velocity_x, apex_rise=spec.apex_rise or 0.0)
        if mpc_tick:
            started = time.perf_counter()
            solution, window = jump_mpc.solve(t, state, decision, supervisor.current.plan)
            mpc_times.append(time.perf_counter() - started)
            plan = MpcPlan.from_channels(
                *plan_channels(mpc, solution, window.contact, t, window.quat_WB)
            )  # what /mpc/plan carries
        elif not decision.active:
            plan = None
        started = time.perf_counter()
        _, reference = jump_ik.step(t, q, v, plan, dt, phase, decision.stance_feet)
        # What wbc_node decodes from /ik/reference (the base through its rotation vector).
        q_ref, v_ref, a_ref = through_the_wire(reference.q, reference.v, reference.a)
        reference = replace(reference, q=q_ref, v=v_ref, a=a_ref)
        ik_done = time.perf_counter()
        try:
            tau = wbc.solve(q, v, reference).tau
        except WbcFailed:
            failures += 1
            tau = wbc.damping_torques(v)
        wbc_done = time.perf_counter()
        applied = sim.step(tau)
        frame = sim.sense()
        sim_done = time.perf_counter()
        q, v = measure(frame)
        rec["estimator"].append(time.perf_counter() - sim_done)
        rec["ik"].append(ik_done - started)
        rec["wbc"].append(wbc_done - ik_done)
        rec["sim"].append(sim_done - wbc_done)
        truth = frame.truth
        rec["t"].append(frame.time)
        rec["com"].append(truth.p_W_com)
        rec["k"].append(angular_momentum_W(sim))
        rec["quat"].append(np.array(truth.quat_WB_xyzw, dtype=float))  # tilt and pitch after the loop
        rec["phase"].append(PHASES.index(phase))
        rec["contact"].append(contact)
        heights = sim.data.site_xpos[kuavo.contact_site_ids][:, 2]
        rec["sole"].append([heights[:2].min(), heights[2:].min()])
        rec["tau"].append(applied)
        status = sim.fall_status()
        if progress is not None:
            progress(frame.time, phase, len(supervisor.records))
        if recorder is not None:
            recorder.tick(frame, q, v, applied, phase, len(supervisor.records), status.reason if status.fallen else "")
        if status.fallen:
            fallen = status
            break
    if recorder is not None:
        recorder.close()
    com = np.array(rec["com"])
    t_arr = np.array(rec["t"])
    quat = np.array(rec["quat"]).reshape(-1, 4)
    tilt, contact, sole = tilt_deg(quat), np.array(rec["contact"]), np.array(rec["sole"])
    fall_time = float(t_arr[-1]) if fallen is not None else np.inf
    for n, record in enumerate(supervisor.records):
        air = (t_arr >= (record.takeoff or np.inf)) & (t_arr <= (record.touchdown or -np.inf))
        if air.any():
            record.com_apex = float(com[air, 2].max())
            record.foot_clearance = float(sole[air].min(axis=1).max())
        # The definition of landed (as ``./kuavo review`` applies it to a bag): touched
        # down and still up when the next jump starts (or the run ends), the torso's peak tilt
        # from takeoff until then below outcome.LANDED_TILT, both feet down at the end (the
        # review, which has no plan start times, ends the window at the next takeoff).
        following = supervisor.records[n + 1] if n + 1 < len(supervisor.records) else None
        until = following.t_start if following is not None else np.inf
        cycle = (t_arr >= record.t_start) & (t_arr < until)
        if cycle.any():
            record.distance = float(com[cycle][-1, 0] - com[cycle][0, 0])  # CoM x over the jump cycle
        chained = following is not None and following.t_start == record.touchdown
        if chained:
            # Its landing is the next jump's launch: judged up to that jump's takeoff (as the
            # review does), both feet down at some tick of that stance.
            until = following.takeoff if following.takeoff is not None else np.inf
        done = (t_arr >= record.t_start) & (t_arr < until)
        after = done & (t_arr >= (record.takeoff or np.inf))
        if after.any():
            record.peak_tilt = float(tilt[after].max())
        record.no_fall = record.touchdown is not None and (fallen is None or fall_time > until)
        if chained:
            feet_down = bool(contact[done & (t_arr >= record.touchdown)].all(axis=1).any())
        else:
            feet_down = done.any() and bool(contact[np.flatnonzero(done)[-1]].all())
        record.landed = outcome.landed(record.no_fall, record.peak_tilt, feet_down)
    return JumpTrace(
        t=t_arr,
        p_W_com=com,
        k_W=np.array(rec["k"]),
        tilt_deg=tilt,
        pitch_deg=pitch_deg(quat),
        phase=np.array(rec["phase"]),
        contact=contact,
        sole_height=sole,
        tau=np.array(rec["tau"]),
        jumps=supervisor.records,
        fallen=fallen is not None,
        reason=fallen.reason if fallen else "",
        mpc_time=np.array(mpc_times),
        control_time=np.array(rec["ik"]) + np.array(rec["wbc"]),
        stage_time={k: np.array(rec[k]) for k in STAGES},
        wbc_failures=failures,
    )


def check_scenario(scenario: JumpScenario) -> None:
    """Build every config of ``scenario`` as :func:`run_jumps` would, so that a bad value is an
    error before a run starts (the library entries are checked when they are looked up).

    Raises:
        kuavo_description.typed_config.ConfigError: a bad field or value.
    """
    from kuavo_description.typed_config import ConfigError

    s = scenario
    if not s.jumps:
        raise ConfigError("the scenario has no jumps")
    mpc_config(s)
    _config("CmikConfig", s.cmik_overrides)
    _config("LandingGains", s.landing_overrides)
    _config("WbcConfig", s.wbc_overrides)
    from_dict(EstimatorConfig, s.estimator_overrides)
    sim_config(s.control_rate_hz, s.physics_rate_hz, s.seed, s.noise, s.sim_overrides)


def mpc_overrides_config(mpc_overrides: dict) -> MpcConfig:
    """``mpc_overrides`` (MpcConfig fields but the inertia model, a scenario field of its own)
    over the defaults: what the in-process loop and the graph's mpc_node both take.

    Raises:
        kuavo_description.typed_config.ConfigError: a bad field or value.
    """
    from kuavo_description.typed_config import ConfigError

    if "inertia" in mpc_overrides:
        raise ConfigError("mpc_overrides: the inertia model is the scenario's inertia_model")
    return from_dict(MpcConfig, mpc_overrides, "mpc_overrides: ")


def mpc_config(scenario: JumpScenario) -> MpcConfig:
    """The MPC's configuration of ``scenario``: its ``mpc_overrides`` over the defaults, with its
    ``inertia_model``.

    Raises:
        kuavo_description.typed_config.ConfigError: a bad field or value.
    """
    from kuavo_description.typed_config import ConfigError

    config = mpc_overrides_config(scenario.mpc_overrides)
    ticks = config.dt * scenario.control_rate_hz
    if round(ticks) < 1 or abs(ticks - round(ticks)) > 1e-9:
        raise ConfigError(f"mpc_overrides: dt {config.dt} s is not a whole number of control ticks")
    return replace(config, inertia=InertiaModelConfig(model=scenario.inertia_model))


def _config(name: str, overrides: dict):
    from momentum_ik import config

    return from_dict(getattr(config, name), overrides)
