"""Odometry motion model: zero-noise geometry, fixed-seed statistics (Thrun Table 5.6), reversing.

The statistics tests move 200,000 copies of one pose with fixed-seed normal draws, recover each
sample's (rot1, trans, rot2) from its end pose, and compare the sample mean and variance with
the odometry and with Table 5.6's variances, where the rotation terms use
min(|rot|, pi - |rot|) (AMCL's fix so that driving backwards is not a half turn).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.geometry import compose_delta, odometry_delta, wrap_angle
from mcl.motion.odometry import OdometryMotionParams, sample_odometry_motion

N_SAMPLES = 200_000


def wrap(a: np.ndarray | float) -> np.ndarray:
    """Return angles wrapped to [-pi, pi) (NumPy, for the test's own arithmetic)."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def odom_pose_after(prev: np.ndarray, rot1: float, trans: float, rot2: float) -> np.ndarray:
    """Return the odometry pose reached from ``prev`` by rot1, then trans, then rot2."""
    h = prev[2] + rot1
    return np.array([prev[0] + trans * math.cos(h), prev[1] + trans * math.sin(h), wrap(h + rot2)])


def test_wrap_angle() -> None:
    assert wrap_angle(0.0) == 0.0
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(3 * math.pi + 0.1) == pytest.approx(-math.pi + 0.1)
    assert wrap_angle(-0.1 - 4 * math.pi) == pytest.approx(-0.1)


@pytest.mark.parametrize(
    ("rot1", "trans", "rot2"),
    [(0.3, 0.5, -0.2), (-1.2, 2.0, 0.7), (0.0, 1.0, 0.0), (2.9, 0.4, -2.8)],
)
def test_odometry_delta_round_trip(rot1: float, trans: float, rot2: float) -> None:
    prev = np.array([1.0, -2.0, 0.4])
    cur = odom_pose_after(prev, rot1, trans, rot2)
    r1, t, r2 = odometry_delta(prev, cur)
    assert (r1, t, r2) == pytest.approx((rot1, trans, rot2), abs=1e-12)


def test_odometry_delta_pure_rotation_has_no_bearing() -> None:
    prev = np.array([3.0, 4.0, 0.2])
    cur = np.array([3.0 + 1e-4, 4.0 - 1e-4, 1.0])  # 0.14 mm: below the 1 mm bearing threshold
    r1, t, r2 = odometry_delta(prev, cur)
    assert r1 == 0.0 and t == pytest.approx(math.hypot(1e-4, 1e-4)) and r2 == pytest.approx(0.8)


def test_compose_delta_hand_values() -> None:
    # Odometry: 1 m straight ahead along heading 0.5; the particle faces +y: it moves 1 m in +y.
    prev = np.array([1.0, 2.0, 0.5])
    cur = np.array([1.0 + math.cos(0.5), 2.0 + math.sin(0.5), 0.5])
    out = compose_delta(np.array([0.0, 0.0, math.pi / 2]), prev, cur)
    np.testing.assert_allclose(out, [0.0, 1.0, math.pi / 2], atol=1e-12)
    # Turn left 90 deg in place, then 2 m forward: from (5, 5, 0) to (5, 7, pi/2).
    prev = np.array([0.0, 0.0, 0.0])
    cur = np.array([0.0, 2.0, math.pi / 2])
    out = compose_delta(np.array([5.0, 5.0, 0.0]), prev, cur)
    np.testing.assert_allclose(out, [5.0, 7.0, math.pi / 2], atol=1e-12)


@pytest.mark.parametrize(
    ("rot1", "trans", "rot2"),
    [(0.3, 0.5, -0.2), (-2.5, 1.5, 3.0), (0.0, 0.0, 0.4), (3.1, 0.2, 0.0)],
)
def test_zero_noise_moves_exactly_per_compose_delta(rot1: float, trans: float, rot2: float) -> None:
    rng = np.random.default_rng(7)
    n = 1000
    x, y = rng.uniform(-10, 10, n), rng.uniform(-10, 10, n)
    theta = rng.uniform(-math.pi, math.pi, n)
    prev = np.array([0.3, -0.7, 1.1])
    cur = odom_pose_after(prev, rot1, trans, rot2)
    noise = rng.standard_normal((n, 3))  # ignored with zero alphas
    nx, ny, nt = sample_odometry_motion(x, y, theta, prev, cur, np.zeros(4), noise)
    want = np.array([compose_delta(np.array([x[i], y[i], theta[i]]), prev, cur) for i in range(n)])
    np.testing.assert_allclose(nx, want[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ny, want[:, 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(wrap(nt - want[:, 2]), 0.0, atol=1e-12)
    assert nt.min() >= -math.pi and nt.max() < math.pi


def recovered_deltas(
    start: np.ndarray, nx: np.ndarray, ny: np.ndarray, nt: np.ndarray, rot1: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return each sample's (rot1, trans, rot2) from its end pose (rot1 unwrapped near rot1)."""
    dx, dy = nx - start[0], ny - start[1]
    h_trans = np.hypot(dx, dy)
    h_rot1 = rot1 + wrap(np.arctan2(dy, dx) - start[2] - rot1)
    h_rot2 = wrap(nt - start[2] - h_rot1)
    return h_rot1, h_trans, h_rot2


def _min_turn(a: float) -> float:
    a = abs(float(wrap(a)))
    return min(a, math.pi - a)


# (rot1, trans, rot2): forward with turns, a sharp turn (rot1 near pi: the min-turn rule).
STAT_CASES = [(0.3, 0.5, -0.2), (-0.9, 1.2, 0.4), (2.8, 0.6, -0.3)]
ALPHAS = [(0.05, 0.02, 0.01, 0.005), (0.2, 0.05, 0.004, 0.02)]


@pytest.mark.parametrize("alphas", ALPHAS)
@pytest.mark.parametrize(("rot1", "trans", "rot2"), STAT_CASES)
def test_sample_mean_and_variance_match_table_5_6(
    alphas: tuple[float, float, float, float], rot1: float, trans: float, rot2: float
) -> None:
    a1, a2, a3, a4 = alphas
    start = np.array([4.0, -3.0, 0.7])
    prev = np.array([10.0, 20.0, -2.0])
    cur = odom_pose_after(prev, rot1, trans, rot2)
    rng = np.random.default_rng(2024)
    noise = rng.standard_normal((N_SAMPLES, 3))
    ones = np.ones(N_SAMPLES)
    nx, ny, nt = sample_odometry_motion(
        start[0] * ones, start[1] * ones, start[2] * ones, prev, cur, np.array(alphas), noise
    )
    r1s, ts, r2s = recovered_deltas(start, nx, ny, nt, rot1)
    m1, m2 = _min_turn(rot1), _min_turn(rot2)
    var = {
        "rot1": a1 * m1**2 + a2 * trans**2,
        "trans": a3 * trans**2 + a4 * (m1**2 + m2**2),
        "rot2": a1 * m2**2 + a2 * trans**2,
    }
    # trans_hat must stay positive for the recovery to hold (true by > 6 sigma here).
    assert math.sqrt(var["trans"]) * 6 < trans
    for name, sample, want_mean in (("rot1", r1s, rot1), ("trans", ts, trans), ("rot2", r2s, rot2)):
        sd = math.sqrt(var[name])
        # Mean: within 5 standard errors. Variance: relative std of a sample variance is
        # sqrt(2 / (n - 1)) = 0.32 % at 200k; allow 5 of them.
        assert float(np.mean(sample)) == pytest.approx(want_mean, abs=5 * sd / math.sqrt(N_SAMPLES))
        rel = 5 * math.sqrt(2.0 / (N_SAMPLES - 1))
        assert float(np.var(sample)) == pytest.approx(var[name], rel=rel), name


def test_rotation_noise_uses_the_smaller_turn() -> None:
    """rot1 = 2.8 rad (nearly reversing): variance a1 (pi - 2.8)^2, not a1 2.8^2."""
    a = np.array([0.5, 0.0, 0.01, 0.0])
    start = np.array([0.0, 0.0, 0.0])
    prev, rot1, trans = np.zeros(3), 2.8, 1.0
    cur = odom_pose_after(prev, rot1, trans, 0.0)
    noise = np.random.default_rng(5).standard_normal((N_SAMPLES, 3))
    z = np.zeros(N_SAMPLES)
    nx, ny, nt = sample_odometry_motion(z, z, z, prev, cur, a, noise)
    r1s, _, _ = recovered_deltas(start, nx, ny, nt, rot1)
    got = float(np.var(r1s))
    assert got == pytest.approx(0.5 * (math.pi - 2.8) ** 2, rel=0.02)
    assert got < 0.1 * 0.5 * 2.8**2


def test_backward_motion() -> None:
    """Reversing 0.5 m: the particle backs up along its own heading; rotation noise stays small.

    odometry_delta calls it rot1 = -pi, trans = 0.5, rot2 = -pi; the min-turn rule makes both
    rotation terms 0, so the heading's variance is 2 a2 trans^2 (rot1 + rot2), and the end
    point's mean is 0.5 m behind the particle times E[cos(rot1 noise)].
    """
    prev = np.array([0.0, 0.0, 0.0])
    cur = np.array([-0.5, 0.0, 0.0])
    r1, t, r2 = odometry_delta(prev, cur)
    assert (
        abs(r1) == pytest.approx(math.pi)
        and t == pytest.approx(0.5)
        and abs(r2) == pytest.approx(math.pi)
    )
    start = np.array([1.0, 1.0, math.pi / 2])
    out = compose_delta(start, prev, cur)
    np.testing.assert_allclose(out[:2], [1.0, 0.5], atol=1e-12)
    assert wrap(out[2] - math.pi / 2) == pytest.approx(0.0, abs=1e-12)

    a1, a2, a3, a4 = 0.05, 0.02, 0.01, 0.005
    noise = np.random.default_rng(11).standard_normal((N_SAMPLES, 3))
    ones = np.ones(N_SAMPLES)
    nx, ny, nt = sample_odometry_motion(
        start[0] * ones,
        start[1] * ones,
        start[2] * ones,
        prev,
        cur,
        np.array([a1, a2, a3, a4]),
        noise,
    )
    dth = wrap(nt - start[2])
    var_rot = a2 * 0.25
    assert float(np.mean(dth)) == pytest.approx(0.0, abs=5 * math.sqrt(2 * var_rot / N_SAMPLES))
    assert float(np.var(dth)) == pytest.approx(2 * var_rot, rel=0.02)
    # Displacement: straight back (-y), mean length 0.5 E[cos(e1)] = 0.5 exp(-var_rot / 2).
    assert float(np.mean(nx)) == pytest.approx(1.0, abs=1e-3)
    assert float(np.mean(ny)) == pytest.approx(1.0 - 0.5 * math.exp(-var_rot / 2), abs=1e-3)
    assert float(np.var(np.hypot(nx - 1.0, ny - 1.0))) == pytest.approx(a3 * 0.25, rel=0.02)


def test_noise_draws_drive_the_result_deterministically() -> None:
    rng = np.random.default_rng(0)
    n = 5000
    x, y, th = rng.normal(size=n), rng.normal(size=n), rng.uniform(-3, 3, n)
    noise = rng.standard_normal((n, 3))
    prev, cur = np.array([0.0, 0.0, 0.0]), np.array([0.3, 0.1, 0.2])
    a = OdometryMotionParams().as_array()
    r1 = sample_odometry_motion(x, y, th, prev, cur, a, noise)
    r2 = sample_odometry_motion(x, y, th, prev, cur, a, noise.copy())
    for u, v in zip(r1, r2, strict=True):
        assert u.tobytes() == v.tobytes()


def test_params_validation_and_array() -> None:
    p = OdometryMotionParams(0.1, 0.2, 0.3, 0.4)
    np.testing.assert_array_equal(p.as_array(), [0.1, 0.2, 0.3, 0.4])
    with pytest.raises(ValueError):
        OdometryMotionParams(alpha1=-1.0)
    with pytest.raises(ValueError):
        OdometryMotionParams(update_min_d_m=float("nan"))
