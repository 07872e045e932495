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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cdm_mpc.fast_solver import FastMpc
from cdm_mpc.inertia_model import InertiaModelConfig
from cdm_mpc.problem import MpcConfig, MpcReference, MpcSolution
from cdm_mpc.reference import PlanReference
from cdm_mpc.state_adapter import StateAdapter
from cdm_planner.kinodynamic import Trajectory
from cdm_planner.library import TrajectoryLibrary
from cdm_planner.online import place_in_world
from kuavo_bringup.stand_loop import EstimatedState, make_sim
from kuavo_description.model import KuavoModel, load_kuavo
from kuavo_sim_bridge.simulation import Disturbance
from momentum_ik.ik_controller import CentroidalIkController
from momentum_ik.plan_sampling import MpcPlan
from momentum_ik.wbc import WbcFailed, WbcReference, WholeBodyController

PHASES = ("stance", "launch", "flight", "landing")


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
    wbc_overrides, cmik_overrides: fields of WbcConfig / CmikConfig to change.
    force_feedforward: phases in which the WBC tracks the MPC's contact forces (``w_force_plan``).
    momentum_task: phases in which the WBC tracks the plan's angular momentum (``w_angular_momentum``).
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
    force_feedforward: tuple[str, ...] = ("launch", "landing")
    momentum_task: tuple[str, ...] = ("launch", "landing")


@dataclass
class JumpRecord:
    """What happened in one jump (times in sim seconds, heights in m)."""

    name: str
    t_start: float
    takeoff: float | None = None
    touchdown: float | None = None
    com_height_before: float = float("nan")
    com_apex: float = float("nan")
    foot_clearance: float = 0.0
    distance: float = 0.0
    landed: bool = False  # touched down and not fallen before the next jump starts (or the run ends)


@dataclass(frozen=True)
class JumpTrace:
    t: np.ndarray  # (n,)
    p_W_com: np.ndarray  # ground truth (n, 3)
    tilt_deg: np.ndarray  # (n,)
    phase: np.ndarray  # index into PHASES (n,)
    contact: np.ndarray  # measured foot contact (n, 2)
    sole_height: np.ndarray  # lowest contact point per foot (n, 2) [m]
    tau: np.ndarray  # (n, 10)
    jumps: list[JumpRecord]
    fallen: bool
    reason: str
    mpc_time: np.ndarray  # per MPC solve [s]
    control_time: np.ndarray  # IK + WBC per tick [s]
    wbc_failures: int


class JumpSupervisor:
    """Jump sequence and phases, switched by measured contact (debounced).

    Takeoff: no foot in contact for ``debounce`` seconds, no earlier than ``early`` before
    the plan's takeoff. Touchdown: a foot in contact for ``debounce`` seconds, no earlier
    than ``min_flight`` after takeoff. MuJoCo's contacts flicker for a tick or two under the
    launch's 2 m g push; without the debounce one flicker ended the push.
    """

    def __init__(
        self,
        jumps: list[tuple[str, Trajectory, float]],
        debounce: float = 0.006,
        early: float = 0.05,
        min_flight: float = 0.1,
    ) -> None:
        self.queue = list(jumps)  # (name, placed plan, t_start)
        self.current: tuple[str, Trajectory, float] | None = None
        self.phase = "stance"
        self.records: list[JumpRecord] = []
        self.debounce, self.early, self.min_flight = debounce, early, min_flight
        self._since: float | None = None  # when the awaited contact condition started holding
        self.shift = 0.0  # plan time = t − t_start − shift: re-aligned at measured takeoff and touchdown

    def _held(self, condition: bool, t: float) -> bool:
        if not condition:
            self._since = None
            return False
        if self._since is None:
            self._since = t
        return t - self._since >= self.debounce - 1e-9

    def update(self, t: float, contact: np.ndarray, p_W_com: np.ndarray) -> str:
        """Advance the phase at time t with the measured foot contact (left, right)."""
        if self.current is None and self.queue and t >= self.queue[0][2]:
            self.current = self.queue.pop(0)
            self.records.append(JumpRecord(self.current[0], self.current[2], com_height_before=float(p_W_com[2])))
            self.phase, self._since, self.shift = "launch", None, 0.0
        if self.current is None:
            return self.phase
        _, plan, t_start = self.current
        record = self.records[-1]
        # The plan's ballistic phase starts at its last stance knot (its force acts over the
        # interval before it, explicit Euler) and ends at the first stance knot after the flight.
        flight_knots = np.flatnonzero(~plan.stance)
        takeoff_time = t_start + plan.t[flight_knots[0] - 1] if flight_knots.size else np.inf
        touchdown_time = t_start + plan.t[flight_knots[-1] + 1] if flight_knots.size else np.inf
        if self.phase == "launch":
            if self._held(not contact.any(), t) and t >= takeoff_time - self.early:
                self.phase, record.takeoff, self._since = "flight", t, None
                self.shift = t - takeoff_time
        elif self.phase == "flight":
            if self._held(bool(contact.any()), t) and t - record.takeoff >= self.min_flight:
                self.phase, record.touchdown, self._since = "landing", t, None
                self.shift = t - touchdown_time  # the plan's landing starts now
        elif self.phase == "landing" and t >= t_start + self.shift + plan.t[-1]:
            self.phase, self.current = "stance", None
        return self.phase


