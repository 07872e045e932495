"""The MPC's reference over its horizon, sampled from the planner's jump.

ROS-free. :class:`PlanReference` resamples a plan once at the MPC's Δt = 10 ms (the
planner's knots are 50 ms apart): r, ṙ, h and ρ linearly; a sample is in stance when
both knots of the planner's interval it falls in are (the planner's force at knot k acts
over [t_k, t_{k+1}), and the interval after the last stance knot is the start of the
ballistic phase; the planner keeps the takeoff knot's force at zero for the same reason,
:meth:`cdm_planner.jumps.JumpSpec.pushing`). Counting that interval as stance kept the
feet on the ground for 50 ms after the planned liftoff, the CoM kept rising over them and
the knees went through straight onto their +10° stop at ≈ 50 rad/s. Before the plan starts
and after it ends the reference holds its first / last knot (standing).

The plan has no L, so the reference integrates it with the MPC's own inertia model
along the plan, L_ref(t) = ∫ ^ω̄I_h(ξ_plan)⁻¹ h_plan dt from L = 0 at the plan's start
(Eq. 14-15); L*_N is L_ref at the horizon's end. This keeps the terminal orientation
consistent with the momentum the MPC is asked to track.

The plan's torso orientation is slerped along too (``MpcReference.quat_WB``): the MPC does
not track it, it passes it on to the IK.
"""

from __future__ import annotations

import math

import numpy as np

from cdm_mpc.inertia_model import CentroidalInertiaModel
from cdm_mpc.problem import MpcConfig, MpcInputError, MpcReference
from cdm_planner.kinodynamic import Trajectory, interpolate_knots
from kuavo_description.model import interpolate_quaternions


class PlanReference:
    """A plan resampled at the MPC's Δt, with its L; :meth:`window` cuts the horizon from ``t_now``.

    Args:
        plan: the planner's trajectory (world frame, as published).
        t_start: sim time of the plan's first knot [s].
        config: the MPC configuration (Δt, N).
        inertia: the MPC's inertia model (CDM or SRBM) that integrates L.
    """

    def __init__(self, plan: Trajectory, t_start: float, config: MpcConfig, inertia: CentroidalInertiaModel) -> None:
        if plan.t.size < 2:
            raise MpcInputError("empty plan: at least two knots are needed")
        if not math.isfinite(t_start):
            raise MpcInputError("non-finite plan start time")
        self.t_start, self.config = float(t_start), config
        dt = config.dt
        t = np.arange(0.0, plan.t[-1] + 0.5 * dt, dt)
        interval = np.clip(np.floor(t / plan.spec.dt + 1e-9).astype(int), 0, len(plan.t) - 1)
        self.t = t
        self.r = interpolate_knots(t, plan.t, plan.r)
        self.rd = interpolate_knots(t, plan.t, plan.rd)
        self.h = interpolate_knots(t, plan.t, plan.h)
        self.rho = interpolate_knots(t, plan.t, plan.rho)
        self.quat_WB = interpolate_quaternions(t, plan.t, plan.q[:, 3:7])
        self.f = plan.f[interval]  # the planner's forces are piecewise constant over its intervals
        ends = np.minimum(interval + 1, len(plan.t) - 1)
        self.contact = np.repeat((plan.stance[interval] & plan.stance[ends])[:, None], 4, axis=1)
        xi = self.r - self.rho.mean(axis=1)
        self.L = inertia.integrate_orientation(np.zeros(3), xi[:-1], self.h[:-1], dt)
        qx, qy, qz, qw = plan.q[-1, 3:7]
        self.L[:, 2] += math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))

    def window(self, t_now: float) -> MpcReference:
        """The reference of knots t_now + k Δt, k = 0 … N (held at the plan's ends)."""
        if not math.isfinite(t_now):
            raise MpcInputError("non-finite time")
        k0 = round((t_now - self.t_start) / self.config.dt)
        idx = np.clip(k0 + np.arange(self.config.knots + 1), 0, len(self.t) - 1)
        return MpcReference(
            r=self.r[idx],
            rd=self.rd[idx],
            h=self.h[idx],
            rho=self.rho[idx],
            contact=self.contact[idx],
            L_final=self.L[idx[-1]].copy(),
            L=self.L[idx],
            f=self.f[idx],
            quat_WB=self.quat_WB[idx],
        )


class LandingReference:
    """Stand up where the robot touched down: the MPC's reference after a measured touchdown.

    Over ``rise`` seconds (a smoothstep, with its velocity) the CoM goes from where it was at
    touchdown to standing: at the height ``z_stand``, ``p_xy_stand`` [m] from the centre of
    the four contact points (the plan's own standing offset: 7 mm ahead in place); feet
    where they landed, zero momentum. The plan's own landing assumes the plan's
    touchdown height and crouch; a lower or earlier landing tracked along it was driven back
    up into the air. The CoM is moved over the feet, not held above the touchdown point: after
    Case 1's draw (pitch +20 N·m at the apex) the robot landed with the CoM 2.5 cm ahead of
    the feet's centre and moving forward; held there, it crept over its toes and fell 1.8 s
    after touchdown (CDM; SRBM stood).
    """

    def __init__(
        self,
        state,
        t_touchdown: float,
        z_stand: float,
        config: MpcConfig,
        rise: float = 0.6,
        p_xy_stand: np.ndarray | tuple[float, float] = (0.0, 0.0),
    ) -> None:
        self.state, self.t0, self.z_stand, self.config, self.rise = state, t_touchdown, z_stand, config, rise
        self.rho = state.rho.copy()
        self.rho[:, 2] = 0.0
        self.r_stand = np.r_[self.rho[:, 0:2].mean(axis=0) + np.asarray(p_xy_stand, dtype=float), z_stand]

    def window(self, t: float) -> MpcReference:
        c = self.config
        n = c.knots + 1
        s = np.clip((t + np.arange(n) * c.dt - self.t0) / self.rise, 0.0, 1.0)[:, None]
        step = self.r_stand - self.state.r
        r = self.state.r + step * (3 * s**2 - 2 * s**3)
        rd = step * (6 * s - 6 * s**2) / self.rise
        return MpcReference(
            r=r,
            rd=rd,
            h=np.zeros((n, 3)),
            rho=np.tile(self.rho, (n, 1, 1)),
            contact=np.ones((n, 4), dtype=bool),
            L_final=np.array([0.0, 0.0, float(self.state.L[2])]),
        )
