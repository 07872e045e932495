"""The MPC's centroidal inertia: non-constant (CDM, Eq. 8-13) or constant (SRBM).

ROS-free. Both models map the leg length vector ξ = r − ρ̄ (Eq. 11, ρ̄ the centroid
of the four contact points) to the rotational CCRBI about the CoM, world-aligned:

* CDM (Eq. 12):  ^ω̄I_h(ξ) ≈ ^ω̄I_h^f + R_CL Ī_ξ R_CLᵀ, with ^ω̄I_h^f the floating-base part
  of Eq. (9) at the nominal posture q* and Ī_ξ the calibrated leg inertia in the leg frame
  (``kuavo_description/config/inertia_calibration.yaml``);
* SRBM: ^ω̄I_h = the whole CCRBI at q*, whatever the legs do.

Ī_ξ has two calibrated forms: Eq. (13), diag(k_ξ1‖ξ‖², k_ξ2‖ξ‖², k_ξ3) (R² 0.78 / 0.73 on
x / y for KUAVO), and the affine diag(a_1‖ξ‖² + b_1, a_2‖ξ‖² + b_2, k_ξ3) (R² 0.97 / 0.94).
We use the affine form by default because it fits our model's actuated CCRBI better; the
``fit`` option selects Eq. (13) as printed.

The average angular velocity is ω̄ = ^ω̄I_h⁻¹ h (Eq. 8) and the equimomental-ellipsoid
orientation L integrates it, L_[k+1] = L_[k] + ^ω̄I_h(ξ_[k])⁻¹ h_[k] Δt (Eq. 14-15; the
printed Eq. 15 leaves out Δt). Every function exists for NumPy arrays (prediction, tests)
and CasADi symbols (the MPC's NLP), computed by the same code.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from kuavo_description.centroidal_inertia import ccrbi_decomposition
from kuavo_description.model import KuavoModel, calibration_path
from kuavo_description.typed_config import ConfigError, load_yaml

MODELS = ("cdm", "srbm")
FITS = ("affine", "eq13")


@dataclass(frozen=True)
class InertiaModelConfig:
    """Which inertia the MPC predicts with.

    Attributes:
        model: "cdm" (non-constant, Eq. 12) or "srbm" (constant CCRBI at q*).
        fit: leg inertia form of the CDM: "affine" (default) or "eq13" (the paper's Eq. 13).
    """

    model: str = "cdm"
    fit: str = "affine"

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ConfigError(f"inertia model must be one of {MODELS}, got {self.model!r}")
        if self.fit not in FITS:
            raise ConfigError(f"inertia fit must be one of {FITS}, got {self.fit!r}")


def _leg_frame_rotation(xi, lib):
    """R_CL = R_x(θx) R_y(θy) with R_CL e_z = ξ/‖ξ‖ (as kuavo_description.centroidal_inertia)."""
    n = lib.sqrt(xi[0] ** 2 + xi[1] ** 2 + xi[2] ** 2)
    ux, uy, uz = xi[0] / n, xi[1] / n, xi[2] / n
    # R_x(a) R_y(b) e_z = (sin b, −sin a cos b, cos a cos b): cos b = sqrt(uy² + uz²),
    # cos a = uz / cos b, sin a = −uy / cos b; written without inverse trigonometry.
    cb = lib.sqrt(uy**2 + uz**2)
    sb = ux
    ca_, sa = uz / cb, -uy / cb
    Rx = [[1.0, 0.0, 0.0], [0.0, ca_, -sa], [0.0, sa, ca_]]
    Ry = [[cb, 0.0, sb], [0.0, 1.0, 0.0], [-sb, 0.0, cb]]
    return [[sum(Rx[i][k] * Ry[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


class CentroidalInertiaModel:
    """Rotational CCRBI from the leg length vector, CDM or SRBM (module docstring)."""

    def __init__(self, kuavo: KuavoModel, config: InertiaModelConfig | None = None) -> None:
        self.config = config or InertiaModelConfig()
        nominal = ccrbi_decomposition(kuavo.pin_model, kuavo.create_pin_data(), kuavo.q_nominal)
        self.I_floating = nominal.I_floating
        self.I_nominal = nominal.I_total
        raw = load_yaml(calibration_path().read_text())
        k_xi = np.asarray(raw["k_xi"], dtype=float)
        if self.config.fit == "eq13":
            self.slope, self.intercept = k_xi[:2], np.zeros(2)
        else:
            self.slope = np.asarray(raw["affine"]["slope"], dtype=float)
            self.intercept = np.asarray(raw["affine"]["intercept"], dtype=float)
        self.k_z = float(k_xi[2])

    @property
    def is_constant(self) -> bool:
        return self.config.model == "srbm"

    def _inertia(self, xi, lib, const):
        if self.is_constant:
            return const(self.I_nominal)
        n2 = xi[0] ** 2 + xi[1] ** 2 + xi[2] ** 2
        diag = [self.slope[0] * n2 + self.intercept[0], self.slope[1] * n2 + self.intercept[1], self.k_z]
        R = _leg_frame_rotation(xi, lib)
        leg = [[sum(R[i][k] * diag[k] * R[j][k] for k in range(3)) for j in range(3)] for i in range(3)]
        return const(self.I_floating) + _matrix(leg, lib)

    def inertia(self, p_com_minus_contacts: np.ndarray) -> np.ndarray:
        """^ω̄I_h(ξ) [kg·m²] for ξ = r − ρ̄ [m] (Eq. 12; constant for SRBM)."""
        xi = np.asarray(p_com_minus_contacts, dtype=float)
        if not self.is_constant and (xi.shape != (3,) or not np.isfinite(xi).all() or xi @ xi <= 0):
            raise ValueError(f"leg length vector must be 3 finite values, not all zero; got {xi}")
        return self._inertia(xi, np, np.array)

    def inertia_symbolic(self, xi: ca.SX | ca.MX) -> ca.SX | ca.MX:
        """The same as :meth:`inertia` as a CasADi expression."""
        return self._inertia(xi, ca, ca.DM)

    def average_angular_velocity(self, xi: np.ndarray, h: np.ndarray) -> np.ndarray:
        """Eq. (8): ω̄ = ^ω̄I_h(ξ)⁻¹ h [rad/s]."""
        return np.linalg.solve(self.inertia(xi), np.asarray(h, dtype=float))

    def integrate_orientation(self, L0: np.ndarray, xi: np.ndarray, h: np.ndarray, dt: float) -> np.ndarray:
        """Eq. (15): L_[k] for k = 0 … K from per-step ξ_[k], h_[k] (K × 3 each) [rad]."""
        L = [np.asarray(L0, dtype=float)]
        for xi_k, h_k in zip(np.asarray(xi), np.asarray(h), strict=True):
            L.append(L[-1] + self.average_angular_velocity(xi_k, h_k) * dt)
        return np.array(L)


def _matrix(rows, lib):
    if lib is np:
        return np.array(rows, dtype=float)
    return ca.vertcat(*[ca.horzcat(*row) for row in rows])
