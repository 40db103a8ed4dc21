"""The printed model (PaperArm) and its audit: each defect of the docs' *Audit*, §1,
pinned by a number.

Reference values are recomputed here from the printed lists (eq. 2 of the paper), by hand for one
state and with numpy/scipy elsewhere, independently of :mod:`cyltrack.model.paper`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from cyltrack.model import ArmParameters, AuditReport, PaperArm, SingularInertiaError

P = ArmParameters()
M1, M2, M3, I3, G = P.m1, P.m2, P.m3, P.I3, P.g
SETPOINT = (math.pi / 3, math.pi / 2, math.pi)
#: roots of det A(q(t)) on θ1 = q2 = q3 = sin(2πt), t ∈ [0, 1), as quoted by the audit notes
QUOTED_ROOTS = (0.00335, 0.05502, 0.44498, 0.49665, 0.55845, 0.94155)


def printed_A(theta: float, q3: float) -> np.ndarray:
    """A of the printed lists, written out again (A depends on θ1 and q3 only)."""
    s, c = math.sin(theta), math.cos(theta)
    return np.array([[(4 * M1 * s - 4 * M2 * c) * q3 + I3, 0.0, (M1 + M2) * s * c * q3],
                     [0.0, M3, 0.0],
                     [M1 * s * c, 0.0, 2 * (M1 * s + M2 * c)]])


def printed_det(t: float) -> float:
    """det A along the paper's sinusoid: A22 (A11 A33 − A13 A31)."""
    A = printed_A(math.sin(2 * math.pi * t), math.sin(2 * math.pi * t))
    return A[1, 1] * (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0])


@pytest.fixture(scope="module")
def report() -> AuditReport:
    return PaperArm().audit()


def test_A_matches_the_printed_lists(rng: np.random.Generator) -> None:
    arm = PaperArm()
    for th, z, r in rng.uniform(-4.0, 4.0, size=(50, 3)):
        np.testing.assert_allclose(arm.A((th, z, r)), printed_A(th, r), rtol=1e-14, atol=1e-13)


def test_asymmetry_at_the_setpoint(report: AuditReport) -> None:
    A = PaperArm().A(SETPOINT)
    assert round(A[0, 2], 2) == 66.66
    assert round(A[2, 0], 2) == 15.75
    assert (round(report.A13, 2), round(report.A31, 2)) == (66.66, 15.75)
    assert report.asymmetry == pytest.approx(A[0, 2] - A[2, 0], rel=1e-15)


def test_asymmetry_formula(rng: np.random.Generator) -> None:
    """A13 − A31 = sin θ1 cos θ1 ((m1 + m2) q3 − m1) for every state."""
    arm = PaperArm()
    for th, z, r in rng.uniform(-4.0, 4.0, size=(200, 3)):
        A = arm.A((th, z, r))
        expected = math.sin(th) * math.cos(th) * ((M1 + M2) * r - M1)
        assert A[0, 2] - A[2, 0] == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_a33_negative_exactly_on_the_quoted_interval(report: AuditReport) -> None:
    """A33 = 2R sin(θ1 + φ), R = √(m1² + m2²) = 38.499 kg, φ = atan(m2/m1) = 0.3343 rad, so
    A33 < 0 exactly for θ1 ∈ (π − φ, 2π − φ) (mod 2π), whatever q3."""
    R, phi = math.hypot(M1, M2), math.atan(M2 / M1)
    assert round(R, 3) == 38.499 and round(phi, 4) == 0.3343
    assert report.a33_negative_theta == pytest.approx((math.pi - phi, 2 * math.pi - phi),
                                                      rel=1e-15)
    arm = PaperArm()
    thetas = np.linspace(0.0, 2 * math.pi, 20001)[:-1]
    a33 = np.array([arm.A((th, 0.0, 0.6))[2, 2] for th in thetas])
    np.testing.assert_allclose(a33, 2 * R * np.sin(thetas + phi), rtol=1e-12, atol=1e-12)
    inside = (thetas > math.pi - phi) & (thetas < 2 * math.pi - phi)
    assert np.all(a33[inside] < 0.0)
    assert np.all(a33[~inside] >= -1e-12)
    for edge in (math.pi - phi, 2 * math.pi - phi):
        assert arm.A((edge, 0.0, 0.6))[2, 2] == pytest.approx(0.0, abs=1e-12)
        below, above = (arm.A((edge + d, 0.0, 0.6))[2, 2] for d in (-1e-6, 1e-6))
        assert below * above < 0.0   # A33 changes sign there


def test_det_a_vanishes_six_times_on_the_sinusoid(report: AuditReport) -> None:
    ts = np.linspace(0.0, 1.0, 100001)
    d = np.array([printed_det(t) for t in ts])
    roots = [brentq(printed_det, ts[k], ts[k + 1], xtol=1e-15)
             for k in np.flatnonzero(np.sign(d[:-1]) * np.sign(d[1:]) < 0)]
    assert len(roots) == 6
    np.testing.assert_allclose(roots, QUOTED_ROOTS, atol=5e-6)
    np.testing.assert_allclose(report.det_zero_times, roots, atol=1e-10)
    arm = PaperArm()
    for t in roots:
        assert abs(arm.det_A(np.full(3, math.sin(2 * math.pi * t)))) < 1e-6


