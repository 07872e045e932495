"""The MPC's reference over its horizon, sampled from the planner's jump.

ROS-free. The planner's knots are 50 ms apart, the MPC's 10 ms: r, ṙ, h and ρ are
interpolated linearly; the contact state of an MPC knot is the planner's state of
the interval it falls in (the planner's force at knot k acts over [t_k, t_{k+1})).
Before the plan starts and after it ends the reference holds its first / last knot
(standing). L*_N is upright with the plan's final heading.
"""

from __future__ import annotations

import math

import numpy as np

from cdm_mpc.problem import MpcConfig, MpcInputError, MpcReference
from cdm_planner.kinodynamic import Trajectory


def _interpolate(t: np.ndarray, knots_t: np.ndarray, values: np.ndarray) -> np.ndarray:
    flat = values.reshape(len(knots_t), -1)
    out = np.column_stack([np.interp(t, knots_t, flat[:, j]) for j in range(flat.shape[1])])
    return out.reshape((len(t), *values.shape[1:]))


def reference_from_plan(plan: Trajectory, t_start: float, t_now: float, config: MpcConfig) -> MpcReference:
    """The horizon t_now … t_now + N Δt of ``plan`` (which starts at sim time ``t_start``)."""
    if plan.t.size < 2:
        raise MpcInputError("empty plan: at least two knots are needed")
    if not (math.isfinite(t_start) and math.isfinite(t_now)):
        raise MpcInputError("non-finite times")
    t = t_now - t_start + np.arange(config.knots + 1) * config.dt
    tc = np.clip(t, plan.t[0], plan.t[-1])
    interval = np.clip(np.floor((tc - plan.t[0]) / plan.spec.dt + 1e-9).astype(int), 0, len(plan.t) - 1)
    contact = np.repeat(plan.stance[interval][:, None], 4, axis=1)
    qx, qy, qz, qw = plan.q[-1, 3:7]
    yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return MpcReference(
        r=_interpolate(tc, plan.t, plan.r),
        rd=_interpolate(tc, plan.t, plan.rd),
        h=_interpolate(tc, plan.t, plan.h),
        rho=_interpolate(tc, plan.t, plan.rho),
        contact=contact,
        L_final=np.array([0.0, 0.0, yaw]),
    )
