"""Calibration of k_ξ (paper Sec. IV-A, Fig. 6): fit Eq. (12)-(13) to Eq. (9).

ROS-free. Samples ``n`` configurations whose leg length ‖ξ‖ (Eq. 11, CoM minus
the centroid of the four contact points) spans [0.4, 0.6] m, computes the
actuated CCRBI ^ω̄I_h^a(q) with Pinocchio as ground truth, rotates it into the
leg frame (z along ξ) to get Ī_ξ, and fits by least squares

    Ī_ξ,xx = k_ξ1 ‖ξ‖²,   Ī_ξ,yy = k_ξ2 ‖ξ‖²,   Ī_ξ,zz = k_ξ3,

i.e. exactly the form of Eq. (13) (lines through the origin for x and y, a
constant for z). R² is the centred coefficient of determination of the x and y
fits; for z, whose model is a constant, the coefficient of variation is reported.

Fig. 6 calls the x/y relation "linear"; on this model the data lie on a line
with a clear intercept (the hip housings and the top of the thighs sit close to
the CoM and keep their inertia when the leg shortens), so an affine fit
Ī_ξ,xx = a‖ξ‖² + b is reported and stored beside the Eq. (13) one.

Run ``./kuavo calibrate`` to refit, store ``config/inertia_calibration.yaml``
and write the Fig. 6-style plot.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml
from scipy.optimize import brentq

from kuavo_description.centroidal_inertia import ccrbi_decomposition, leg_frame_rotation
from kuavo_description.model import KuavoModel, load_kuavo

PAPER_K_XI = (0.51, 0.62, 0.07)
"""Table II's k_ξ for the authors' KUAVO model."""


@dataclass(frozen=True)
class CalibrationSample:
    q: np.ndarray  # Pinocchio configuration (17,)
    xi: np.ndarray  # leg length vector ξ = r − ρ̄ [m]
    I_leg: np.ndarray  # Ī_ξ: actuated CCRBI in the leg frame [kg·m²]


@dataclass(frozen=True)
class CalibrationResult:
    k_xi: np.ndarray  # (3,) Eq. (13) form
    r_squared: np.ndarray  # (2,) x, y, Eq. (13) form
    z_coefficient_of_variation: float
    affine_slope: np.ndarray  # (2,) a of Ī = a‖ξ‖² + b for x, y [kg]
    affine_intercept: np.ndarray  # (2,) b [kg·m²]
    affine_r_squared: np.ndarray  # (2,)
    samples: list[CalibrationSample]
    seed: int

    @property
    def leg_length_sq(self) -> np.ndarray:
        return np.array([s.xi @ s.xi for s in self.samples])

    @property
    def I_leg_diag(self) -> np.ndarray:
        return np.array([np.diag(s.I_leg) for s in self.samples])


def leg_length_vector(kuavo: KuavoModel, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """ξ = r − ρ̄ (Eq. 11) with ρ̄ the centroid of the N_c = 4 contact points [m]."""
    pin.framesForwardKinematics(kuavo.pin_model, data, q)
    rho = np.mean([data.oMf[i].translation for i in kuavo.contact_frame_ids], axis=0)
    r = pin.centerOfMass(kuavo.pin_model, data, q, False)
    return r - rho


def _symmetric_pose(kuavo: KuavoModel, knee: float, lean: float, abduction: float) -> np.ndarray:
    """Both legs alike: knee angle, hip pitch = −knee/2 + lean, flat feet."""
    q = kuavo.q_nominal.copy()
    q[0:3] = 0.0
    q[3:7] = (0.0, 0.0, 0.0, 1.0)
    hip_pitch = -0.5 * knee + lean
    values = {
        "hip_yaw": 0.0,
        "hip_roll": abduction,
        "hip_pitch": hip_pitch,
        "knee_pitch": knee,
        "ankle_pitch": -(hip_pitch + knee),
    }
    for idx, name in zip(kuavo.pin_q_index, kuavo.joint_names, strict=True):
        q[idx] = values[name[2:]]
    return q


def sample_configurations(
    kuavo: KuavoModel, n: int = 20, lo: float = 0.4, hi: float = 0.6, seed: int = 0
) -> list[CalibrationSample]:
    """``n`` configurations with ‖ξ‖ evenly spaced in [lo, hi] m.

    Each has a seeded random lean (hip pitch offset in [−0.2, 0.6] rad, the
    forward side being the tuck of a jump) and hip abduction (0 to 0.1 rad), so
    ξ is not always vertical; the knee angle is solved so that ‖ξ‖ hits its
    target exactly. A lean that cannot reach the target within the knee range is
    redrawn.
    """
    rng = np.random.default_rng(seed)
    data = kuavo.create_pin_data()
    knee_lo = kuavo.position_lower[kuavo.joint_names.index("l_knee_pitch")]
    samples = []
    for target in np.linspace(lo, hi, n):

        def residual(knee: float, lean: float, abduction: float, target: float = target) -> float:
            q = _symmetric_pose(kuavo, knee, lean, abduction)
            return float(np.linalg.norm(leg_length_vector(kuavo, data, q)) - target)

        for _ in range(100):  # redraw the posture until the knee range brackets the target
            lean, abduction = rng.uniform(-0.2, 0.6), rng.uniform(0.0, 0.1)
            if residual(knee_lo, lean, abduction) < 0.0 < residual(0.0, lean, abduction):
                break
        else:
            raise ValueError(f"no posture of the family reaches leg length {target:.3f} m")
        knee = brentq(residual, knee_lo, 0.0, args=(lean, abduction), xtol=1e-12)
        q = _symmetric_pose(kuavo, knee, lean, abduction)
        xi = leg_length_vector(kuavo, data, q)
        decomposition = ccrbi_decomposition(kuavo.pin_model, data, q)
        R_CL = leg_frame_rotation(xi)
        samples.append(CalibrationSample(q=q, xi=xi, I_leg=R_CL.T @ decomposition.I_actuated @ R_CL))
    return samples


def _r_squared(y: np.ndarray, prediction: np.ndarray) -> float:
    residual = y - prediction
    return 1.0 - float(residual @ residual) / float(((y - y.mean()) ** 2).sum())


def fit_k_xi(samples: list[CalibrationSample]) -> dict[str, np.ndarray | float]:
    """Least-squares fits of Ī_ξ against ‖ξ‖²: Eq. (13) form and affine (x, y)."""
    s = np.array([x.xi @ x.xi for x in samples])
    diag = np.array([np.diag(x.I_leg) for x in samples])
    k = np.zeros(3)
    r2 = np.zeros(2)
    slope, intercept, affine_r2 = np.zeros(2), np.zeros(2), np.zeros(2)
    design = np.column_stack([s, np.ones_like(s)])
    for axis in (0, 1):
        y = diag[:, axis]
        k[axis] = float(s @ y / (s @ s))
        r2[axis] = _r_squared(y, k[axis] * s)
        (slope[axis], intercept[axis]), *_ = np.linalg.lstsq(design, y, rcond=None)
        affine_r2[axis] = _r_squared(y, design @ (slope[axis], intercept[axis]))
    k[2] = float(diag[:, 2].mean())
    return {
        "k_xi": k,
        "r_squared": r2,
        "z_coefficient_of_variation": float(diag[:, 2].std() / abs(k[2])),
        "affine_slope": slope,
        "affine_intercept": intercept,
        "affine_r_squared": affine_r2,
    }


def calibrate(kuavo: KuavoModel | None = None, n: int = 20, seed: int = 0) -> CalibrationResult:
    kuavo = kuavo or load_kuavo()
    samples = sample_configurations(kuavo, n=n, seed=seed)
    return CalibrationResult(samples=samples, seed=seed, **fit_k_xi(samples))


def urdf_sha256(kuavo: KuavoModel) -> str:
    return hashlib.sha256(kuavo.urdf_path.read_bytes()).hexdigest()


def calibration_yaml(result: CalibrationResult, kuavo: KuavoModel) -> str:
    doc = {
        "k_xi": [round(float(x), 6) for x in result.k_xi],
        "r_squared": {"x": round(float(result.r_squared[0]), 6), "y": round(float(result.r_squared[1]), 6)},
        "z_coefficient_of_variation": round(result.z_coefficient_of_variation, 6),
        "affine": {
            "slope": [round(float(x), 6) for x in result.affine_slope],
            "intercept": [round(float(x), 6) for x in result.affine_intercept],
            "r_squared": {
                "x": round(float(result.affine_r_squared[0]), 6),
                "y": round(float(result.affine_r_squared[1]), 6),
            },
        },
        "n_samples": len(result.samples),
        "leg_length_range_m": [0.4, 0.6],
        "seed": result.seed,
        "paper_k_xi": list(PAPER_K_XI),
        "model_sha256": urdf_sha256(kuavo),
    }
    header = "# k_xi of Eq. (13), fitted by `./kuavo calibrate` (kuavo_description/calibration.py). Do not edit.\n"
    return header + yaml.safe_dump(doc, sort_keys=False)


def plot(result: CalibrationResult, path: Path) -> None:
    """Fig. 6 style: the three diagonal entries of Ī_ξ against ‖ξ‖², with the fits."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result.leg_length_sq
    diag = result.I_leg_diag
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), constrained_layout=True)
    grid = np.linspace(0.0, s.max() * 1.05, 50)
    labels = ("x", "y", "z")
    for axis, ax in enumerate(axes):
        ax.plot(s, diag[:, axis], "o", ms=4, label="Pinocchio, Eq. (9)")
        if axis < 2:
            ax.plot(
                grid,
                result.k_xi[axis] * grid,
                "-",
                label=f"Eq. (13): k={result.k_xi[axis]:.3f}, R²={result.r_squared[axis]:.3f}",
            )
            a, b = result.affine_slope[axis], result.affine_intercept[axis]
            ax.plot(
                grid, a * grid + b, "--", label=f"affine: {a:.3f}‖ξ‖²+{b:.3f}, R²={result.affine_r_squared[axis]:.3f}"
            )
        else:
            ax.axhline(
                result.k_xi[2], color="C1", label=f"k={result.k_xi[2]:.4f}, CV={result.z_coefficient_of_variation:.3f}"
            )
        ax.set_xlabel("‖ξ‖² [m²]")
        ax.set_ylabel(f"Ī_ξ,{labels[axis]} [kg·m²]")
        ax.set_xlim(0.14, s.max() * 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"k_ξ calibration (Sec. IV-A, Fig. 6): {len(s)} configurations, ‖ξ‖ ∈ [0.4, 0.6] m")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="kuavo calibrate", description="Fit k_xi of Eq. (13) (Sec. IV-A).")
    parser.add_argument("--samples", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plot", type=Path, default=Path("docs/img/calibration_fig6.png"))
    parser.add_argument(
        "--write",
        type=Path,
        default=Path(__file__).resolve().parents[1] / "config" / "inertia_calibration.yaml",
        help="where to store k_xi (default: the package's config)",
    )
    parser.add_argument("--dry-run", action="store_true", help="print only, store nothing")
    args = parser.parse_args(argv)
    kuavo = load_kuavo()
    result = calibrate(kuavo, n=args.samples, seed=args.seed)
    print(f"{'axis':<5}{'k_xi (ours)':>12}{'paper':>7}{'R^2':>9}  {'affine a|b|R^2':>22}")
    for axis, name in enumerate("xyz"):
        if axis < 2:
            fit = f"{result.r_squared[axis]:.4f}"
            affine = (
                f"{result.affine_slope[axis]:.3f} | {result.affine_intercept[axis]:.3f} | "
                f"{result.affine_r_squared[axis]:.3f}"
            )
        else:
            fit, affine = f"CV {result.z_coefficient_of_variation:.3f}", "-"
        print(f"{name:<5}{result.k_xi[axis]:>12.4f}{PAPER_K_XI[axis]:>7.2f}{fit:>9}  {affine:>22}")
    if not args.dry_run:
        args.write.parent.mkdir(parents=True, exist_ok=True)
        args.write.write_text(calibration_yaml(result, kuavo))
        plot(result, args.plot)
        print(f"wrote {args.write}\nwrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
