"""ASMC-NN's network from the run: the bias unit against closed forms, the normalisation and the
centres a run records (the same in a batch), the regressor's statistics against numpy's SVD, and
the printed ASMC-NN against an independent implementation of its equations.

Conventions as in test_control_laws: e = q_d − q, s = ė + λe; with the exact model the plant obeys
M ṡ + C s = −K_D s − K sw(s) − τ_NN + Δ, and a force d added to joint 3's input is Δ_3 = −d.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.distance import cdist
from typer.testing import CliRunner

from cyltrack.control import make
from cyltrack.control.asmc_nn import ASMCNN, ASMCNNGains
from cyltrack.control.rbf import (
    RUN_SCALE_FLOOR,
    covering_radius,
    orbit_centres,
    orbit_cover,
    rbf_centres,
)
from cyltrack.control.regressor import (
    GRAM_CONDITION,
    RANK_RTOL,
    regressor,
    regressor_stats,
    spectra,
)
from cyltrack.model import CylindricalArm
from cyltrack.reference import Constant, Sinusoid
from cyltrack.sim import Step, simulate
from cyltrack.sim.batch import simulate_batch
from test_control_laws import coriolis, gravity, mass

ARM = CylindricalArm()
SINE = Sinusoid(amplitude=(math.pi / 6, 0.15, 0.15), frequency=1.0, offset=(0.0, 0.375, 0.6))

# --------------------------------------------------------------------------------------------
# the bias unit alone learns a constant disturbance

D = 200.0                      # N on joint 3, from t = 0
HOLD = Constant((0.0, 0.375, 0.6))
GAMMA = (3.0e3, 3.0e4, 3.0e4)
K_D3, K3, EPS3, LAM3 = 700.0, 50.0, 0.01, 10.0   # asmc-nn's (smc's) defaults, joint 3


def _bias_only(kind: str, kappa: float, width: float = 1.0) -> tuple[ASMCNN, object]:
    """asmc-nn whose one centre is far from every input (its φ is exactly 0), so the bias unit
    is the whole network; fixed scales s_s = 1; the arm held at (0, 0.375, 0.6) against D."""
    # the explicit ratio switch: the closed forms below are of that law (the implicit default
    # is deadbeat on s and leaves the bias less to learn)
    gains = ASMCNNGains(switch="ratio", discretisation="explicit",
                        gamma=GAMMA, n_centres=1, kappa=kappa, bias=kind, width=width,
                        normalise="fixed", placement="hypercube", width_spacing=0.0)
    ctrl = ASMCNN(gains, centres=np.full((1, 9), 1.0e3))
    res = simulate(ARM, ctrl, HOLD, 5.0, disturbance=Step(3, D, onset=0.0))
    assert not res.diverged
    phi, phi0 = regressor(res, ctrl)
    assert np.all(phi == 0.0) and phi0 is not None  # only the bias unit is active
    return ctrl, res


def _steady(res: object) -> tuple[float, float, float, float]:
    r = res  # type: ignore[assignment]
    return (float(r.diag["tau_nn3"][-2]), float(r.diag["s3"][-2]), float(r.e[-1, 2]),  # type: ignore
            float(r.diag["W_norm"][-2]))  # type: ignore


@pytest.mark.parametrize("kind", ["constant", "surface"])
def test_bias_unit_learns_a_constant_disturbance_exactly(kind: str) -> None:
    """κ = 1e-4: the e-modification's ceiling s_s/κ = 1e4 N is far above D, the equilibrium is
    s = 0, W_0 = −D (Δ_3 = −D; the leakage κ|s|W vanishes there), e_3 = 0. φ_0 is 1 at s = 0 for
    both kinds. After 5 s (slowest pole ≈ Γ/(K_D + K/ε) ≈ 5 s⁻¹) it is there to 1e-7."""
    _, res = _bias_only(kind, 1.0e-4)
    tau_nn3, s3, e3, w = _steady(res)
    assert tau_nn3 == pytest.approx(-D, rel=1e-7)
    assert abs(s3) < 1e-8 and abs(e3) < 1e-8
    assert w == pytest.approx(D, rel=1e-7)   # the only nonzero weight is joint 3's bias


@pytest.mark.parametrize("kind", ["constant", "surface"])
def test_bias_unit_at_the_e_modification_ceiling(kind: str) -> None:
    """κ = 0.01 (ceiling s_s/κ = 100 N < D): the fixed point of the implicit update
    W (1 + dt Γ κ|s|/s_s) = W + dt Γ φ_0 s is W_0 = φ_0 s_s sign(s)/κ, so τ_NN = φ_0² sign(s)/κ,
    and the plant holds still where K_D s + K s/(ε + |s|) + τ_NN + D = 0: with u = −s > 0,

        constant (φ_0 = 1):          K_D u + K u/(ε + u) = D − 1/κ   (a quadratic in u)
        surface (φ_0 = e^{−u²/2b²}): K_D u + K u/(ε + u) + e^{−u²/b²}/κ = D   (b = 1)

    and e_3 = s/λ (ė = 0)."""
    kappa = 0.01
    _, res = _bias_only(kind, kappa)
    if kind == "constant":
        r = D - 1.0 / kappa
        bq = K_D3 * EPS3 + K3 - r
        u = (-bq + math.sqrt(bq * bq + 4.0 * K_D3 * EPS3 * r)) / (2.0 * K_D3)
        phi0 = 1.0
    else:
        u = brentq(lambda u: K_D3 * u + K3 * u / (EPS3 + u) + math.exp(-u * u) / kappa - D,
                   1e-9, 1.0, xtol=1e-15)
        phi0 = math.exp(-u * u / 2.0)
    tau_nn3, s3, e3, w = _steady(res)
    assert s3 == pytest.approx(-u, rel=1e-7)
    assert tau_nn3 == pytest.approx(-phi0 * phi0 / kappa, rel=1e-7)
    assert w == pytest.approx(phi0 / kappa, rel=1e-7)
    assert e3 == pytest.approx(-u / LAM3, rel=1e-6)


# --------------------------------------------------------------------------------------------
# the normalisation and the centres a run takes, recorded; the same in a batch

T_RUN = 1.0


def test_run_normalisation_is_the_references_box_and_is_recorded() -> None:
    """1 s of (0, 0.375, 0.6) + A sin(2πt), A = (π/6, 0.15, 0.15): q_d runs from offset − A
    (t = 0.75 s) to offset + A (t = 0.25 s), q̇_d peaks at 2πA (t = 0), so q_c = offset,
    q_s = A, q̇_s = s_s = 2πA; the centres are 50 orbit points, an r-net of the orbit with
    r = the width / width_spacing."""
    ctrl = make("asmc-nn")
    res = simulate(ARM, ctrl, SINE, T_RUN)
    g = res.config["controller"]["gains"]
    amp, off = np.array([math.pi / 6, 0.15, 0.15]), np.array([0.0, 0.375, 0.6])
    np.testing.assert_allclose(g["q_c"], off, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(g["q_s"], amp, rtol=1e-14)
    np.testing.assert_allclose(g["qd_s"], 2 * math.pi * amp, rtol=1e-14)
    assert g["s_s"] == g["qd_s"]
    assert g["normalise"] == "run" and g["placement"] == "orbit"
    assert res.config["controller"]["network"] == {"centres": "orbit", "n_placed": 50}

    t = res.t
    q_d, qd_d, _ = SINE.sample(t)
    x = np.hstack([(q_d - g["q_c"]) / g["q_s"], qd_d / g["qd_s"], np.zeros((t.size, 3))])
    c = ctrl.for_run(t, q_d, qd_d).centres  # type: ignore[attr-defined]
    assert c.shape == (50, 9)
    d = cdist(c, x)
    assert np.all(d.min(axis=1) == 0.0)                 # every centre is a sample of the orbit
    r = float(cdist(x, c).min(axis=1).max())            # the covering radius
    assert g["width"] == pytest.approx(ASMCNNGains().width_spacing * r, rel=1e-12)
    pair = cdist(c, c)[np.triu_indices(50, 1)]
    assert pair.min() >= r * (1 - 1e-12)                # no two centres closer than r


def test_a_held_joint_gets_the_floored_scale_and_fixed_keeps_the_given() -> None:
    """A reference that does not move gives no scale: 10 % of the fixed one; its orbit is one
    point, so one centre is placed and the width is the gains' own. ``normalise = "fixed"``
    records the given scales."""
    res = simulate(ARM, make("asmc-nn"), HOLD, 0.05)
    g, fixed = res.config["controller"]["gains"], ASMCNNGains()
    assert tuple(g["q_c"]) == (0.0, 0.375, 0.6)
    np.testing.assert_allclose(g["q_s"], RUN_SCALE_FLOOR * np.asarray(fixed.q_s), rtol=1e-15)
    np.testing.assert_allclose(g["qd_s"], RUN_SCALE_FLOOR * np.asarray(fixed.qd_s), rtol=1e-15)
    assert res.config["controller"]["network"]["n_placed"] == 1
    assert g["width"] == fixed.width
    mine = dict(q_c=(0.1, 0.2, 0.3), q_s=(1.0, 2.0, 3.0), qd_s=(4.0, 5.0, 6.0), s_s=(7.0, 8.0, 9.0))
    res = simulate(ARM, make("asmc-nn", normalise="fixed", **mine), SINE, 0.05)
    g = res.config["controller"]["gains"]
    assert {k: tuple(g[k]) for k in mine} == mine
    with pytest.raises(ValueError, match=r"ASMCNNGains\.normalise: must be one of"):
        make("asmc-nn", normalise="orbit")
    with pytest.raises(ValueError, match=r"centres: expected 1 to n_centres = 50 rows of 9"):
        ASMCNN(centres=np.zeros((51, 9)))


def test_batch_and_single_runs_take_the_same_network_bit_for_bit() -> None:
    """One reference, one normalisation: the batch's config records the single run's
    controller, and every rollout's trajectory and diagnostics equal the single run's."""
    plants = [ARM, CylindricalArm(m3=1.2 * ARM.params.m3, viscous=(1.0, 5.0, 5.0))]
    ctrl = make("asmc-nn")
    batch = simulate_batch(plants, ctrl, SINE, T_RUN, nominal=ARM, save="trajectory")
    for i, p in enumerate(plants):
        single = simulate(p, ctrl, SINE, T_RUN, nominal=ARM)
        assert batch.config["controller"] == single.config["controller"]
        assert batch.trajectories is not None and batch.diag is not None
        assert np.array_equal(batch.trajectories["tau"][i], single.tau)
        for name in single.diag:
            assert np.array_equal(batch.diag[name][i], single.diag[name]), name


def test_for_run_is_remembered_by_gains_and_reference() -> None:
    """The same gains on the same sampled reference give the very network made before (a run's
    check, simulation and report share it); another reference or other gains do not."""
    from cyltrack.control import asmc_nn

    t = np.linspace(0.0, 2.0, 2001)
    q_d, qd_d, _ = SINE.sample(t)
    first = make("asmc-nn").for_run(t, q_d, qd_d)
    again = make("asmc-nn").for_run(t, q_d.copy(), qd_d.copy())
    assert again is first
    asmc_nn._FOR_RUN.clear()
    fresh = make("asmc-nn").for_run(t, q_d, qd_d)
    assert fresh is not first and fresh.gains == first.gains
    assert np.array_equal(fresh.centres, first.centres)
    other = make("asmc-nn").for_run(t, q_d * 1.01, qd_d)
    assert other.gains != first.gains
    assert make("asmc-nn", kappa=1e-3).for_run(t, q_d, qd_d).gains.kappa == 1e-3


def test_orbit_cover_is_gonzalez_and_its_radius_against_scipy() -> None:
    """orbit_cover's centres are orbit_centres' bit for bit; its radius, taken from the greedy
    pass, is covering_radius's bit for bit and scipy's cdist's to rounding; and the greedy
    property holds: no two centres closer than the radius."""
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 2.0 * math.pi, 1500)
    orbit = np.column_stack([np.sin(k * t + rng.uniform()) for k in range(1, 10)])
    orbit += 1e-3 * rng.standard_normal(orbit.shape)
    for pts in (orbit, np.zeros((20, 9)), orbit[:5]):
        c, r = orbit_cover(pts, 50)
        assert np.array_equal(c, orbit_centres(pts, 50))
        assert r == covering_radius(pts, c)
        assert r == pytest.approx(cdist(pts, c).min(axis=1).max(), rel=1e-12, abs=1e-15)
        if c.shape[0] > 1:
            pair = cdist(c, c) + np.diag(np.full(c.shape[0], np.inf))
            assert pair.min() >= r * (1 - 1e-12)


# --------------------------------------------------------------------------------------------
# the regressor's statistics


def _phi_by_hand(res: object, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r = res  # type: ignore[assignment]
    g = r.config["controller"]["gains"]  # type: ignore[attr-defined]
    s = np.stack([r.diag[f"s{j}"] for j in (1, 2, 3)], axis=1)  # type: ignore[attr-defined]
    x = np.hstack([(r.q - g["q_c"]) / g["q_s"], r.qd / g["qd_s"], s / g["s_s"]])  # type: ignore
    b = g["width"]
    phi = np.stack([np.exp(-np.sum((x - c) ** 2, axis=1) / (2 * b * b)) for c in centres], 1)
    phi0 = (np.ones(len(x)) if g["bias"] == "constant"
            else np.exp(-np.sum((s / g["s_s"]) ** 2, axis=1) / (2 * b * b)))
    return phi, phi0


@pytest.mark.parametrize("bias", ["constant", "surface"])
def test_regressor_stats_against_numpy_svd(bias: str) -> None:
    """8 orbit centres as wide as their covering radius, one period: Φ by the formula centre by
    centre, its singular values by numpy's SVD, and the ranks and conditions from them by their
    definitions."""
    ctrl = make("asmc-nn", n_centres=8, width_spacing=1.0, bias=bias)
    res = simulate(ARM, ctrl, SINE, 1.0)
    c = ctrl.for_run(res.t, res.q_d, res.qd_d).centres  # type: ignore[attr-defined]
    phi, phi0 = _phi_by_hand(res, c)
    sv = np.linalg.svd(phi, compute_uv=False)
    st = regressor_stats(res, ctrl)
    assert (st.n_samples, st.n_features) == (res.t.size, 8)
    assert sv[-1] > 1e-3 * sv[0]  # a well-conditioned case: the comparisons below are tight
    np.testing.assert_allclose(st.singular_values, sv, rtol=1e-10)
    assert st.rank == int(np.sum(sv > RANK_RTOL * sv[0]))
    p = sv / sv.sum()
    assert st.entropy_rank == pytest.approx(math.exp(-float(np.sum(p * np.log(p)))), rel=1e-10)
    assert st.condition == pytest.approx(sv[0] / sv[-1], rel=1e-8)
    sv1 = np.linalg.svd(np.hstack([phi, phi0[:, None]]), compute_uv=False)
    assert sv1[-1] > 1e-6 * sv1[0]
    assert st.condition_with_bias == pytest.approx(sv1[0] / sv1[-1], rel=1e-8)
    w = regressor_stats(res, ctrl, window=(0.1, 0.2))
    assert w.n_samples == int(np.sum((res.t >= 0.1 - 1e-12) & (res.t <= 0.2 + 1e-12)))
    # fewer samples than features (no QR to take): the spectrum of the window's rows themselves
    h = float(res.t[1] - res.t[0])
    rows = (res.t >= 0.1 - 1e-12) & (res.t <= 0.1 + 4.5 * h)
    few = regressor_stats(res, ctrl, window=(0.1, 0.1 + 4.5 * h))
    assert few.n_samples == int(rows.sum()) == 5
    want = np.linalg.svd(phi[rows], compute_uv=False)
    # a 5-sample window is ill conditioned: the inputs' rounding moves each σ by ~eps·σ_1
    np.testing.assert_allclose(few.singular_values, want, rtol=1e-10, atol=1e-13 * want[0])


@pytest.mark.parametrize("cond", [1.0, 50.0, 1e4, 1e9])
def test_spectra_against_numpy_svd(cond: float) -> None:
    """Both factors (the Gram matrix's below GRAM_CONDITION, Householder QR above): a 2000 × 12
    matrix with singular values spread log-evenly over [1/cond, 1], and its first 11 columns,
    against numpy's SVD of the matrices themselves, each σ to 1e-10 of itself plus eps·σ_1·m."""
    rng = np.random.default_rng(7)
    u, _ = np.linalg.qr(rng.standard_normal((2000, 12)))
    v, _ = np.linalg.qr(rng.standard_normal((12, 12)))
    a = (u * np.logspace(0.0, -math.log10(cond), 12)) @ v.T
    sv_k, sv = spectra(a, 11)
    for got, want in ((sv, np.linalg.svd(a, compute_uv=False)),
                      (sv_k, np.linalg.svd(a[:, :11], compute_uv=False))):
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=12 * 2.2e-16 * want[0])
    assert (cond <= GRAM_CONDITION) == (sv[0] <= GRAM_CONDITION * sv[-1])