class LandingReference:
    """Stand up where the robot touched down: the MPC's reference after a measured touchdown.

    The CoM rises (or sinks) from its touchdown height to the standing height over ``rise``
    seconds (a smoothstep, with its velocity), above the touchdown point, feet where they
    landed, zero momentum. The plan's own landing assumes the plan's touchdown height and
    crouch; a lower or earlier landing tracked along it was driven back up into the air.
    """

    def __init__(self, state, t_touchdown: float, z_stand: float, config: MpcConfig, rise: float = 0.6) -> None:
        self.state, self.t0, self.z_stand, self.config, self.rise = state, t_touchdown, z_stand, config, rise
        self.rho = state.rho.copy()
        self.rho[:, 2] = 0.0

    def window(self, t: float) -> MpcReference:
        c = self.config
        n = c.knots + 1
        s = np.clip((t + np.arange(n) * c.dt - self.t0) / self.rise, 0.0, 1.0)
        z0 = float(self.state.r[2])
        r = np.tile(self.state.r, (n, 1))
        r[:, 2] = z0 + (self.z_stand - z0) * (3 * s**2 - 2 * s**3)
        rd = np.zeros((n, 3))
        rd[:, 2] = (self.z_stand - z0) * (6 * s - 6 * s**2) / self.rise
        return MpcReference(
            r=r,
            rd=rd,
            h=np.zeros((n, 3)),
            rho=np.tile(self.rho, (n, 1, 1)),
            contact=np.ones((n, 4), dtype=bool),
            L_final=np.array([0.0, 0.0, float(self.state.L[2])]),
        )


def place_jump(kuavo: KuavoModel, trajectory: Trajectory, q: np.ndarray) -> Trajectory:
    """The library jump started where the robot stands (x, y of the base; heading of the torso)."""
    x, y, z, w = q[3:7]
    yaw = float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    return place_in_world(trajectory, q[0:3] - np.r_[trajectory.q[0, 0:2], 0.0], yaw)


def mpc_plan_from_solution(solution: MpcSolution, t: float, dt: float, contact: np.ndarray, edges) -> MpcPlan:
    n = solution.x.shape[0]
    f = np.einsum("ij,kpj->kpi", edges, solution.beta)
    return MpcPlan(
        t=t + np.arange(n) * dt,
        stance=contact.astype(bool),
        r=solution.r,
        rd=solution.rd,
        h=solution.h,
        rho=solution.rho.reshape(n, 4, 3),
        state_stamp=t,
        f=np.vstack([f, f[-1:]]),
    )


