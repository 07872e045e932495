"""Kinodynamic motion planner, paper Sec. III-A, Eq. (4)-(7), solved with CasADi + IPOPT.

ROS-free. Knots k = 0 … N at Δt = 50 ms over 2 s (Table II). Decision variables
per knot (Eq. 4): q (17: base position, unit quaternion, 10 joints), q̇ (16),
r, ṙ, r̈, h, ḣ (3 each), contact positions ρ^i and friction-pyramid coefficients
β^{ij} (4 edges per point, N_d = 16); the contact forces are f^i = Σ_j β^{ij} v^{ij}
(Eq. 6c, substituted rather than duplicated).

Constraints:

* (5a) [m ṙ; h] = A(q) q̇ (CasADi CMM from the model tree, = Pinocchio to 1e-9);
* (5b) r = F_r(q); (5c) ρ^i = F_ρ^i(q);
* (5d) a stance point does not move (ρ_k = ρ_{k−1} when S_k S_{k−1}) and lies on the
  ground (ρ_z = 0); a swing point moves at most D per knot;
* (5e) ‖r − ρ^i‖ ≥ ξ_min = 0.4 m;
* (6a) ḣ = Σ (ρ^i − r) × f^i; (6b) m r̈ = Σ f^i + m g (the paper's Eq. 6b omits g);
* (6d) β ≥ 0, β = 0 in flight and at the takeoff knot (its force would act over the
  first flight interval, :meth:`JumpSpec.pushing`); (6e) ‖f^i‖ ≤ f_max S^i, f_max = 2000 N;
* joint position limits (Table I);
* where the jump sets one (:attr:`JumpSpec.max_tilt_deg`), a bound θ on the torso's tilt
  from vertical: x² + y² ≤ sin²(θ/2) on the quaternion (cos tilt = 1 − 2(x² + y²));
* where the jump sets one (:attr:`JumpSpec.max_angular_momentum`), a bound on each component
  of the centroidal angular momentum, |h_k| ≤ L at every knot;
* where the jump asks for it (:attr:`JumpSpec.sagittal`), motion in the sagittal plane: base
  y = 0, quaternion x = z = 0 (pitch only), the left joints = the right ones (the right hip's
  yaw and roll axes are mirrored), at the knots the boundary conditions do not already fix;
* joint torques within a fraction of Table I's peak torques (the paper's "within the
  hardware capabilities"): |τ_j(q_k, q̇_k, q̈_k, f_k)| ≤ c τ_max,j with τ from the
  symbolic inverse dynamics (RNEA with the contact forces) and q̈_k = (q̇_{k+1} − q̇_k)/Δt
  (q̈_N = 0); :mod:`cdm_planner.joint_torques` recomputes them with Pinocchio;
* integration (our choice, the paper does not say): ṙ_{k+1} = ṙ_k + r̈_k Δt and
  h_{k+1} = h_k + ḣ_k Δt (explicit Euler); the configuration with the mean of the two knots'
  rates (``position_integration`` "trapezoidal", the default; "euler" uses q̇_k alone):
  base position p += ½(R_k v_k + R_{k+1} v_{k+1}) Δt, orientation quat_{k+1} =
  normalise(quat_k ⊗ [½ ω̄ Δt, 1]) with ω̄ = ½(ω_k + ω_{k+1}) (a first-order exponential map
  that keeps the quaternion unit), joints += ½(q̇_k + q̇_{k+1}) Δt.
  r itself is not integrated separately: it is F_r(q) at every knot (5b), and
  m ṙ = A(q) q̇ ties its rate to the joint motion; integrating r a second time from
  ṙ would over-determine q̇ by the O(Δt²) curvature of F_r and stalls IPOPT;
* boundary: standing still at q* at k = 0 (a chained jump, :attr:`JumpSpec.start_from`: the
  touchdown state of the jump before it); still, joints at q*, feet flat at k = N;
* targets at the takeoff knot: forward CoM velocity ṙ_x, and for an in-place jump
  the apex rise (r_z − r_z,0) + ṙ_z² / 2g.

Cost (7), with weights (the paper gives none; they make the terms comparable):
Σ_k w_f Σ_i ‖f^i‖² + w_a ‖r̈‖² + w_h ‖ḣ‖² + w_v ‖q̇‖² + w_q ‖q_j − q_j*‖² + w_R ‖quat_xyz − quat*_xyz‖²
(the posture term split into joints q_j and torso orientation; the base position is free).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from cdm_planner.jumps import JumpSpec
from cdm_planner.symbolic_model import build_symbolic_kinematics, quat_to_rotation
from kuavo_description.model import KuavoModel, interpolate_quaternions, load_kuavo

GRAVITY = 9.81

NLP_REVISION = 2
"""Bumped when the NLP's constraints change what a solution is (the library's fingerprint
includes it). 2: no contact force at the takeoff knot (:meth:`JumpSpec.pushing`)."""


@dataclass(frozen=True)
class PlannerConfig:
    """Limits, weights and solver options (Table II where it has them).

    Attributes:
        f_max: per-point contact force limit [N] (Table II).
        xi_min: minimum CoM-to-contact distance [m] (Table II).
        swing_step: D of Eq. (5d), largest move of a swing point per knot [m].
        friction: μ of the pyramids.
        torque_fraction: c of the torque limits, |τ| ≤ c τ_max (margin for the controllers' feedback).
        w_force, w_acc, w_hdot, w_qdot, w_posture: cost weights of Eq. (7); w_posture on the joints.
        w_orientation: weight of the torso-orientation part of Eq. (7)'s ‖q − q*‖² (q* is
            level), on the quaternion's vector part (≈ ½ θ). Without it tilting the whole
            robot was free while bending a joint cost, and the plans leaned the torso into the
            launch: 19° (in place), 49° (forward_1.0), 85° (forward_1.5), then swung it back
            in flight, a motion the IK and WBC (which keep the torso near level) did not
            follow. With 1000 the library's largest tilt is 8.8° in place and 17.7° at 1.0 m/s
            (10, 40, 200 left 65°, 50°, 25° pitch at 1.0 m/s).
        w_force_rate: weight of Σ_k ‖f_k − f_{k−1}‖² [1/N²] (0: off).
        max_vertical_acceleration: bound on the CoM's upward acceleration r̈_z [m/s²] (inf: off).
            Without it IPOPT puts the whole launch into one 50 ms knot (3.4 m g with straight
            legs: the CoM rises 2.5 cm while its velocity jumps to 1.2 m/s), an artefact of the
            knot spacing no whole-body controller can reproduce; 12 m/s² (total force ≤ 2.2 m g)
            makes it crouch and push over 150 ms, and land over 150 ms.
        position_integration: how q advances over a knot interval: "trapezoidal",
            q_{k+1} = q_k ⊕ ½(q̇_k + q̇_{k+1}) Δt (exact for the piecewise-constant forces and
            accelerations of Eq. 6b), or "euler", q_{k+1} = q_k ⊕ q̇_k Δt. The paper does not
            say. Explicit Euler lags a constant acceleration by ½ a Δt² per interval, 1.5 cm at
            the launch's 12 m/s² and Table II's 50 ms: the Euler plans reached their takeoff
            velocity (1.22 m/s in the in-place jump) on a 3.8 cm stroke that needs ≈ 19 m/s²,
            and the robot, pushing at the planned forces, took off at ≈ 0.8 m/s.
        max_iter, tol: IPOPT options. The cold solve of forward_2.0 takes 1054 iterations
            (its tilt bound, sagittal, 0.4 s flight; 920 without those, 500 with Euler).
        warm_max_iter: IPOPT's iteration cap from a warm start. Warm starts that work converge
            in 7–20 iterations; between the fast library entries (1.6–1.9 m/s) they did not
            converge in 500 (≈ 2 min), where a cold start converged in 144–223 (1.6, 1.75 m/s),
            so a warm start gives up early and the online planner falls back to a cold one.
    """

    f_max: float = 2000.0
    xi_min: float = 0.4
    swing_step: float = 0.15
    friction: float = 0.8
    torque_fraction: float = 0.9
    w_force: float = 1e-4
    w_acc: float = 1e-2
    w_hdot: float = 1e-2
    w_qdot: float = 1e-1
    w_posture: float = 1.0
    w_orientation: float = 1000.0
    w_force_rate: float = 0.0
    max_vertical_acceleration: float = 12.0
    position_integration: str = "trapezoidal"
    max_iter: int = 3000
    warm_max_iter: int = 100
    tol: float = 1e-8

    def __post_init__(self) -> None:
        if self.position_integration not in ("trapezoidal", "euler"):
            raise ValueError(
                f"position_integration must be 'trapezoidal' or 'euler', got {self.position_integration!r}"
            )


@dataclass
class Trajectory:
    """A solved jump: arrays over the knots k = 0 … N."""

    spec: JumpSpec
    t: np.ndarray
    q: np.ndarray  # (N+1, 17)
    v: np.ndarray  # (N+1, 16)
    r: np.ndarray
    rd: np.ndarray
    rdd: np.ndarray
    h: np.ndarray
    hd: np.ndarray
    rho: np.ndarray  # (N+1, 4, 3)
    beta: np.ndarray  # (N+1, 4, 4)
    f: np.ndarray  # (N+1, 4, 3)
    stance: np.ndarray  # (N+1,) bool
    stats: dict = field(default_factory=dict)
    multipliers: np.ndarray | None = None  # IPOPT's constraint multipliers, for warm starts


def touchdown_state(trajectory: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """(q, q̇) at the jump's touchdown knot (the first stance knot after its flight): the start
    of a jump chained to it (:attr:`JumpSpec.start_from`)."""
    k = trajectory.spec.touchdown_knot
    return trajectory.q[k].copy(), trajectory.v[k].copy()


def ground_shift(points: np.ndarray, onto: np.ndarray) -> np.ndarray:
    """The shift on the ground (3,: x, y, 0) that moves the centre of the contact points
    ``points`` (n, 3) onto the centre of ``onto`` (m, 3): a chained jump's knot-0 feet onto the
    touchdown feet of the jump before it."""
    shift = np.zeros(3)
    shift[0:2] = np.asarray(onto, dtype=float)[:, 0:2].mean(axis=0) - np.asarray(points, dtype=float)[:, 0:2].mean(
        axis=0
    )
    return shift


def chained_guess(
    template: Trajectory, spec: JumpSpec, start: tuple[np.ndarray, np.ndarray], start_feet: np.ndarray
) -> Trajectory:
    """A primal guess for a chained jump's cold solve: ``template`` (a jump from standing to a
    similar takeoff) shifted in time so that its takeoff knot is ``spec``'s, and on the ground
    so that its feet at knot 0 are centred on the start's contact points ``start_feet`` (4, 3),
    with knot 0 the start state itself.

    IPOPT's default start (standing at q* at every knot) puts the feet of every knot where the
    chained jump's start is not; this one starts the iterations from a launch and a flight.
    A template whose knots are spaced otherwise than ``spec``'s is sampled at ``spec``'s knot
    times (:func:`resample`), its takeoff at ``spec``'s takeoff.
    """
    N = spec.n_intervals
    if template.spec.dt == spec.dt:
        knots = np.clip(np.arange(N + 1) + template.spec.takeoff_knot - spec.takeoff_knot, 0, len(template.t) - 1)
        sampled = {name: getattr(template, name)[knots] for name in _KNOT_ARRAYS}
    else:
        offset = template.spec.takeoff_knot * template.spec.dt - spec.takeoff_knot * spec.dt
        sampled = resample(template, np.arange(N + 1) * spec.dt + offset)
    q0, v0 = (np.asarray(x, dtype=float) for x in start)
    shift = ground_shift(sampled["rho"][0], start_feet)
    q, v = sampled["q"].copy(), sampled["v"].copy()
    q[:, 0:3] += shift
    q[0], v[0] = q0, v0
    return Trajectory(
        spec=spec,
        t=np.arange(N + 1) * spec.dt,
        q=q,
        v=v,
        r=sampled["r"] + shift,
        rd=sampled["rd"],
        rdd=sampled["rdd"],
        h=sampled["h"],
        hd=sampled["hd"],
        rho=sampled["rho"] + shift,
        beta=sampled["beta"],
        f=sampled["f"],
        stance=spec.stance(),
    )


_KNOT_ARRAYS = ("q", "v", "r", "rd", "rdd", "h", "hd", "rho", "beta", "f")


def interpolate_knots(t: np.ndarray, knots_t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` (K, ...) given at the times ``knots_t`` (K,) at the times ``t`` (n,): linear
    per element, held at either end; the result is (n, ...)."""
    flat = values.reshape(len(knots_t), -1)
    out = np.column_stack([np.interp(t, knots_t, flat[:, j]) for j in range(flat.shape[1])])
    return out.reshape((len(t), *values.shape[1:]))


