"""The real-time MPC problem of Eq. (16)-(17): configuration, initial state, reference, solution.

ROS-free. One problem, two solvers (the IPOPT reference and the fast solver) that must
agree on it. Knots k = 0 … N, N = 100, Δt = 10 ms (Table II).

Per knot (Eq. 16): r, ṙ, L, h, ρ (4 contact points) are the state x_k ∈ R²⁴; β (16 pyramid
coefficients) and the contact-point steps Δρ (12) are the inputs u_k ∈ R²⁸ (k < N);
f^i = Σ_j β^{ij} v^{ij} (6c), r̈ = Σ f / m + g (6b) and ḣ = Σ (ρ^i − r) × f^i (6a) are
functions of them. Dynamics (explicit Euler, as the planner):

    r_{k+1} = r_k + ṙ_k Δt,   ṙ_{k+1} = ṙ_k + r̈_k Δt,   h_{k+1} = h_k + ḣ_k Δt,
    L_{k+1} = L_k + ^ω̄I_h(r_k − ρ̄_k)⁻¹ h_k Δt   (Eq. 15, CDM or SRBM inertia),
    ρ_{k+1} = ρ_k + Δρ_k.

Constraints, as simple bounds on u where the paper's form allows it:

* (6d) 0 ≤ β; β^i = 0 when point i is not in contact at k (schedule from the reference);
* (6e) ‖f^i‖ ≤ f_max as β^{ij} ≤ f_max / 4 (sufficient: ‖Σ_j β^{ij} v^{ij}‖ ≤ Σ_j β^{ij}
  for unit edges; a linear, conservative form of the ball);
* (5d) Δρ^i = 0 while point i stays in contact; |Δρ^i|_∞ ≤ D otherwise;
* (5d) ρ_z = 0 in contact and (5e) ‖r − ρ^i‖ ≥ ξ_min as stiff penalties (weights
  ``w_ground``, ``w_xi``), so that both solvers see exactly the same problem (the fast
  solver handles bounds on inputs only); the tests check the violations stay below 1 mm.

Cost (17) plus the tracking terms the paper leaves implicit (see :class:`MpcConfig`):

    Σ_k w_f Σ_i ‖f^i‖² + w_a ‖r̈‖² + w_ḣ ‖ḣ‖²                            (Eq. 17)
      + w_β ‖β‖² + w_Δρ ‖Δρ‖²                                          (regularisation)
      + w_r ‖r − r_ref‖² + w_ṙ ‖ṙ − ṙ_ref‖² + w_h ‖h − h_ref‖² + w_ρ ‖ρ − ρ_ref‖²
      + w_L ‖L_N − L*_N‖²                                                  (Eq. 17, terminal)

Without tracking the optimum of Eq. (17) is not to jump at all (least force, least
acceleration), so the MPC follows the planner's CoM, momentum and contact points and the
terminal orientation L*_N (upright, the planned heading).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import nnls  # at import, not in the first launch's solve: it takes ≈ 1 s

from cdm_mpc.inertia_model import InertiaModelConfig
from kuavo_description.typed_config import ConfigError

GRAVITY = 9.81
N_POINTS = 4
N_EDGES = 4
NX = 24  # r, ṙ, h, L, ρ (4 × 3)
NU = 28  # β (16), Δρ (12)
SLICE_R, SLICE_RD, SLICE_H, SLICE_L, SLICE_RHO = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 24)
SLICE_BETA, SLICE_STEP = slice(0, 16), slice(16, 28)


class MpcInputError(ValueError):
    """A state or reference the MPC cannot use (non-finite, wrong size, empty); the message says which."""


@dataclass(frozen=True)
class MpcConfig:
    """Table II values, limits and the cost weights (units make the terms comparable).

    Attributes:
        knots: N, intervals over the horizon (Table II: 100).
        dt: knot spacing [s] (Table II: 10 ms).
        f_max: per-point force limit [N] (Table II).
        xi_min: minimum CoM-to-contact distance [m] (Table II).
        swing_step: D, largest move of a swing point per knot and axis [m] (3 m/s).
        friction: μ of the pyramids.
        inertia: CDM or SRBM, and the leg-inertia fit.
        w_force, w_acc, w_hdot: Eq. (17) weights [1/N², s⁴/m², 1/(N·m)²].
        w_beta: ‖β‖² [1/N²]: picks one β of the four-edge pyramid's one-dimensional null space per
            point (f = Σ β v does not fix β), which makes the solution unique and the QPs well posed.
        w_step: ‖Δρ‖² [1/m²]: smooth swing motion.
        w_com, w_com_velocity, w_momentum, w_contact: tracking weights of r, ṙ, h, ρ.
        w_orientation: terminal ‖L_N − L*_N‖² weight [1/rad²].
        w_ground: penalty of ρ_z² for points in contact [1/m²].
        w_xi: penalty of max(0, ξ_min² − ‖r − ρ‖²)² [1/m⁴].
    """

    knots: int = 100
    dt: float = 0.01
    f_max: float = 2000.0
    xi_min: float = 0.4
    swing_step: float = 0.03
    friction: float = 0.8
    inertia: InertiaModelConfig = field(default_factory=InertiaModelConfig)
    w_force: float = 1e-6
    w_acc: float = 1e-4
    w_hdot: float = 1e-4
    w_beta: float = 1e-6
    w_step: float = 1.0
    w_com: float = 100.0
    w_com_velocity: float = 1.0
    w_momentum: float = 1.0
    w_contact: float = 100.0
    w_orientation: float = 10.0
    w_ground: float = 1e5
    w_xi: float = 1e5

    def __post_init__(self) -> None:
        if self.knots < 2 or not 0.0 < self.dt <= 0.1:
            raise ConfigError(f"knots ≥ 2 and 0 < dt ≤ 0.1 s required, got {self.knots}, {self.dt}")
        weights = [v for k, v in self.__dict__.items() if k.startswith("w_")]
        if not all(np.isfinite(weights)) or min(weights) < 0:
            raise ConfigError("MPC weights must be finite and non-negative")
        for name in ("f_max", "xi_min", "swing_step"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"{name} must be finite and positive, got {value}")


@dataclass(frozen=True)
class MpcState:
    """x_0 from the state estimator (world frame).

    Attributes:
        r, rd: CoM position [m] and velocity [m/s].
        h: centroidal angular momentum [N·m·s].
        L: equimomental-ellipsoid orientation (Eq. 14) [rad]; small-angle torso orientation.
        rho: the four contact points (4, 3) [m], as ``kuavo.contact_frames``.
    """

    r: np.ndarray
    rd: np.ndarray
    h: np.ndarray
    L: np.ndarray
    rho: np.ndarray

    def vector(self) -> np.ndarray:
        x = np.concatenate(
            [np.ravel(self.r), np.ravel(self.rd), np.ravel(self.h), np.ravel(self.L), np.ravel(self.rho)]
        )
        if x.shape != (NX,):
            raise MpcInputError(f"initial state has {x.size} values, expected {NX} (r, ṙ, h, L: 3 each; ρ: 4 × 3)")
        if not np.isfinite(x).all():
            raise MpcInputError("non-finite initial state")
        return x


@dataclass(frozen=True)
class MpcReference:
    """What the MPC tracks over its horizon, knots k = 0 … N.

    Attributes:
        r, rd, h: CoM position, velocity, angular momentum (N+1, 3).
        rho: contact points (N+1, 4, 3).
        contact: contact schedule (N+1, 4) bool.
        L_final: L*_N [rad].
        L: the orientation along the horizon implied by the plan (N+1, 3), for review only.
        f: the plan's contact forces (N+1, 4, 3) [N]: an initial guess for the solvers, not tracked.
        quat_WB: the plan's torso orientation (x, y, z, w) at the knots (N+1, 4), not tracked:
            the MPC's state has no torso, and /mpc/plan passes it on to the IK (Eq. 21's R*
            where ``CmikConfig.torso_nominal`` is "planned").
    """

    r: np.ndarray
    rd: np.ndarray
    h: np.ndarray
    rho: np.ndarray
    contact: np.ndarray
    L_final: np.ndarray
    L: np.ndarray | None = None
    f: np.ndarray | None = None
    quat_WB: np.ndarray | None = None

    def validate(self, knots: int) -> None:
        shapes = {
            "r": (knots + 1, 3),
            "rd": (knots + 1, 3),
            "h": (knots + 1, 3),
            "rho": (knots + 1, 4, 3),
            "contact": (knots + 1, 4),
            "L_final": (3,),
        }
        if self.quat_WB is not None:
            shapes["quat_WB"] = (knots + 1, 4)
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name))
            if value.size == 0:
                raise MpcInputError(f"empty reference ({name})")
            if value.shape != shape:
                raise MpcInputError(f"reference {name} has shape {value.shape}, expected {shape}")
            if not np.isfinite(value.astype(float)).all():
                raise MpcInputError(f"non-finite reference {name}")


@dataclass
class MpcSolution:
    """An MPC solution over the knots (states 0 … N, inputs 0 … N−1)."""

    x: np.ndarray  # (N+1, 24)
    u: np.ndarray  # (N, 28)
    cost: float
    stats: dict

    def shifted(self) -> MpcSolution:
        """The warm start of the next tick: one knot later, the last knot held."""
        return MpcSolution(
            x=np.vstack([self.x[1:], self.x[-1:]]),
            u=np.vstack([self.u[1:], self.u[-1:]]),
            cost=float("nan"),
            stats={**self.stats, "shifted": True},
        )

    @property
    def r(self) -> np.ndarray:
        return self.x[:, SLICE_R]

    @property
    def rd(self) -> np.ndarray:
        return self.x[:, SLICE_RD]

    @property
    def h(self) -> np.ndarray:
        return self.x[:, SLICE_H]

    @property
    def L(self) -> np.ndarray:
        return self.x[:, SLICE_L]

    @property
    def rho(self) -> np.ndarray:
        return self.x[:, SLICE_RHO].reshape(-1, 4, 3)

    @property
    def beta(self) -> np.ndarray:
        return self.u[:, SLICE_BETA].reshape(-1, 4, 4)


INTERIOR = 1.0  # [N] margin of an initial β from its bound


def initial_inputs(reference: MpcReference, edges: np.ndarray, mass: float) -> np.ndarray:
    """u_0 … u_{N−1} to start a solver from: the reference forces as pyramid coefficients
    (non-negative least squares per point), else the weight shared by the points in contact."""
    contact = np.asarray(reference.contact, dtype=bool)
    n = contact.shape[0] - 1
    u = np.zeros((n, NU))
    if reference.f is not None:
        for k in range(n):
            for i in np.flatnonzero(contact[k]):
                # Strictly inside β ≥ 0 (by 1 N): a start on the bound stalls the box-QPs.
                u[k, 4 * i : 4 * i + 4] = nnls(edges, reference.f[k, i])[0] + INTERIOR
        return u
    share = mass * GRAVITY / np.maximum(contact[:n].sum(axis=1), 1)
    per_edge = share / N_EDGES / edges[2, 0]
    for i in range(N_POINTS):
        u[:, 4 * i : 4 * i + 4] = (per_edge * contact[:n, i])[:, None]
    return u


def input_bounds(config: MpcConfig, contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of u_k, k = 0 … N−1, from the contact schedule (N+1, 4)."""
    contact = np.asarray(contact, dtype=bool)
    n = contact.shape[0] - 1
    lower, upper = np.zeros((n, NU)), np.zeros((n, NU))
    beta_max = config.f_max / N_EDGES
    for i in range(N_POINTS):
        upper[:, 4 * i : 4 * i + 4] = np.where(contact[:n, i], beta_max, 0.0)[:, None]
        moving = ~(contact[:n, i] & contact[1:, i])
        step = np.where(moving, config.swing_step, 0.0)[:, None]
        lower[:, 16 + 3 * i : 19 + 3 * i] = -step
        upper[:, 16 + 3 * i : 19 + 3 * i] = step
    return lower, upper
