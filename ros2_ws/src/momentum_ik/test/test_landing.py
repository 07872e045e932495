"""Landing heuristic, Eq. (22), on hand-computed cases."""

import numpy as np
import pytest

from momentum_ik.config import LandingGains
from momentum_ik.landing import LandingController, ground_speed_matching, leg_direction

ZERO3, ZERO43 = np.zeros(3), np.zeros((4, 3))


def points(p):
    return np.tile(np.asarray(p, dtype=float), (4, 1))


def test_on_plan_the_law_returns_the_plan():
    law = LandingController()
    r = np.array([0.1, 0.0, 0.9])
    rho = np.array([[0.0, 0.1, 0.3], [0.15, 0.1, 0.3], [0.0, -0.1, 0.3], [0.15, -0.1, 0.3]])
    rhod = np.full((4, 3), 0.2)
    out = law.targets(r, np.array([0.5, 0.0, -1.0]), rho, rhod, r, np.array([0.5, 0.0, -1.0]), rho, rhod)
    np.testing.assert_allclose(out.p_W_contacts, rho, atol=1e-12)
    np.testing.assert_allclose(out.v_W_contacts, rhod, atol=1e-12)  # ṙ^est − ξ̇^mpc = ρ̇^mpc here


def test_position_feedback_by_hand():
    """r^est = r^mpc = (0, 0, 1); ρ^est = (0, 0, 0.4); ρ^mpc = (0.1, 0, 0.4); at rest.

    ξ^est = (0, 0, 0.6), ξ^mpc = (−0.1, 0, 0.6)
    ξ^des = ξ^mpc + 0.1 (ξ^mpc − ξ^est) = (−0.11, 0, 0.6),  ‖ξ^des‖ = 0.61
    θ^mpc = (0.1, 0, −0.6)/√0.37 = (0.164399, 0, −0.986394),  θ^est = (0, 0, −1)
    θ^des = θ^mpc + 0.5 (θ^mpc − θ^est) = (0.246598, 0, −0.979591),  ‖θ^des‖ = 1.010153
    ρ^des = r + 0.61 θ^des/‖θ^des‖ = (0.148914, 0, 0.408456)
    """
    law = LandingController(LandingGains(kp_xi=0.1, kd_xi=0.03, kp_theta=0.5, kd_theta=0.2))
    r = np.array([0.0, 0.0, 1.0])
    out = law.targets(r, ZERO3, points([0, 0, 0.4]), ZERO43, r, ZERO3, points([0.1, 0, 0.4]), ZERO43)
    np.testing.assert_allclose(out.p_W_contacts, points([0.148914, 0.0, 0.408456]), atol=2e-6)
    np.testing.assert_allclose(out.v_W_contacts, ZERO43, atol=1e-12)


def test_velocity_feedback_by_hand():
    """Same geometry, on plan (ρ^est = ρ^mpc = (0, 0, 0.4)), but the CoM estimate moves: ṙ^est = (0.2, 0, 0).

    ξ = (0, 0, 0.6), ξ̇^est = (0.2, 0, 0), ξ̇^mpc = 0
    ξ^des = ξ + 0.03 (0 − ξ̇^est) = (−0.006, 0, 0.6),  ‖ξ^des‖ = 0.600030
    θ = (0, 0, −1), θ̇^est = −(I − θθᵀ) ξ̇^est/0.6 = (−1/3, 0, 0), θ̇^mpc = 0
    θ^des = θ + 0.2 (0 − θ̇^est) = (0.066667, 0, −1),  ‖θ^des‖ = 1.002220
    ρ^des = r + 0.600030 θ^des/‖θ^des‖ = (0.039913, 0, 0.401299)
    ρ̇^des = ṙ^est − ξ̇^mpc = (0.2, 0, 0)
    """
    law = LandingController()
    r = np.array([0.0, 0.0, 1.0])
    out = law.targets(r, np.array([0.2, 0, 0]), points([0, 0, 0.4]), ZERO43, r, ZERO3, points([0, 0, 0.4]), ZERO43)
    np.testing.assert_allclose(out.p_W_contacts, points([0.039913, 0.0, 0.401299]), atol=2e-6)
    np.testing.assert_allclose(out.v_W_contacts, points([0.2, 0.0, 0.0]), atol=1e-12)