def resample(trajectory: Trajectory, times: np.ndarray) -> dict[str, np.ndarray]:
    """The knot arrays of ``trajectory`` at ``times`` [s] (its own clock, held at either end):
    linear between knots, the base quaternion slerped (kept unit). A guess on another knot
    spacing, not a solution: the samples satisfy none of the NLP's constraints exactly."""
    times = np.asarray(times, dtype=float)
    out = {name: interpolate_knots(times, trajectory.t, getattr(trajectory, name)) for name in _KNOT_ARRAYS}
    out["q"][:, 3:7] = interpolate_quaternions(times, trajectory.t, trajectory.q[:, 3:7])
    return out


def solve_chained(planner: KinodynamicPlanner, spec: JumpSpec, before: Trajectory, seed: Trajectory) -> Trajectory:
    """Cold-solve the chained jump ``spec`` from the touchdown of ``before``, seeded with ``seed``
    moved onto that touchdown's feet (:func:`chained_guess`; primal values only).

    Raises:
        PlanningFailed: IPOPT did not converge.
    """
    start = touchdown_state(before)
    guess = chained_guess(seed, spec, start, before.rho[before.spec.touchdown_knot])
    return planner.solve(spec, initial_guess=guess, start=start, cold=True)


class PlanningFailed(RuntimeError):
    """IPOPT did not converge; the message carries its status."""


