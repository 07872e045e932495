"""The IK stage of the control loop: MPC plan (or a standing hold) → landing law → CMIK (ROS-free).

Per control tick, from the measured state (q, v) and the newest MPC plan:

* **plan mode** (a plan no older than ``plan_timeout``): CoM, momentum and the stance
  contact points come from the plan sampled at t (:mod:`momentum_ik.plan_sampling`);
  the contact points of a foot the plan has in the air come from the landing law, Eq. (22)
  (:mod:`momentum_ik.landing`), with the estimate from the measured state;
* **hold mode** (no plan yet, or it went stale): hold the feet where the robot stood when it
  entered hold mode and the CoM where it was at start-up, or, after a plan, at the height it
  had then and at the start-up offset from the centre of the four contact points; level
  torso, zero momentum — stance on all points.

Then Eq. (19) (or Eq. (18), ``form="instantaneous"``) gives the whole-body reference (q, q̇).
The nominal torso orientation R* is level with the heading the robot had at start, and
after each plan with the heading it has when it enters hold mode (where the supervisor
places the next jump). With the IK following the measured configuration in the landing
phase, the old heading made the hold pull the torso's yaw back by the jump's drift: the hip
yaws' references stepped to ±1 rad/s and one foot's load fell from 163 N to 11 N.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from kuavo_description.model import KuavoModel
from momentum_ik.cmik import CentroidalTarget, InstantaneousCmik, SimplifiedCmik
from momentum_ik.config import CmikConfig, LandingGains
from momentum_ik.kinematics import FEET, WholeBodyKinematics
from momentum_ik.landing import LandingController, ground_speed_matching
from momentum_ik.plan_sampling import MpcPlan


@dataclass(frozen=True)
class IkStep:
    """One tick's output.

    Attributes:
        q, v: whole-body reference (Pinocchio order).
        stance: heel/toe points in stance (4,) bool.
        mode: "plan" or "hold".
        f_W: the plan's contact forces at t (4, 3) [N], None in hold mode or without them.
        h: the centroidal angular momentum target of this tick (3,) [N·m·s]: the plan's, zero in hold mode.
        a: reference acceleration (16,): the difference of consecutive reference velocities,
            except on the tick a new plan replaced the previous one, where the previous
            acceleration is held (the switch steps q̇ by the MPC's prediction error, and
            differentiating that step gave torque spikes every 10 ms).
    """

    q: np.ndarray
    v: np.ndarray
    stance: np.ndarray
    mode: str
    f_W: np.ndarray | None = None
    a: np.ndarray | None = None
    h: np.ndarray | None = None


def level_rotation(R_WB: np.ndarray) -> np.ndarray:
    """The yaw-only rotation with the heading of R_WB."""
    yaw = np.arctan2(R_WB[1, 0], R_WB[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class CentroidalIkController:
    """Holds the CMIK (its own configuration), the landing law and the hold target."""

    def __init__(
        self,
        kuavo: KuavoModel,
        cmik: CmikConfig | None = None,
        landing: LandingGains | None = None,
        form: str = "simplified",
        plan_timeout: float = 0.05,
    ) -> None:
        if form not in ("simplified", "instantaneous"):
            raise ValueError(f"form must be 'simplified' (Eq. 19) or 'instantaneous' (Eq. 18), got {form!r}")
        self.kuavo = kuavo
        self.form = form
        self.ik = (SimplifiedCmik if form == "simplified" else InstantaneousCmik)(kuavo, cmik)
        self.landing = LandingController(landing)
        self.measured = WholeBodyKinematics(kuavo)
        self.plan_timeout = plan_timeout
        self.hold: CentroidalTarget | None = None
        self.R_star: np.ndarray | None = None
        self._p_B_stand = np.zeros(3)
        self.mode = "hold"
        self._last_plan: MpcPlan | None = None
        self._v_previous: np.ndarray | None = None
        self._a_previous = np.zeros(kuavo.pin_model.nv)

    @property
    def initialised(self) -> bool:
        return self.ik.q is not None

    def reset(self, q: np.ndarray) -> None:
        """Start from the measured configuration; hold it until a plan arrives."""
        self.ik.reset(q)
        self.measured.update(q)
        self.R_star = level_rotation(self.measured.R_WB)
        m = self.measured
        p_W_offset = np.r_[m.p_W_com[:2] - m.p_W_contacts[:, :2].mean(axis=0), 0.0]
        self._p_B_stand = self.R_star.T @ p_W_offset  # the CoM relative to the feet's centre, heading frame
        self.hold = self._hold_target(over_feet=False)
        self.mode = "hold"
        self._last_plan, self._v_previous = None, None

    def resync(self, q: np.ndarray, v: np.ndarray) -> None:
        """Put the IK's own configuration back on the measured one (the supervisor calls this at
        takeoff and touchdown: the IK integrates open loop in between, and an impact or a
        launch that differs from the plan leaves it elsewhere than the robot)."""
        self.ik.reset(q, v)
        self._v_previous = None

    def follow(self, q: np.ndarray, dt: float) -> None:
        """Relax the IK's configuration toward the measured q (time constant
        ``CmikConfig.follow_time_constant``), keeping its own velocity; the next step
        integrates from there.

        In the landing phase (``JumpIk``'s default) the IK's own torso drifts from the robot's:
        after a 20 N·m pitch torque at the apex (Case 1's draw) it stood at −8° while the robot
        was at +5°, 0.45 s after touchdown; the knees straightened onto their stop chasing it,
        and the robot hopped and fell. Following the measured configuration there, it stands.
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (self.kuavo.pin_model.nq,) or not np.isfinite(q).all():
            raise ValueError(f"q must be {self.kuavo.pin_model.nq} finite values, got shape {q.shape}")
        tau = self.ik.config.follow_time_constant
        share = 1.0 if tau <= 0.0 else 1.0 - np.exp(-dt / tau)
        model = self.kuavo.pin_model
        self.ik.reset(pin.integrate(model, self.ik.q, share * pin.difference(model, self.ik.q, q)), self.ik.v)

    def _hold_target(self, over_feet: bool) -> CentroidalTarget:
        """Standing where the robot is; with ``over_feet``, the CoM over the contact points'
        centroid as it stood at start-up (``home``: 7 mm ahead of it), turned with the heading.
        A jump's plan may end while the robot still leans over its toes (measured after a
        20 N·m pitch torque at the apex: the CoM 6 cm ahead of the feet's centre, 1.6 cm behind
        the toes); held there, the robot toppled forward. At start-up the robot stands as
        placed, so that every scenario starts its first jump from the same standing state."""
        m = self.measured
        p_W_com = m.p_W_com.copy()
        if over_feet:
            p_W_com[:2] = m.p_W_contacts[:, :2].mean(axis=0) + (self.R_star @ self._p_B_stand)[:2]
        return CentroidalTarget(
            p_W_com=p_W_com,
            v_W_com=np.zeros(3),
            h=np.zeros(3),
            p_W_contacts=m.p_W_contacts.copy(),
            v_W_contacts=np.zeros((4, 3)),
            R_W_torso_nominal=self.R_star,
        )

    def step(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        plan: MpcPlan | None,
        dt: float,
        stance_override: np.ndarray | None = None,
        landing: bool = False,
    ) -> IkStep:
        """One tick at time t [s] with measured (q, v); raises the CMIK's errors (nothing changes then).

        ``stance_override`` (4 bools), the supervisor's measured-contact decision, replaces the
        plan's schedule: a foot the plan still has on the ground after a measured takeoff gets
        the landing law; a foot down before the plan expects it is held where it is.
        ``landing``: the supervisor's landing phase (Eq. (21)'s orientation gain is then
        ``k_R_landing``).
        """
        if not self.initialised:
            self.reset(q)
        self.measured.update(q)
        usable = plan is not None and 0.0 <= t - plan.state_stamp <= self.plan_timeout
        f_W = None
        if usable:
            target, stance, f_W = self._plan_target(plan, t, v, stance_override)
            mode = "plan"
        else:
            if self.mode != "hold":  # entering hold after a plan: stand over the feet, facing as now
                self.R_star = level_rotation(self.measured.R_WB)
                self.hold = self._hold_target(over_feet=True)
            target, stance, mode = self.hold, np.ones(4, dtype=bool), "hold"
        self.ik.in_flight = not bool(np.any(stance))
        self.ik.landing = landing
        ref = self.ik.step(target, dt)
        switched = usable and plan is not self._last_plan and self._last_plan is not None
        if self._v_previous is None or mode != self.mode:
            a = np.zeros_like(ref.v)
        elif switched:
            a = self._a_previous
        else:
            a = (ref.v - self._v_previous) / dt
        self._v_previous, self._a_previous = ref.v, a
        self._last_plan = plan if usable else None
        self.mode = mode
        return IkStep(q=ref.q, v=ref.v, stance=stance, mode=mode, f_W=f_W, a=a, h=np.asarray(target.h).copy())

    def _plan_target(
        self, plan: MpcPlan, t: float, v: np.ndarray, stance_override: np.ndarray | None
    ) -> tuple[CentroidalTarget, np.ndarray, np.ndarray | None]:
        s = plan.sample(t, hold_stance=self.ik.config.stance_feet == "held")
        contacts, contact_rates = s.p_W_contacts.copy(), s.v_W_contacts.copy()
        stance = s.stance.copy() if stance_override is None else np.asarray(stance_override, dtype=bool).copy()
        for h, toe in FEET:  # a foot is in stance if either of its points is
            stance[[h, toe]] = bool(stance[h] or stance[toe])
        early = stance & ~s.stance  # down before the plan expects it: hold the IK's foot there
        if early.any() or not np.all(stance):
            self.ik.kin.update(self.ik.q)  # the IK's own kinematics, once for both uses below
        if early.any():
            contacts[early] = self.ik.kin.p_W_contacts[early]
            contact_rates[early] = 0.0
        if not np.all(stance):
            m = self.measured
            H = m.A_G @ v
            rho_mpc, rho_dot_mpc = s.p_W_contacts, s.v_W_contacts
            if self.landing.gains.leg_vector == "touchdown":
                rho_mpc = s.p_W_com - plan.touchdown_legs(t)
                rho_dot_mpc = np.tile(s.v_W_com, (4, 1))
            if self.landing.gains.foot_rate == "planned":
                v_W_contacts_est = rho_dot_mpc
            else:
                v_W_contacts_est = (m.J_W_contacts @ v).reshape(4, 3)
            landing = self.landing.targets(
                p_W_com_est=m.p_W_com,
                v_W_com_est=H[:3] / m.mass,
                p_W_contacts_est=m.p_W_contacts,
                v_W_contacts_est=v_W_contacts_est,
                p_W_com_mpc=s.p_W_com,
                v_W_com_mpc=s.v_W_com,
                p_W_contacts_mpc=rho_mpc,
                v_W_contacts_mpc=rho_dot_mpc,
            )
            # Eq. (22) places the feet relative to the estimated CoM; the IK realises that leg
            # vector ρ^des − r^est at its own CoM, so the legs get the commanded length and
            # direction even while the IK's CoM lags the estimate (it tracks r^mpc at k_r).
            offset = self.ik.kin.p_W_com - m.p_W_com
            swing = ~stance
            contacts[swing] = landing.p_W_contacts[swing] + offset
            contact_rates[swing] = landing.v_W_contacts[swing]
            T = self.landing.gains.retraction_time
            if T > 0.0:  # not in the paper: the feet meet the floor standing still over it
                dt = np.where(swing, plan.touchdown_times(t) - t, np.nan)
                contacts, contact_rates = ground_speed_matching(contacts, contact_rates, H[:3] / m.mass, dt, T)
        R_star = self.R_star
        if self.ik.config.torso_nominal == "planned" and stance.any():
            quat = plan.torso_orientation(t)  # the planner's torso, where the plan carries it (launch)
            if quat is not None:
                R_star = pin.Quaternion(quat[3], *quat[:3]).toRotationMatrix()
        target = CentroidalTarget(
            p_W_com=s.p_W_com,
            v_W_com=s.v_W_com,
            h=s.h,
            p_W_contacts=contacts,
            v_W_contacts=contact_rates,
            R_W_torso_nominal=R_star,
        )
        return target, stance, s.f_W_contacts