def test_large_corrections_are_bounded():
    """A fast-swinging estimated leg (ξ̇^est = (3, 0, 0) m/s, ‖ξ‖ = 0.6): Eq. (22) alone turns the
    target by k_d θ̇ = 1.0 (more than the direction itself); the bounds keep it within 0.2 of θ^mpc
    and the length within 0.05 m of ‖ξ^mpc‖."""
    r = np.array([0.0, 0.0, 1.0])
    rho = points([0, 0, 0.4])
    args = (r, np.array([3.0, 0, 0]), rho, ZERO43, r, ZERO3, rho, ZERO43)
    free = LandingController(LandingGains(max_direction_correction=0.0, max_length_correction=0.0)).targets(*args)
    bounded = LandingController().targets(*args)
    theta_mpc = np.array([0.0, 0.0, -1.0])

    def turn(out):
        direction = out.p_W_contacts - r
        return np.linalg.norm(direction / np.linalg.norm(direction, axis=1, keepdims=True) - theta_mpc, axis=1)

    assert turn(free).min() > 0.5  # unbounded: the target swings far off the planned direction
    assert np.all(
        (turn(bounded) > 0.19) & (turn(bounded) <= 0.2 + 1e-12)
    )  # the bound is active (0.197 after normalising)
    lengths = np.linalg.norm(bounded.p_W_contacts - r, axis=1)
    assert np.all(np.abs(lengths - 0.6) <= 0.05 + 1e-12)
    np.testing.assert_allclose(bounded.v_W_contacts, free.v_W_contacts)  # the feedforward is unchanged


def test_direction_rate_matches_finite_differences():
    rng = np.random.default_rng(0)
    xi, xid = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    eps = 1e-7
    _, rate = leg_direction(xi, xid)
    numeric = (leg_direction(xi + eps * xid, xid)[0] - leg_direction(xi - eps * xid, xid)[0]) / (2 * eps)
    np.testing.assert_allclose(rate, numeric, atol=1e-7)


def test_bad_inputs_are_rejected():
    law = LandingController()
    r = np.array([0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="finite"):
        law.targets(np.array([np.nan, 0, 1]), ZERO3, points([0, 0, 0.4]), ZERO43, r, ZERO3, points([0, 0, 0.4]), ZERO43)
    with pytest.raises(ValueError, match="shape"):
        law.targets(r, ZERO3, np.zeros((2, 3)), ZERO43, r, ZERO3, points([0, 0, 0.4]), ZERO43)
    with pytest.raises(ValueError, match="shorter"):
        law.targets(r, ZERO3, points(r), ZERO43, r, ZERO3, points([0, 0, 0.4]), ZERO43)


def test_ground_speed_matching_lands_the_feet_still_and_its_rate_is_the_shifts_derivative():
    """A flight at ṙ = (1.2, −0.3, z) m/s with Eq. (22)'s feet flying along (target rate ṙ):
    the shifted target's rate matches its finite difference, reaches zero horizontally at the
    planned touchdown and the target stops there; vertical rates and unplanned points are left."""
    T, t_td = 0.05, 0.3
    rd = np.array([1.2, -0.3, -0.8])
    base = np.array([[0.1, 0.1, 0.0], [0.2, 0.1, 0.0], [0.1, -0.1, 0.0], [0.2, -0.1, 0.0]])

    def target(t):
        p = base + t * rd  # Eq. (22) with a constant leg vector: the feet fly with the CoM
        v = np.tile(rd, (4, 1))
        dt = np.array([t_td - t] * 3 + [np.nan])  # the last point has no touchdown planned
        return ground_speed_matching(p, v, rd, dt, T)

    for t in (0.0, 0.15, 0.28, 0.2999, 0.31):
        _, v = target(t)
        h = 1e-6
        fd = (target(t + h)[0] - target(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(v, fd, atol=1e-5, err_msg=f"t={t}")
    p_td, v_td = target(t_td)
    np.testing.assert_allclose(v_td[:3, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(p_td[:3], base[:3] + t_td * rd)  # where Eq. (22) puts them at touchdown
    np.testing.assert_allclose(target(t_td + 0.02)[0][:3, :2], p_td[:3, :2])  # late: the feet wait there
    np.testing.assert_allclose(v_td[:, 2], rd[2])
    np.testing.assert_allclose(target(0.1)[0][3], base[3] + 0.1 * rd)
    p0, _ = target(0.0)  # in early flight the feet are ahead by ≈ ṙ T
    np.testing.assert_allclose(p0[:3, :2] - base[:3, :2], np.tile(rd[:2] * T * (1 - np.exp(-t_td / T)), (3, 1)))


@pytest.mark.parametrize("bad", [-0.01, float("nan"), float("inf")])
def test_a_bad_retraction_time_is_refused(bad):
    from kuavo_description.typed_config import ConfigError

    with pytest.raises(ConfigError, match="retraction_time"):
        LandingGains(retraction_time=bad)
    assert LandingGains().retraction_time == 0.0  # off by default: the paper's Eq. (22) alone