def pyramid_edges(mu: float) -> np.ndarray:
    """The 4 unit edge vectors v^{ij} of a linearised friction cone (columns), Eq. (6c)."""
    edges = np.array([[mu, 0, 1], [-mu, 0, 1], [0, mu, 1], [0, -mu, 1]], dtype=float).T
    return edges / np.linalg.norm(edges, axis=0)


def quat_mul_xyzw(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (x, y, z, w) quaternions, numpy, broadcast over leading axes."""
    av, aw, bv, bw = a[..., :3], a[..., 3:], b[..., :3], b[..., 3:]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv), aw * bw - np.sum(av * bv, -1, keepdims=True)], -1)


def _quat_mul(a: ca.SX, b: ca.SX) -> ca.SX:
    """Hamilton product of (x, y, z, w) quaternions."""
    av, aw, bv, bw = a[0:3], a[3], b[0:3], b[3]
    return ca.vertcat(aw * bv + bw * av + ca.cross(av, bv), aw * bw - ca.dot(av, bv))


@dataclass
class _Problem:
    """One built NLP (a contact schedule), re-solved with new targets and initial guesses."""

    opti: ca.Opti
    variables: dict[str, ca.MX]
    cost: ca.MX
    takeoff_velocity_x: ca.MX
    apex_rise: ca.MX | None
    q_start: ca.MX
    v_start: ca.MX
    mode: str  # "cold" or "warm": the IPOPT options of its solver
    solver_ready: bool = False  # IPOPT (and CasADi's expansion of the NLP) is created on the first solve


class KinodynamicPlanner:
    """Eq. (7): the NLP is built once per contact schedule and re-solved for new targets.

    Targets (takeoff velocity, apex rise) are Opti parameters, so a warm start from a
    library entry only costs IPOPT's iterations, not a rebuild. Cold and warm starts use
    different IPOPT options, so each schedule has one NLP per mode; the first solve of
    each pays for CasADi's expansion of the NLP (``stats["solver_setup"]``, ~10 s here);
    a node does that at start-up by re-solving its library entries.
    """

    def __init__(self, config: PlannerConfig | None = None, kuavo: KuavoModel | None = None) -> None:
        self.config = config or PlannerConfig()
        self.kuavo = kuavo or load_kuavo()
        self.sym = build_symbolic_kinematics(self.kuavo)
        self.mass = self.kuavo.total_mass
        self.edges = pyramid_edges(self.config.friction)
        self._problems: dict[tuple, _Problem] = {}

    def _key(self, spec: JumpSpec, mode: str) -> tuple:
        schedule = (spec.n_intervals, spec.dt, tuple(spec.stance().tolist()), spec.takeoff_knot)
        bounds = (spec.max_tilt_deg, spec.max_angular_momentum, spec.joint_margin)
        return (*schedule, spec.apex_rise is None, *bounds, spec.sagittal, mode)

    def _problem(self, spec: JumpSpec, mode: str) -> _Problem:
        key = self._key(spec, mode)
        if key not in self._problems:
            problem = self._build(spec)
            problem.opti.solver("ipopt", {"print_time": False, "expand": True}, self._ipopt_options(mode))
            problem.mode = mode
            self._problems[key] = problem
        return self._problems[key]

    def _build(self, spec: JumpSpec) -> _Problem:
        c, kuavo, sym = self.config, self.kuavo, self.sym
        N, dt = spec.n_intervals, spec.dt
        S, pushing = spec.stance(), spec.pushing()
        nq, nv = kuavo.pin_model.nq, kuavo.pin_model.nv
        opti = ca.Opti()
        Q = opti.variable(nq, N + 1)
        V = opti.variable(nv, N + 1)
        R_ = opti.variable(3, N + 1)
        RD = opti.variable(3, N + 1)
        RDD = opti.variable(3, N + 1)
        H = opti.variable(3, N + 1)
        HD = opti.variable(3, N + 1)
        RHO = opti.variable(12, N + 1)
        B = opti.variable(16, N + 1)  # β in units of the robot's weight m g (scaling for IPOPT)
        weight = self.mass * GRAVITY
        E = ca.DM(self.edges) * weight
        q_star = kuavo.q_nominal
        joints = kuavo.pin_q_index
        g = ca.DM([0.0, 0.0, -GRAVITY])
        tau_max = ca.DM(np.asarray(kuavo.torque_limits, dtype=float))
        cost = 0
        for k in range(N + 1):
            q, v = Q[:, k], V[:, k]
            f = [E @ B[4 * i : 4 * i + 4, k] for i in range(4)]
            rho = [RHO[3 * i : 3 * i + 3, k] for i in range(4)]
            hG = sym.momentum(q, v)
            opti.subject_to(hG[0:3] == self.mass * RD[:, k])  # (5a)
            opti.subject_to(hG[3:6] == H[:, k])
            opti.subject_to(R_[:, k] == sym.com(q))  # (5b)
            opti.subject_to(ca.vec(sym.frame_positions(q).T) == RHO[:, k])  # (5c)
            torque = sum(ca.cross(rho[i] - R_[:, k], f[i]) for i in range(4))
            opti.subject_to(HD[:, k] == torque)  # (6a)
            opti.subject_to(self.mass * RDD[:, k] == sum(f) + self.mass * g)  # (6b) with gravity
            if math.isfinite(c.max_vertical_acceleration):
                opti.subject_to(RDD[2, k] <= c.max_vertical_acceleration)
            # (6d); flight and the takeoff knot: f = 0 (JumpSpec.pushing).
            opti.subject_to(opti.bounded(0.0, B[:, k], c.f_max / weight if pushing[k] else 0.0))
            for i in range(4):
                if pushing[k]:
                    opti.subject_to(ca.sumsqr(f[i]) <= c.f_max**2)  # (6e)
                if S[k] and (k == 0 or not S[k - 1]):
                    # On the ground at the start of each stance phase; (5d) keeps it there
                    # (imposing it at every stance knot too would make the equalities dependent).
                    opti.subject_to(rho[i][2] == 0.0)
                opti.subject_to(ca.sumsqr(R_[:, k] - rho[i]) >= c.xi_min**2)  # (5e)
                if k > 0:
                    prev = RHO[3 * i : 3 * i + 3, k - 1]
                    if S[k] and S[k - 1]:
                        opti.subject_to(rho[i] == prev)  # (5d) no sliding
                    else:
                        opti.subject_to(ca.sumsqr(rho[i] - prev) <= c.swing_step**2)  # (5d)
            margin = spec.joint_margin
            opti.subject_to(opti.bounded(kuavo.position_lower + margin, q[joints], kuavo.position_upper - margin))
            if spec.max_tilt_deg is not None:
                opti.subject_to(q[3] ** 2 + q[4] ** 2 <= math.sin(math.radians(spec.max_tilt_deg) / 2) ** 2)
            if spec.max_angular_momentum is not None:
                opti.subject_to(opti.bounded(-spec.max_angular_momentum, H[:, k], spec.max_angular_momentum))
            if spec.sagittal and k > 0:  # k = 0 is q* (symmetric); q̇ follows from the integration
                opti.subject_to(ca.vertcat(q[1], q[3], q[5]) == 0.0)
                if k < N:  # the joints at N are q*
                    opti.subject_to(q[joints[:5]] == q[joints[5:]])  # the right yaw and roll axes are mirrored
            qdd = (V[:, k + 1] - v) / dt if k < N else ca.DM.zeros(nv)
            tau = sym.inverse_dynamics(q, v, qdd, ca.horzcat(*f))[kuavo.pin_v_index] / tau_max
            opti.subject_to(opti.bounded(-c.torque_fraction, tau, c.torque_fraction))
            cost += c.w_force * sum(ca.sumsqr(fi) for fi in f) + c.w_acc * ca.sumsqr(RDD[:, k])
            cost += c.w_hdot * ca.sumsqr(HD[:, k]) + c.w_qdot * ca.sumsqr(v)
            cost += c.w_posture * ca.sumsqr(q[joints] - q_star[joints])
            cost += c.w_orientation * ca.sumsqr(q[3:6] - q_star[3:6])  # quaternion vector part ≈ ½ θ
            if k > 0 and c.w_force_rate > 0.0:
                cost += c.w_force_rate * weight**2 * ca.sumsqr(B[:, k] - B[:, k - 1])
            if k == N:
                break
            # Integration.
            opti.subject_to(RD[:, k + 1] == RD[:, k] + RDD[:, k] * dt)
            opti.subject_to(H[:, k + 1] == H[:, k] + HD[:, k] * dt)
            quat = q[3:7]
            v_W_base = quat_to_rotation(quat) @ v[0:3]
            omega, joint_rates = v[3:6], v[kuavo.pin_v_index]
            if c.position_integration == "trapezoidal":
                v_next = V[:, k + 1]
                v_W_base = 0.5 * (v_W_base + quat_to_rotation(Q[3:7, k + 1]) @ v_next[0:3])
                omega = 0.5 * (omega + v_next[3:6])
                joint_rates = 0.5 * (joint_rates + v_next[kuavo.pin_v_index])
            opti.subject_to(Q[0:3, k + 1] == q[0:3] + v_W_base * dt)
            dq = ca.vertcat(0.5 * omega * dt, 1.0)
            nxt = _quat_mul(quat, dq)
            opti.subject_to(Q[3:7, k + 1] == nxt / ca.norm_2(nxt))
            opti.subject_to(Q[joints, k + 1] == q[joints] + joint_rates * dt)

        # Boundary conditions: the start state (standing still at q*, or a previous jump's
        # touchdown, :meth:`solve`'s ``start``); still, joints at q*, level at the end.
        q_start, v_start = opti.parameter(nq), opti.parameter(nv)
        opti.subject_to(Q[:, 0] == q_start)
        opti.subject_to(V[:, 0] == v_start)
        opti.subject_to(V[:, N] == 0)
        opti.subject_to(Q[joints, N] == q_star[joints])
        opti.subject_to(Q[3:6, N] == q_star[3:6])  # level torso: the vector part (the norm fixes w)
        opti.subject_to(RDD[:, N] == 0)
        to = spec.takeoff_knot
        v_takeoff = opti.parameter()
        opti.subject_to(RD[0, to] == v_takeoff)
        opti.subject_to(RD[1, to] == 0.0)
        r0_z = float(np.asarray(sym.com(q_star)).ravel()[2])
        apex = None
        if spec.apex_rise is not None:
            apex = opti.parameter()
            opti.subject_to((R_[2, to] - r0_z) + RD[2, to] ** 2 / (2 * GRAVITY) == apex)
        opti.minimize(cost)
        variables = {"q": Q, "v": V, "r": R_, "rd": RD, "rdd": RDD, "h": H, "hd": HD, "rho": RHO, "beta": B}
        return _Problem(opti, variables, cost, v_takeoff, apex, q_start, v_start, mode="")

    def solve(
        self,
        spec: JumpSpec,
        initial_guess: Trajectory | None = None,
        start: tuple[np.ndarray, np.ndarray] | None = None,
        cold: bool = False,
    ) -> Trajectory:
        """Solve ``spec``; ``initial_guess`` (e.g. the nearest library entry) warm-starts IPOPT.

        ``cold``: IPOPT's cold options even with an ``initial_guess`` (its primal values only,
        no multipliers: :func:`chained_guess`).

        ``start``: the state (q, q̇) of knot 0, all four points on the ground (default: standing
        still at q*). A chained jump (:attr:`JumpSpec.start_from`) starts at the touchdown knot
        of the jump before it (:func:`touchdown_state`).

        Raises:
            PlanningFailed: IPOPT did not converge (the status is in the message).
        """
        started = time.perf_counter()
        mode = "warm" if initial_guess is not None and not cold else "cold"
        problem = self._problem(spec, mode)
        setup = not problem.solver_ready
        opti, var = problem.opti, problem.variables
        opti.set_value(problem.takeoff_velocity_x, spec.takeoff_velocity_x)
        if problem.apex_rise is not None:
            opti.set_value(problem.apex_rise, spec.apex_rise)
        q_start, v_start = start if start is not None else (self.kuavo.q_nominal, np.zeros(self.kuavo.pin_model.nv))
        opti.set_value(problem.q_start, np.asarray(q_start, dtype=float))
        opti.set_value(problem.v_start, np.asarray(v_start, dtype=float))
        self._initial_guess(opti, spec, initial_guess, var, multipliers=mode == "warm")
        N = spec.n_intervals

        try:
            sol = opti.solve()
        except RuntimeError as exc:
            stats = opti.stats()
            raise PlanningFailed(
                f"{spec.name}: IPOPT {stats.get('return_status')} after {stats.get('iter_count')} iterations"
            ) from exc
        finally:
            problem.solver_ready = True
        elapsed = time.perf_counter() - started
        stats = sol.stats()
        val = {name: np.asarray(sol.value(x)).T for name, x in var.items()}
        multipliers = np.asarray(sol.value(opti.lam_g)).ravel()
        beta = val["beta"].reshape(N + 1, 4, 4) * self.mass * GRAVITY  # back to newtons
        return Trajectory(
            spec=spec,
            t=np.arange(N + 1) * spec.dt,
            q=val["q"],
            v=val["v"],
            r=val["r"],
            rd=val["rd"],
            rdd=val["rdd"],
            h=val["h"],
            hd=val["hd"],
            rho=val["rho"].reshape(N + 1, 4, 3),
            beta=beta,
            f=np.einsum("ij,kpj->kpi", self.edges, beta),
            stance=spec.stance(),
            stats={
                "status": stats["return_status"],
                "iterations": stats["iter_count"],
                "wall_time_s": elapsed,
                "solver_setup": setup,
                "cost": float(sol.value(problem.cost)),
                "warm_started": initial_guess is not None,
            },
            multipliers=multipliers,
        )

    def _ipopt_options(self, mode: str) -> dict:
        """Cold: IPOPT's own initialisation. Warm: start from the guess's primal and dual values
        (the nearest library entry) with small bound pushes, which cuts the iterations ~10x."""
        opts = {
            "max_iter": self.config.warm_max_iter if mode == "warm" else self.config.max_iter,
            "tol": self.config.tol,
            "print_level": 0,
            "sb": "yes",
            "mu_strategy": "adaptive",
        }
        if mode == "warm":
            opts |= {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-6, "warm_start_mult_bound_push": 1e-6}
        return opts

    def _initial_guess(
        self, opti: ca.Opti, spec: JumpSpec, guess: Trajectory | None, var: dict, multipliers: bool = True
    ) -> None:
        Q, V, R_, RD, RDD, H, HD, RHO, B = (var[k] for k in ("q", "v", "r", "rd", "rdd", "h", "hd", "rho", "beta"))
        if guess is not None and guess.q.shape[0] == spec.n_intervals + 1:
            # B is in units of the weight m g, the guess's β in newtons. A warm start (with the
            # guess's multipliers) keeps setting B to the newtons, 338× too large, which IPOPT then
            # pushes inside its bounds: in B's own units warm starts from the nearest entry took
            # 6 / 19 / 8 iterations at 0.25 / 0.75 / 1.25 m/s (13 / 16 / 15 as they are) but 165 at
            # 1.75 m/s (46), past the 100-iteration warm cap; a larger bound push (1e-3) gave 155.
            beta_unit = 1.0 if multipliers else self.mass * GRAVITY
            opti.set_initial(opti.lam_g, 0.0)
            if multipliers and guess.multipliers is not None and guess.multipliers.size == opti.ng:
                opti.set_initial(opti.lam_g, guess.multipliers)
            for var, arr in (
                (Q, guess.q),
                (V, guess.v),
                (R_, guess.r),
                (RD, guess.rd),
                (RDD, guess.rdd),
                (H, guess.h),
                (HD, guess.hd),
                (RHO, guess.rho.reshape(len(guess.t), -1)),
                (B, guess.beta.reshape(len(guess.t), -1) / beta_unit),
            ):
                opti.set_initial(var, arr.T)
            return
        opti.set_initial(opti.lam_g, 0.0)
        N = spec.n_intervals
        q_star = self.kuavo.q_nominal
        com = np.asarray(self.sym.com(q_star)).ravel()
        rho = np.asarray(self.sym.frame_positions(q_star))
        pushing = spec.pushing()
        per_edge = 1.0 / 4 / 4 / self.edges[2, 0]  # weight units
        opti.set_initial(Q, np.tile(q_star, (N + 1, 1)).T)
        opti.set_initial(R_, np.tile(com, (N + 1, 1)).T)
        opti.set_initial(RHO, np.tile(rho.ravel(), (N + 1, 1)).T)
        opti.set_initial(B, np.outer(np.full(16, per_edge), pushing.astype(float)))
        for var in (V, RD, RDD, H, HD):
            opti.set_initial(var, 0.0)