def test_forward_dynamics_refuses_the_singular_states() -> None:
    arm = PaperArm()
    for t in QUOTED_ROOTS[:3] + tuple(brentq(printed_det, a - 1e-4, a + 1e-4, xtol=1e-15)
                                      for a in QUOTED_ROOTS):
        q = np.full(3, math.sin(2 * math.pi * t))
        A = printed_A(q[0], q[2])
        lam = float(np.linalg.eigvalsh(0.5 * (A + A.T))[0])
        with pytest.raises(SingularInertiaError) as info:
            arm.forward_dynamics(q, np.zeros(3), np.zeros(3))
        msg = str(info.value)
        assert f"q = {np.array2string(q, precision=6)}" in msg
        assert "smallest eigenvalue" in msg and f"{lam:.6g}" in msg
        assert info.value.min_eigenvalue == pytest.approx(lam, rel=1e-9, abs=1e-12)
        np.testing.assert_array_equal(info.value.q, q)


def test_forward_dynamics_inverts_where_a_is_definite(rng: np.random.Generator) -> None:
    arm = PaperArm()
    q = np.array([0.5, 0.3, 0.6])   # sym(A) positive definite here
    assert np.linalg.eigvalsh(0.5 * (arm.A(q) + arm.A(q).T))[0] > 0.0
    qd, tau = rng.normal(size=3), 10.0 * rng.normal(size=3)
    qdd = arm.forward_dynamics(q, qd, tau)
    np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd), tau, rtol=1e-12, atol=1e-10)


def test_indefinite_share_along_the_sinusoid(report: AuditReport) -> None:
    ts = np.linspace(0.0, 1.0, 200001)[:-1]
    x = np.sin(2 * np.pi * ts)
    s, c = np.sin(x), np.cos(x)                       # θ1 = q3 = x
    A = np.zeros((ts.size, 3, 3))
    A[:, 0, 0] = (4 * M1 * s - 4 * M2 * c) * x + I3
    A[:, 0, 2] = (M1 + M2) * s * c * x
    A[:, 1, 1] = M3
    A[:, 2, 0] = M1 * s * c
    A[:, 2, 2] = 2 * (M1 * s + M2 * c)
    lam = np.linalg.eigvalsh(0.5 * (A + A.transpose(0, 2, 1)))[:, 0]
    share = float(np.mean(lam < 0.0))
    assert round(100 * share, 1) == 49.8
    assert report.indefinite_time_fraction == pytest.approx(share, abs=1e-3)
    assert 0.0 < report.indefinite_fraction < 1.0


def test_inverse_dynamics_by_hand() -> None:
    """q = (π/6, 0.4, 0.5), q̇ = (1, 2, 3), q̈ = (0.5, −1, 2): sin θ1 = ½, cos θ1 = √3/2, so
    A11 = m1 − √3 m2 + I3, A13 = (m1+m2)√3/8, A31 = m1√3/4, A33 = m1 + √3 m2,
    B11 = m1/4 − √3 m2, B13 = −√3 m1/2 + m2/2, B31 = m1/2 − √3 m2/2,
    C12 = −(m1+m2)√3/8, C32 = −(m1+m2)√3/4; v² = (1, 4, 9), products (θ̇q̇2, θ̇q̇3, q̇2q̇3) = (2, 3, 6).
    """
    r3 = math.sqrt(3.0)
    A11, A13, A31, A33 = M1 - r3 * M2 + I3, (M1 + M2) * r3 / 8, M1 * r3 / 4, M1 + r3 * M2
    B11, B13, B31 = M1 / 4 - r3 * M2, -r3 * M1 / 2 + M2 / 2, M1 / 2 - r3 * M2 / 2
    C12, C32 = -(M1 + M2) * r3 / 8, -(M1 + M2) * r3 / 4
    tau1 = A11 * 0.5 + A13 * 2 + B11 * 1 + B13 * 9 + C12 * 3
    tau2 = M3 * -1 + G * (M2 + M3)
    tau3 = A31 * 0.5 + A33 * 2 + B31 * 1 + C32 * 3
    expected = np.array([tau1, tau2, tau3])
    np.testing.assert_allclose(expected, [-242.263522562, 332.665386, 67.959379488], rtol=1e-11)
    got = PaperArm().inverse_dynamics((math.pi / 6, 0.4, 0.5), (1.0, 2.0, 3.0), (0.5, -1.0, 2.0))
    np.testing.assert_allclose(got, expected, rtol=1e-13)


def test_only_D_is_right() -> None:
    arm = PaperArm()
    np.testing.assert_array_equal(arm.D(), [0.0, G * (M2 + M3), 0.0])
    assert arm.A(SETPOINT)[1, 1] == M3 != M2 + M3   # A22 = m3 contradicts D2 = g (m2 + m3)


def test_report_table_quotes_the_figures(report: AuditReport) -> None:
    text = " | ".join(f"{a}: {b}" for a, b in report.table())
    assert "A13 = 66.66, A31 = 15.75" in text
    assert "0.00335, 0.05502, 0.44498, 0.49665, 0.55845, 0.94155 s" in text
    assert "49.8 %" in text