def run_jumps(
    scenario: JumpScenario,
    kuavo: KuavoModel | None = None,
    library: TrajectoryLibrary | None = None,
    bag: Path | None = None,
    progress: Callable[[float, str, int], None] | None = None,
):
    """Run the scenario; deterministic for a given scenario (lockstep by construction).

    ``bag``: also record the run there as a rosbag2 MCAP bag with the node graph's topics
    (:class:`kuavo_bringup.bag_writer.RunRecorder`), for ``./kuavo review``, rosbag2 and Foxglove. ``progress(t, phase,
    jump)`` is called every control tick (a caller that prints throttles itself).
    """
    kuavo = kuavo or load_kuavo()
    library = library or TrajectoryLibrary.load()
    s = scenario
    sim = make_sim(kuavo, s.control_rate_hz, s.physics_rate_hz, s.seed, s.noise, s.disturbances)
    dt = 1.0 / s.control_rate_hz
    config = MpcConfig(inertia=InertiaModelConfig(model=s.inertia_model))
    mpc_every = round(config.dt / dt)
    mpc = FastMpc(config, kuavo)
    adapter = StateAdapter(kuavo)
    ik = CentroidalIkController(kuavo, _config("CmikConfig", s.cmik_overrides))
    wbc = WholeBodyController(kuavo, _config("WbcConfig", s.wbc_overrides))

    frame = sim.sense()
    estimated = EstimatedState(kuavo, dt, frame)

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
    # or where the previous one ends.
    jumps, t_next, q_place = [], s.first_jump_at, q.copy()
    for name in s.jumps:
        placed = place_jump(kuavo, library.trajectory(name), q_place)
        jumps.append((name, placed, t_next))
        t_next += placed.t[-1] + s.rest
        q_place = placed.q[-1].copy()
    supervisor = JumpSupervisor(jumps)
    references: dict[int, PlanReference] = {}
    landing: LandingReference | None = None

    rec = {k: [] for k in ("t", "com", "tilt", "phase", "contact", "sole", "tau", "control")}
    mpc_times, failures, fallen = [], 0, None
    previous: MpcSolution | None = None
    plan: MpcPlan | None = None
    n_ticks = round((t_next if s.duration is None else s.duration) / dt)
    for tick in range(n_ticks):
        t = tick * dt
        contact = np.array([frame.feet["l_sole"].in_contact, frame.feet["r_sole"].in_contact])
        previous_phase = supervisor.phase
        phase = supervisor.update(t, contact, adapter.state(q, v).r)  # estimated CoM
        if phase != previous_phase and phase in ("flight", "landing"):
            ik.resync(q, v)
        if supervisor.current is not None and tick % mpc_every == 0:
            key = id(supervisor.current[1])
            if key not in references:
                references[key] = PlanReference(
                    supervisor.current[1], supervisor.current[2], config, mpc.dynamics.inertia
                )
                previous = None
            state = adapter.state(q, v)
            if phase == "landing":
                if landing is None:
                    z_stand = float(supervisor.current[1].r[-1, 2])
                    landing = LandingReference(state, t, z_stand, config)
                window = landing.window(t)
            else:
                landing = None
                window = references[key].window(t - supervisor.shift)
            started = time.perf_counter()
            previous = mpc.solve(
                state,
                window,
                initial=previous.shifted() if previous is not None else None,
                max_iterations=1 if previous is not None else 10,
            )
            mpc_times.append(time.perf_counter() - started)
            plan = mpc_plan_from_solution(previous, t, config.dt, window.contact, mpc.dynamics.edges)
        elif supervisor.current is None:
            plan = None
        started = time.perf_counter()
        # Measured contact decides once the robot has left the ground (the supervisor's phase).
        override = np.repeat(contact, 2) if phase in ("flight", "landing") else None
        if phase == "flight":
            override = np.zeros(4, dtype=bool)
        step = ik.step(t, q, v, plan, dt, stance_override=override)
        stance = step.stance.copy() if override is None else override
        a_ref = step.a
        try:
            f_ref = step.f_W if phase in s.force_feedforward else None
            h_ref = step.h if phase in s.momentum_task else None
            out = wbc.solve(q, v, WbcReference(step.q, step.v, a_ref, stance, f_ref, h_ref))
            tau = out.tau
        except WbcFailed:
            failures += 1
            tau = wbc.damping_torques(v)
        rec["control"].append(time.perf_counter() - started)
        applied = sim.step(tau)
        frame = sim.sense()
        q, v = measure(frame)
        truth = frame.truth
        rec["t"].append(frame.time)
        rec["com"].append(truth.p_W_com)
        x, y, _, _ = truth.quat_WB_xyzw
        rec["tilt"].append(np.degrees(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0))))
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
    fall_time = float(t_arr[-1]) if fallen is not None else np.inf
    for n, record in enumerate(supervisor.records):
        air = (t_arr >= (record.takeoff or np.inf)) & (t_arr <= (record.touchdown or -np.inf))
        if air.any():
            record.com_apex = float(com[air, 2].max())
            record.foot_clearance = float(np.array(rec["sole"])[air].min(axis=1).max())
        # Landed: touched down and still up when the next jump starts (or the run ends).
        until = supervisor.records[n + 1].t_start if n + 1 < len(supervisor.records) else np.inf
        done = (t_arr >= record.t_start) & (t_arr < until)
        if done.any():
            record.distance = float(com[done][-1, 0] - com[done][0, 0])  # CoM x over the jump cycle
        record.landed = record.touchdown is not None and (fallen is None or fall_time > until)
    return JumpTrace(
        t=t_arr,
        p_W_com=com,
        tilt_deg=np.array(rec["tilt"]),
        phase=np.array(rec["phase"]),
        contact=np.array(rec["contact"]),
        sole_height=np.array(rec["sole"]),
        tau=np.array(rec["tau"]),
        jumps=supervisor.records,
        fallen=fallen is not None,
        reason=fallen.reason if fallen else "",
        mpc_time=np.array(mpc_times),
        control_time=np.array(rec["control"]),
        wbc_failures=failures,
    )


def _config(name: str, overrides: dict):
    from kuavo_description.typed_config import from_dict
    from momentum_ik import config

    return from_dict(getattr(config, name), overrides)