def test_regressor_stats_see_a_degenerate_network() -> None:
    """Two equal centres are one feature: the threshold rank is one less than the features,
    the condition number beyond 1/RANK_RTOL (exactly equal columns: σ_min is round-off)."""
    c = rbf_centres(5, 0)
    c[4] = c[3]
    gains = ASMCNNGains(n_centres=5, normalise="fixed", placement="hypercube",
                        width_spacing=0.0, width=1.0, bias="none")
    ctrl = ASMCNN(gains, centres=c)
    res = simulate(ARM, ctrl, SINE, 0.1)
    st = regressor_stats(res, ctrl)
    assert st.n_features == 5 and st.rank == 4
    assert st.condition > 1.0 / RANK_RTOL and st.condition_with_bias is None
    assert "rank 4/5" in st.summary()


def test_regressor_stats_refuse_a_foreign_result() -> None:
    res = simulate(ARM, make("asmc-nn", n_centres=8), SINE, 0.05)
    with pytest.raises(ValueError, match="controller: smc has no RBF network"):
        regressor_stats(res, make("smc"))
    with pytest.raises(ValueError, match=r"result: its controller \(asmc-nn\) is not this"):
        regressor_stats(res, make("asmc-nn", n_centres=9))


# --------------------------------------------------------------------------------------------
# the printed ASMC-NN, unchanged: its equations by hand over 200 periods

