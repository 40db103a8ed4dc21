"""cyltrack.metrics against signals whose metrics are known in closed form."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal
from scipy.optimize import brentq

from cyltrack import metrics as m

# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def first_order(t: np.ndarray, T: float | np.ndarray) -> np.ndarray:
    return 1.0 - np.exp(-t / T)


def second_order(t: np.ndarray | float, zeta: float, wn: float) -> np.ndarray:
    wd = wn * math.sqrt(1.0 - zeta**2)
    decay = np.exp(-zeta * wn * np.asarray(t))
    return 1.0 - decay * (np.cos(wd * t) + zeta / math.sqrt(1.0 - zeta**2) * np.sin(wd * t))


# --------------------------------------------------------------------------------------------
# step-response metrics
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("T", [0.05, 0.1, 0.37])
def test_first_order_settling_rise_overshoot(T: float) -> None:
    dt = 1e-3
    t = np.arange(0.0, 12 * T, dt)
    y = first_order(t, T)
    # |y − 1| = exp(−t/T) = 0.02  ⇒  t_s = T ln 50; 10 % → 90 %: T ln 0.9/0.1 = T ln 9.
    # Linear interpolation of exp over one step errs by ~dt²/(8T) in time: far below dt/100.
    assert m.settling_time(t, y, 1.0, 0.0) == pytest.approx(T * math.log(50.0), abs=dt / 100)
    assert m.rise_time(t, y, 1.0, 0.0) == pytest.approx(T * math.log(9.0), abs=dt / 100)
    assert m.overshoot(t, y, 1.0, 0.0) == 0.0
    # 5 % band: T ln 20
    assert m.settling_time(t, y, 1.0, 0.0, band=0.05) == pytest.approx(
        T * math.log(20.0), abs=dt / 100
    )


def test_step_metrics_are_per_channel_and_direction_aware() -> None:
    dt = 1e-3
    t = np.arange(0.0, 3.0, dt)
    Ts = np.array([0.1, 0.2, 0.3])
    up = first_order(t[:, None], Ts[None, :])
    # channel 2 steps down from 5 to 3 with the same shape; channel 3 is scaled by 7
    y = np.column_stack([up[:, 0], 5.0 - 2.0 * up[:, 1], 7.0 * up[:, 2]])
    y_final = np.array([1.0, 3.0, 7.0])
    ts = m.settling_time(t, y, y_final)  # y_initial = first sample = (0, 5, 0)
    assert ts.shape == (3,)
    np.testing.assert_allclose(ts, Ts * math.log(50.0), atol=dt / 100)
    np.testing.assert_allclose(m.rise_time(t, y, y_final), Ts * math.log(9.0), atol=dt / 100)
    np.testing.assert_array_equal(m.overshoot(t, y, y_final), np.zeros(3))


def test_one_dimensional_signal_gives_zero_dimensional_result() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    y = first_order(t, 0.1)
    out = m.settling_time(t, y, 1.0)
    assert isinstance(out, np.ndarray)
    assert out.shape == ()
    assert m.rmse(t, y).shape == ()
    assert m.rmse(t, y[:, None]).shape == (1,)


@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.5, 0.7])
def test_second_order_overshoot_closed_form(zeta: float) -> None:
    wn = 10.0
    dt = 1e-4
    t = np.arange(0.0, 10.0, dt)
    y = second_order(t, zeta, wn)
    expected = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))
    # the sampled peak misses the true one by at most ½·|y''|·(dt/2)² ≤ ½·wn²·(dt/2)² = 1.25e-7
    assert m.overshoot(t, y, 1.0, 0.0) == pytest.approx(expected, abs=100 * 2e-7)
    # the same response stepping down (2 → 1) overshoots below the final value by as much
    assert m.overshoot(t, 2.0 - y, 1.0, 2.0) == pytest.approx(expected, abs=100 * 2e-7)


@pytest.mark.parametrize("zeta", [0.2, 0.5])
def test_second_order_settling_matches_root_of_closed_form(zeta: float) -> None:
    wn = 10.0
    dt = 1e-3
    t = np.arange(0.0, 10.0, dt)
    y = second_order(t, zeta, wn)
    # Independent reference: the last root of |y(t) − 1| = 0.02 of the continuous response,
    # bracketed on a 100× finer grid and refined with Brent's method.
    fine = np.arange(0.0, 10.0, dt / 100)
    outside = np.abs(second_order(fine, zeta, wn) - 1.0) > 0.02
    k = int(np.flatnonzero(outside)[-1])

    def g(s: float) -> float:
        return float(abs(second_order(s, zeta, wn) - 1.0) - 0.02)

    exact = brentq(g, fine[k], fine[k + 1], xtol=1e-14)
    # Linear interpolation errs by ≤ dt²·|y''|/8 in y, i.e. dt²·|y''|/(8|y'|) in time; y', y''
    # at the root by central differences (×1.5 for their variation over one step).
    h = 1e-5
    y1 = (second_order(exact + h, zeta, wn) - second_order(exact - h, zeta, wn)) / (2 * h)
    y2 = (
        second_order(exact + h, zeta, wn) - 2 * second_order(exact, zeta, wn)
        + second_order(exact - h, zeta, wn)
    ) / h**2
    bound = 1.5 * dt**2 * abs(y2) / (8 * abs(y1))
    assert bound < dt / 100  # far below the grid step: the interpolation is what makes it so
    assert m.settling_time(t, y, 1.0, 0.0) == pytest.approx(exact, abs=bound)


def test_matlab_stepinfo_documented_examples() -> None:
    """Values printed in MathWorks' stepinfo documentation (their own grid, 4 decimals).

    H = (8s² + 18s + 32)/(s³ + 6s² + 14s + 24): RiseTime 0.2087, SettlingTime 3.4972 (2 %),
    4.8896 at SettlingTimeThreshold 0.005 ("Numeric Values of Time-Domain System
    Characteristics"). sys = (s² + 5s + 5)/(s⁴ + 1.65s³ + 5s² + 6.5s + 2): RiseTime 4.8143 with
    RiseTimeLimits [0 1] (MATLAB Answers 1942774). Both use y_initial = 0, y_final = dcgain.
    The reference is rounded to 1e-4 and sampled on MATLAB's grid, hence the tolerance 2e-4 s.
    """
    t = np.linspace(0.0, 10.0, 200_001)
    _, y = signal.step(([8.0, 18.0, 32.0], [1.0, 6.0, 14.0, 24.0]), T=t)
    yf = 32.0 / 24.0
    assert m.rise_time(t, y, yf, 0.0) == pytest.approx(0.2087, abs=2e-4)
    assert m.settling_time(t, y, yf, 0.0) == pytest.approx(3.4972, abs=2e-4)
    assert m.settling_time(t, y, yf, 0.0, band=0.005) == pytest.approx(4.8896, abs=2e-4)

    t = np.linspace(0.0, 40.0, 400_001)
    _, y = signal.step(([1.0, 5.0, 5.0], [1.0, 1.65, 5.0, 6.5, 2.0]), T=t)
    assert m.rise_time(t, y, 2.5, 0.0, rise=(0.0, 1.0)) == pytest.approx(4.8143, abs=2e-4)


def test_settling_nan_when_never_settled_and_zero_when_always_inside() -> None:
    t = np.linspace(0.0, 1.0, 101)
    y = first_order(t, 0.5)  # |y − 1| = e^{-2} = 0.135 at the end: outside a 2 % band
    assert np.isnan(m.settling_time(t, y, 1.0, 0.0))
    assert np.isnan(m.rise_time(t, 0.5 * y, 1.0, 0.0))  # never reaches 0.9
    inside = 1.0 + 0.01 * np.sin(2 * np.pi * t)
    assert m.settling_time(t, inside, 1.0, 0.0) == 0.0


def test_zero_step_uses_final_value_then_atol() -> None:
    t = np.linspace(0.0, 2.0, 2001)
    T = 0.1
    # y_final = y_initial = 2 (a disturbance decaying back): the band is 2 % of |y_final| = 0.04
    y = 2.0 + 0.5 * np.exp(-t / T)
    assert m.settling_time(t, y, 2.0, 2.0) == pytest.approx(T * math.log(0.5 / 0.04), abs=1e-5)
    assert np.isnan(m.overshoot(t, y, 2.0, 2.0))
    assert np.isnan(m.rise_time(t, y, 2.0, 2.0))
    # y_final = y_initial = 0: the band has zero width unless atol is given
    z = y - 2.0
    assert np.isnan(m.settling_time(t, z, 0.0, 0.0))  # never exactly zero
    assert m.settling_time(t, z, 0.0, 0.0, atol=0.01) == pytest.approx(
        T * math.log(0.5 / 0.01), abs=1e-5
    )
    assert m.settling_time(t, np.zeros_like(t), 0.0, 0.0) == 0.0
    # atol is a floor, not a replacement: with a big step the relative band wins
    yy = first_order(t, T)
    assert m.settling_time(t, yy, 1.0, 0.0, atol=1e-6) == pytest.approx(
        T * math.log(50.0), abs=1e-5
    )


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    band=st.floats(0.01, 0.3),
    n=st.integers(5, 80),
)
def test_settling_time_satisfies_its_definition(seed: int, band: float, n: int) -> None:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.1, 1.0, n))
    y = 1.0 + rng.normal(0.0, 1.0, n) * np.exp(-np.linspace(0.0, 4.0, n))
    tol = band * 1.0  # step 0 → 1
    ts = float(m.settling_time(t, y, 1.0, 0.0, band=band))
    inside = np.abs(y - 1.0) <= tol
    if not inside[-1]:
        assert math.isnan(ts)
        return
    assert 0.0 <= ts <= t[-1] - t[0]
    later = t - t[0] > ts
    assert np.all(inside[later])  # stays inside after t_s
    if ts > 0.0:
        # ... and the sample just before t_s (or at it) lies outside the band
        before = np.flatnonzero(t - t[0] <= ts)[-1]
        assert not inside[before] or math.isclose(t[before] - t[0], ts)
        assert not np.all(inside)
    else:
        assert np.all(inside)


# --------------------------------------------------------------------------------------------
# error metrics
# --------------------------------------------------------------------------------------------


def test_error_metrics_of_sine() -> None:
    f, D, n = 2.0, 3.0, 60_000  # 6 whole periods, endpoint excluded for sample means
    t = np.arange(n) * (D / n)
    e = np.sin(2 * np.pi * f * t)
    assert m.rmse(t, e) == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    # |sin x| = 2/π − (4/π) Σ_k cos(2kx)/(4k² − 1); on P = 10 000 samples per period the sample
    # mean of cos(2kx) is 1 where 2k is a multiple of P (k = jP/2) and 0 otherwise
    # Σ_j 1/(4j²M² − 1) = (1 − πa·cot πa)/2 with a = 1/(2M) (from Σ 1/(j² − a²))
    M = (n // 6) // 2
    a = 1.0 / (2 * M)
    aliased = (4 / math.pi) * (1.0 - math.pi * a / math.tan(math.pi * a)) / 2
    assert m.mae(t, e) == pytest.approx(2 / math.pi - aliased, rel=1e-13)
    assert m.mae(t, e) == pytest.approx(2 / math.pi, rel=1e-7)
    assert m.max_abs_error(t, e) == pytest.approx(1.0, abs=1e-8)
    # integrals need the closed interval [0, D]
    t = np.linspace(0.0, D, n + 1)
    e = np.sin(2 * np.pi * f * t)
    # trapezoid error ~ D·dt²·max|f''|/12 ~ 3·(5e-5)²·(4π)²/12 ≈ 1e-7
    assert m.iae(t, e) == pytest.approx(2 * D / math.pi, rel=1e-6)
    assert m.ise(t, e) == pytest.approx(D / 2, rel=1e-6)
    # ∫₀ᴰ t|sin ωt| dt over whole half-periods h, D = mh: Σ (jh·2h/π + h²/π) = D²/π
    assert m.itae(t, e) == pytest.approx(D**2 / math.pi, rel=1e-6)


def test_error_metrics_of_constant_and_ramp() -> None:
    D, n = 2.0, 20_000
    t = np.linspace(0.0, D, n + 1)
    c = -0.3
    e = np.full_like(t, c)
    assert m.rmse(t, e) == pytest.approx(abs(c), rel=1e-14)
    assert m.iae(t, e) == pytest.approx(abs(c) * D, rel=1e-13)
    assert m.ise(t, e) == pytest.approx(c**2 * D, rel=1e-13)
    assert m.itae(t, e) == pytest.approx(abs(c) * D**2 / 2, rel=1e-12)  # trapezoid exact
    a = 1.5
    e = a * t
    # sample mean of (a·k·dt)² over k = 0..n is a²D²(2n+1)/(6n)
    assert m.rmse(t, e) == pytest.approx(a * D * math.sqrt((2 * n + 1) / (6 * n)), rel=1e-12)
    assert m.rmse(t, e) == pytest.approx(a * D / math.sqrt(3), rel=1e-4)
    assert m.iae(t, e) == pytest.approx(a * D**2 / 2, rel=1e-12)
    assert m.ise(t, e) == pytest.approx(a**2 * D**3 / 3, rel=1e-8)
    assert m.itae(t, e) == pytest.approx(a * D**3 / 3, rel=1e-8)
    # a ramp through zero: |e| matters (∫|a(t − D/2)| = aD²/4)
    e = a * (t - D / 2)
    assert m.iae(t, e) == pytest.approx(a * D**2 / 4, rel=1e-8)
    assert m.mae(t, e) == pytest.approx(a * D / 4, rel=1e-4)
    assert m.max_abs_error(t, e) == pytest.approx(a * D / 2, rel=1e-14)


def test_steady_state_error_uses_the_tail() -> None:
    t = np.linspace(0.0, 10.0, 10_001)
    e = np.where(t < 9.0, 5.0, -0.2)
    assert m.steady_state_error(t, e) == pytest.approx(0.2, rel=1e-14)  # tail: t >= 9
    # tail 0.2: t >= 8, 1000 samples of 5 and 1001 of −0.2
    assert m.steady_state_error(t, e, tail=0.2) == pytest.approx(
        (1000 * 5.0 + 1001 * 0.2) / 2001, rel=1e-12
    )


# --------------------------------------------------------------------------------------------
# effort metrics
# --------------------------------------------------------------------------------------------


def test_effort_of_constant_torque() -> None:
    D = 1.5
    t = np.linspace(0.0, D, 1501)
    tau = np.tile([2.0, -3.0, 0.5], (t.size, 1))
    np.testing.assert_allclose(m.control_energy(t, tau), [4.0 * D, 9.0 * D, 0.25 * D], rtol=1e-13)
    np.testing.assert_allclose(m.rms_tau(t, tau), [2.0, 3.0, 0.5], rtol=1e-14)
    np.testing.assert_allclose(m.peak_tau(t, tau), [2.0, 3.0, 0.5], rtol=1e-14)
    np.testing.assert_array_equal(m.chattering(t, tau), np.zeros(3))
    np.testing.assert_array_equal(m.chattering_hf_share(t, tau, 10.0), np.zeros(3))


@pytest.mark.parametrize(("A", "f"), [(1.0, 5.0), (20.0, 13.0), (0.3, 50.0)])
def test_chattering_of_square_wave(A: float, f: float) -> None:
    D = 2.0
    t = np.linspace(0.0, D, 20_001)
    phase = 0.123  # keeps the jumps off the grid points and off the ends
    tau = A * (-1.0) ** np.floor(2.0 * f * (t + phase))
    # 2f jumps of size 2A per second
    assert m.chattering(t, tau) == pytest.approx(4.0 * A * f, rel=1e-12)


def test_chattering_of_smooth_signal_is_mean_abs_derivative() -> None:
    t = np.linspace(0.0, 1.0, 100_001)
    tau = 3.0 * np.sin(2 * np.pi * 4.0 * t)  # total variation 4 periods · 4·3
    assert m.chattering(t, tau) == pytest.approx(48.0, rel=1e-8)


@pytest.mark.parametrize("level", [0.2, 0.5, 0.9])
def test_saturation_fraction_of_clipped_sine(level: float) -> None:
    n = 200_000
    t = np.arange(n) / n  # one period, uniform phase
    tau = np.clip(np.sin(2 * np.pi * t), -level, level)
    expected = 1.0 - (2.0 / math.pi) * math.asin(level)
    # sample fraction of an interval set with 4 ends: within 4/n
    assert m.saturation_fraction(t, tau, level) == pytest.approx(expected, abs=4.0 / n)
    assert m.saturation_fraction(t, tau, 2.0 * level) == 0.0
    per_joint = m.saturation_fraction(t, np.column_stack([tau, tau]), [level, 10.0])
    assert per_joint[0] == pytest.approx(expected, abs=4.0 / n)
    assert per_joint[1] == 0.0


@pytest.mark.parametrize(
    ("n", "f_cut", "f2"), [(4000, 50.0, 100.0), (4000, 199.0, 250.0), (4001, 50.0, 100.0)]
)
def test_hf_share_of_two_sines(n: int, f_cut: float, f2: float) -> None:
    dt = 1e-3
    t = np.arange(n) * dt  # n = 4000: bins at k/4 Hz, both sines on a bin
    f1, a1, a2 = 5.0, 3.0, 0.5
    tau = 7.0 + a1 * np.sin(2 * np.pi * f1 * t) + a2 * np.sin(2 * np.pi * f2 * t + 0.4)
    share = float(m.chattering_hf_share(t, tau, f_cut))
    expected = a2**2 / (a1**2 + a2**2)  # powers a²/2 each
    if n == 4000:  # on-bin: exact by Parseval
        assert share == pytest.approx(expected, rel=1e-10)
    else:  # one extra sample: off-bin, a little leakage across f_cut
        assert share == pytest.approx(expected, rel=2e-2)
        assert share != pytest.approx(expected, rel=1e-10)


def test_hf_share_counts_the_nyquist_bin_once() -> None:
    n, dt = 1000, 1e-3
    t = np.arange(n) * dt
    a1, a2 = 2.0, 0.3
    # (−1)^k is the Nyquist frequency 500 Hz, mean square a2²; the sine has mean square a1²/2
    tau = a1 * np.sin(2 * np.pi * 10.0 * t) + a2 * (-1.0) ** np.arange(n)
    expected = a2**2 / (a1**2 / 2 + a2**2)
    assert m.chattering_hf_share(t, tau, 400.0) == pytest.approx(expected, rel=1e-10)


# --------------------------------------------------------------------------------------------
# windows
# --------------------------------------------------------------------------------------------


def test_window_selects_inclusive_samples_despite_rounding() -> None:
    t = np.arange(0, 21) * 0.1  # t[3] = 0.30000000000000004, t[7] = 0.7000000000000001
    e = np.arange(21, dtype=float)
    assert m.max_abs_error(t, e, window=(0.3, 0.7)) == 7.0
    assert m.mae(t, e, window=(0.3, 0.7)) == pytest.approx(5.0)  # mean of 3..7
    assert m.iae(t, e, window=(0.3, 0.7)) == pytest.approx(0.4 * 5.0)


def test_every_metric_on_a_window_equals_the_metric_on_the_slice() -> None:
    rng = np.random.default_rng(20250104)
    t = np.linspace(0.0, 5.0, 5001)
    e = rng.normal(size=(t.size, 3))
    tau = rng.normal(size=(t.size, 3)) * 10
    win = (0.5, 2.5)
    sl = slice(500, 2501)
    ts = t[sl]
    for f in (m.rmse, m.mae, m.max_abs_error, m.iae, m.ise, m.steady_state_error):
        np.testing.assert_array_equal(f(t, e, window=win), f(ts, e[sl]))
    for g in (m.control_energy, m.rms_tau, m.peak_tau, m.chattering):
        np.testing.assert_array_equal(g(t, tau, window=win), g(ts, tau[sl]))
    np.testing.assert_array_equal(
        m.chattering_hf_share(t, tau, 100.0, window=win), m.chattering_hf_share(ts, tau[sl], 100.0)
    )
    # ITAE and step times count from the window start: shifting the clock changes nothing
    np.testing.assert_allclose(m.itae(t, e, window=win), m.itae(ts - 0.5, e[sl]), rtol=1e-12)
    y = np.where(t < 0.5, 0.0, first_order(t - 0.5, 0.1))
    assert m.settling_time(t, y, 1.0, 0.0, window=(0.5, 5.0)) == pytest.approx(
        0.1 * math.log(50.0), abs=1e-5
    )
    assert m.rise_time(t, y, 1.0, window=(0.5, 5.0)) == pytest.approx(0.1 * math.log(9), abs=1e-5)
    # the window also cuts what overshoot can see
    bump = np.where((t > 3.0) & (t < 3.1), 1.5, y)
    assert m.overshoot(t, bump, 1.0, 0.0) == pytest.approx(50.0)
    assert m.overshoot(t, bump, 1.0, 0.0, window=(0.0, 2.9)) == 0.0


# --------------------------------------------------------------------------------------------
# summary
# --------------------------------------------------------------------------------------------


def test_names_and_units() -> None:
    assert m.METRIC_NAMES == (
        "rmse", "mae", "max_abs_error", "iae", "ise", "itae", "settling_time", "overshoot",
        "rise_time", "steady_state_error", "control_energy", "rms_tau", "peak_tau", "chattering",
        "saturation_fraction", "limit_depth", "limit_fraction",
    )
    assert tuple(m.UNITS) == m.METRIC_NAMES
    assert m.UNITS["overshoot"] == "%"
    assert m.UNITS["settling_time"] == "s"


def _set_point_run() -> tuple[np.ndarray, ...]:
    t = np.linspace(0.0, 3.0, 3001)
    q0 = np.array([0.0, 0.1, 0.35])
    qf = np.array([math.pi / 3, 0.5, 0.75])
    Ts = np.array([0.05, 0.08, 0.1])
    q = q0 + (qf - q0) * first_order(t[:, None], Ts[None, :])
    q_d = np.tile(qf, (t.size, 1))
    tau = np.column_stack([np.cos(t), 2 * np.sin(3 * t), np.full_like(t, 4.0)])
    return t, q, q_d, q0, qf, Ts, tau


def test_summary_set_point_matches_step_functions() -> None:
    t, q, q_d, q0, qf, Ts, tau = _set_point_run()
    e = q_d - q
    s = m.summary(t, e, tau, q=q, q_d=q_d, q0=q0, tau_max=[1.0, 10.0, 4.0])
    assert tuple(s) == m.METRIC_NAMES
    np.testing.assert_allclose(s["settling_time"], Ts * math.log(50.0), atol=1e-5)
    np.testing.assert_allclose(s["settling_time"], m.settling_time(t, q, qf, q0), rtol=1e-12)
    np.testing.assert_allclose(s["rise_time"], Ts * math.log(9.0), atol=1e-5)
    np.testing.assert_array_equal(s["overshoot"], np.zeros(3))
    np.testing.assert_array_equal(s["rmse"], m.rmse(t, e))
    np.testing.assert_array_equal(s["chattering"], m.chattering(t, tau))
    np.testing.assert_array_equal(s["steady_state_error"], m.steady_state_error(t, e))
    # |cos| reaches 1 only at t = 0 of 3001 samples; 4.0 constant saturates everywhere
    np.testing.assert_allclose(s["saturation_fraction"], [1 / 3001, 0.0, 1.0])
    for v in s.values():
        assert v.shape == (3,)
    # q or q_d alone is enough; without tau_max, saturation is NaN; without q, step metrics NaN
    for kwargs in ({"q": q, "q0": q0}, {"q_d": q_d, "q0": q0}):
        s2 = m.summary(t, e, tau, **kwargs)
        np.testing.assert_allclose(s2["settling_time"], s["settling_time"], rtol=1e-12)
        assert np.all(np.isnan(s2["saturation_fraction"]))
    s3 = m.summary(t, e, tau)
    for key in ("settling_time", "overshoot", "rise_time", "saturation_fraction"):
        assert np.all(np.isnan(s3[key]))
    np.testing.assert_array_equal(s3["iae"], s["iae"])


def test_summary_tracking_settles_on_error_relative_to_excursion() -> None:
    t = np.linspace(0.0, 4.0, 4001)
    A = np.array([math.pi / 6, 0.15, 0.15])
    offset = np.array([0.0, 0.375, 0.60])
    q_d = offset + A * np.sin(2 * np.pi * t)[:, None]
    E0, T = 0.05, 0.2
    e = E0 * np.exp(-t / T)[:, None] * np.ones(3)
    q = q_d - e
    tau = np.zeros_like(q)
    s = m.summary(t, e, tau, q=q, q_d=q_d, q0=offset)
    # S = max |q_d − q0| = A; settled when E0 e^{−t/T} = 0.02 A
    np.testing.assert_allclose(s["settling_time"], T * np.log(E0 / (0.02 * A)), atol=1e-5)
    # a window opening at 1 s: recovery counted from there, initial value q(1 s)
    s_w = m.summary(t, e, tau, q=q, q_d=q_d, window=(1.0, 4.0))
    y0 = q[1000]
    S = np.max(np.abs(q_d[1000:] - y0), axis=0)
    expected = np.maximum(T * np.log(E0 / (0.02 * S)) - 1.0, 0.0)
    np.testing.assert_allclose(s_w["settling_time"], expected, atol=1e-5)


def test_summary_single_channel() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    q = first_order(t, 0.1)
    s = m.summary(t, 1.0 - q, np.ones_like(t), q=q, tau_max=2.0)
    for v in s.values():
        assert v.shape == ()
    assert s["settling_time"] == pytest.approx(0.1 * math.log(50.0), abs=1e-5)
    assert s["saturation_fraction"] == 0.0


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------

T3 = np.linspace(0.0, 1.0, 11)
E3 = np.zeros((11, 3))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: m.rmse(T3, E3[:10]), r"e: expected len\(t\) = 11"),
        (lambda: m.rmse(T3[::-1], E3), "t: must be strictly increasing"),
        (lambda: m.rmse(np.r_[T3[:5], T3[4], T3[6:]], E3), "t: must be strictly increasing"),
        (lambda: m.rmse(np.r_[T3[:5], np.nan, T3[6:]], E3), "t: must be finite"),
        (lambda: m.rmse(T3[:1], E3[:1]), "t: need at least 2 samples"),
        (lambda: m.rmse(T3, np.zeros((11, 3, 1))), r"e: expected shape \(N,\) or \(N, C\)"),
        (lambda: m.iae(T3, np.where(T3 > 0.5, np.nan, 0.0)), r"e: must be finite.*e\[6\]"),
        (lambda: m.peak_tau(T3, np.full((11, 3), np.inf)), "tau: must be finite"),
        (lambda: m.rmse(T3, E3, window=(0.42, 0.48)), r"window: .* holds 0 sample"),
        (lambda: m.rmse(T3, E3, window=(0.5, 0.55)), r"window: .* holds 1 sample"),
        (lambda: m.rmse(T3, E3, window=(0.8, 0.2)), "window: need t_start < t_end"),
        (lambda: m.rmse(T3, E3, window=(0.0, np.nan)), "window: bounds must be finite"),
        (lambda: m.rmse(T3, E3, window=(0.0,)), r"window: expected None or \(t_start, t_end\)"),
        (lambda: m.settling_time(T3, E3, 1.0, band=0.0), r"band: must lie in \(0, 1\)"),
        (lambda: m.settling_time(T3, E3, [1.0, 2.0]), r"y_final: expected a scalar or shape"),
        (lambda: m.settling_time(T3, E3, 1.0, atol=-1.0), "atol: must be >= 0"),
        (lambda: m.overshoot(T3, E3, np.nan), "y_final: must be finite"),
        (lambda: m.rise_time(T3, E3, 1.0, rise=(0.9, 0.1)), "rise: need 0 <= lower < upper"),
        (lambda: m.steady_state_error(T3, E3, tail=0.0), r"tail: must lie in \(0, 1\]"),
        (lambda: m.saturation_fraction(T3, E3, 0.0), "tau_max: must be > 0"),
        (lambda: m.saturation_fraction(T3, E3, 1.0, tol=1.0), r"tol: must lie in \[0, 1\)"),
        (lambda: m.chattering_hf_share(T3, E3, 5.0), r"f_cut: must lie in \(0, 5.0"),
        (lambda: m.chattering_hf_share(T3**2, E3, 1.0), "t: chattering_hf_share needs a uniform"),
        (lambda: m.summary(T3, E3, E3[:, :2]), "tau: expected the shape of e"),
        (lambda: m.summary(T3, E3, E3, q=E3[:, 0]), "q: expected the shape of e"),
        (lambda: m.summary(T3, E3, E3, q_d=np.full((11, 3), np.nan)), "q_d: must be finite"),
        (lambda: m.summary(T3, E3, E3, q=E3, q0=[0.0, 1.0]), r"q0: expected a scalar or shape"),
    ],
)
def test_bad_input_raises_value_error_naming_the_argument(
    call: Callable[[], object], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        call()


def test_trapezoid_is_scipys_rule_bit_for_bit() -> None:
    from scipy.integrate import trapezoid as scipy_trapezoid

    rng = np.random.default_rng(0)
    for n in (2, 5, 1001):
        x = np.sort(rng.uniform(0.0, 1.0, n))
        y = rng.standard_normal((n, 3))
        assert np.array_equal(m.trapezoid(y, x), scipy_trapezoid(y, x, axis=0))
        assert np.array_equal(m.trapezoid(y[:, 0], x), scipy_trapezoid(y[:, 0], x))


def test_summary_has_no_step_metrics_on_a_moving_reference() -> None:
    t = np.linspace(0.0, 5.0, 5001)
    qd = np.column_stack([np.sin(2 * np.pi * t), np.full_like(t, 0.5), 0.2 * t])
    q = qd - 0.01 * np.exp(-t)[:, None]          # tracking error decaying from 1 cm
    s = m.summary(t, qd - q, np.zeros_like(q), q=q, q_d=qd, q0=np.zeros(3))
    # joints 1 and 3 move: no overshoot or rise time; joint 2 is a set-point step 0 → 0.5
    assert np.isnan(s["overshoot"][[0, 2]]).all() and np.isnan(s["rise_time"][[0, 2]]).all()
    assert s["overshoot"][1] == m.overshoot(t, q[:, 1], 0.5, 0.0)
    assert s["rise_time"][1] == m.rise_time(t, q[:, 1], 0.5, 0.0)
    assert np.isfinite(s["settling_time"]).all()
