"""Sec. IV-A calibration: the stored k_ξ is the fit on the current model."""

import numpy as np
import pytest
import yaml

from kuavo_description import calibration
from kuavo_description.model import calibration_path, load_kuavo


@pytest.fixture(scope="module")
def result():
    return calibration.calibrate(load_kuavo(), n=20, seed=0)


def test_samples_span_the_paper_leg_lengths(result):
    lengths = np.sqrt(result.leg_length_sq)
    assert len(lengths) == 20
    np.testing.assert_allclose(lengths, np.linspace(0.4, 0.6, 20), atol=1e-9)
    kuavo = load_kuavo()
    for s in result.samples:
        joints = s.q[kuavo.pin_q_index]
        assert np.all(joints >= kuavo.position_lower) and np.all(joints <= kuavo.position_upper)


def test_stored_calibration_matches_a_refit(result):
    stored = yaml.safe_load(calibration_path().read_text())
    assert stored["model_sha256"] == calibration.urdf_sha256(load_kuavo()), (
        "the model changed since the last calibration: run `./kuavo calibrate`"
    )
    np.testing.assert_allclose(stored["k_xi"], result.k_xi, atol=2e-6)
    np.testing.assert_allclose(load_kuavo().k_xi, result.k_xi, atol=2e-6)


def test_x_and_y_are_linear_in_leg_length_squared(result):
    """Fig. 6: Ī_ξ,x and Ī_ξ,y grow linearly with ‖ξ‖² (affine fit R² ≥ 0.9)."""
    assert np.all(result.affine_r_squared >= 0.9), result.affine_r_squared
    assert np.all(result.affine_slope > 0)
    # Eq. (13)'s proportional form: reported, and worse than the affine fit because of
    # the intercept (see the package README); it must still explain most of the variance.
    assert np.all(result.r_squared < result.affine_r_squared)
    assert np.all(result.r_squared > 0.5), result.r_squared


def test_z_is_nearly_invariant(result):
    """Fig. 6: the axial component barely changes with leg length (CV well below the x/y spread)."""
    diag = result.I_leg_diag
    x_spread = diag[:, 0].std() / diag[:, 0].mean()
    assert result.z_coefficient_of_variation < 0.2
    assert result.k_xi[2] < result.k_xi[0] * result.leg_length_sq.min()
    assert x_spread > 0.15


def test_fit_recovers_known_coefficients():
    """Synthetic samples made with Eq. (13) give back their k_ξ exactly (R² = 1)."""
    k_true = np.array([0.51, 0.62, 0.07])
    samples = []
    for n in np.linspace(0.4, 0.6, 10):
        xi = np.array([0.0, 0.0, n])
        samples.append(calibration.CalibrationSample(q=np.zeros(17), xi=xi, I_leg=np.diag(k_true * [n * n, n * n, 1])))
    fit = calibration.fit_k_xi(samples)
    np.testing.assert_allclose(fit["k_xi"], k_true, atol=1e-12)
    np.testing.assert_allclose(fit["r_squared"], 1.0, atol=1e-12)


def test_command_writes_yaml_and_png(tmp_path, capsys):
    out_yaml, out_png = tmp_path / "cal.yaml", tmp_path / "fig6.png"
    assert calibration.main(["--write", str(out_yaml), "--plot", str(out_png)]) == 0
    assert yaml.safe_load(out_yaml.read_text())["n_samples"] == 20
    assert out_png.stat().st_size > 10_000
    assert "paper" in capsys.readouterr().out