#: the printed law's network, as asmc-nn-paper documents it
PAPER_Q_C, PAPER_Q_S = np.array([0.0, 0.375, 0.6]), np.array([math.pi, 0.35, 0.35])
PAPER_QD_S, PAPER_S_S, PAPER_B = np.array([2.0, 1.0, 1.0]), np.ones(3), 3.0


def test_printed_asmc_nn_is_its_equations_over_200_periods() -> None:
    """eq. 14: τ = M̂ q̈_d + Ĉ(q, q̇) q̇_d + Ĝ − k s/(ε + |s|) + Wᵀφ, eq. 11: W ← W + dt γ φ sᵀ,
    φ on the fixed workspace scales and the 50 seeded hypercube centres of width 3, W from 0,
    fed the states the run recorded (no noise: what the law saw): the recorded command and
    ‖W‖_F at every period to 1e-10 of the torque's scale."""
    ctrl = make("asmc-nn-paper")
    res = simulate(ARM, ctrl, SINE, 0.2)
    p = ARM.params
    c = rbf_centres(50, 0)
    lam, k, eps = np.full(3, 10.0), np.full(3, 50.0), np.full(3, 0.01)
    gam = np.array(ctrl.gains.gamma)  # type: ignore[attr-defined]
    W = np.zeros((50, 3))
    dt = 1e-3
    scale = np.max(np.abs(res.tau_cmd), axis=0)
    for i in range(res.t.size - 1):
        q, qd = res.q[i], res.qd[i]
        e, ed = res.q_d[i] - q, res.qd_d[i] - qd
        s = ed + lam * e
        x = np.concatenate([(q - PAPER_Q_C) / PAPER_Q_S, qd / PAPER_QD_S, s / PAPER_S_S])
        phi = np.exp(-np.sum((x - c) ** 2, axis=1) / (2 * PAPER_B**2))
        tau = (mass(p, q) @ res.qdd_d[i] + coriolis(p, q, qd) @ res.qd_d[i] + gravity(p)
               - k * s / (eps + np.abs(s)) + W.T @ phi)
        W = W + dt * np.outer(phi, gam * s)
        assert np.all(np.abs(res.tau_cmd[i] - tau) <= 1e-10 * scale), i
        assert res.diag["W_norm"][i] == pytest.approx(np.linalg.norm(W), rel=1e-10, abs=1e-12)
    assert np.linalg.norm(W) > 1.0   # the network did learn


def test_cli_run_prints_the_regressor_stats(tmp_path: Path) -> None:
    """``cyltrack run`` adds one line per neural law: the stats regressor_stats gives for the
    same run (the scenario's own controller and reference)."""
    from cyltrack import scenarios
    from cyltrack.cli import app

    out = CliRunner().invoke(app, ["run", "paper/disturbance", "--controller", "asmc-nn",
                                   "--controller", "smc", "--duration", "0.2", "--no-audit",
                                   "--out", str(tmp_path)])
    assert out.exit_code == 0, out.output
    sc = scenarios.get("paper/disturbance").with_duration(0.2)
    want = regressor_stats(sc.simulate("asmc-nn"), sc.controller("asmc-nn")).summary()
    lines = [ln for ln in out.output.splitlines() if "regressor" in ln]
    assert lines == [f"paper/disturbance@1 · asmc-nn: regressor Φ {want}"]
