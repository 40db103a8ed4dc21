"""What enters and leaves the closed loop of :mod:`cyltrack.sim`: disturbances, saturation,
delay, measurement noise, argument validation, and the saved result.

Reference values are closed forms evaluated here with numpy (a step, a pulse, a sine, a ramp on
the grid t_k = k·Δ; the exact double-integrator response to held inputs), never the simulator's
own output.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

import cyltrack as ct
from cyltrack.control.abi import compile_law
from cyltrack.control.base import Controller, Gains
from cyltrack.control.pd_gravity import PDGravity
from cyltrack.model.params import P_G, P_M2, P_M3, P_MP
from cyltrack.reference import Constant, Sinusoid
from cyltrack.sim import (
    BandLimitedNoise,
    MeasurementNoise,
    Pulse,
    Ramp,
    Result,
    Sine,
    Step,
    simulate,
)
from cyltrack.sim.simulate import prepare

DT = 1e-3

# --------------------------------------------------------------------------------------------
# a probe law: open-loop torques, and a copy of what it measured


@dataclass(frozen=True)
class ProbeGains(Gains):
    """τ_j(t) = offset_j + amp_j sin(2π·freq·t) [N·m, N, N], plus Ĝ2 on joint 2."""

    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    amp: tuple[float, float, float] = (0.0, 0.0, 0.0)
    freq: float = 1.0


@compile_law
def probe_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    s = math.sin(2.0 * math.pi * gains[6] * t)
    for lane in range(q.shape[1]):
        for j in range(3):
            tau_out[j, lane] = gains[j] + gains[3 + j] * s
            diag[j, lane] = q[j, lane]
            diag[3 + j, lane] = qd[j, lane]
        tau_out[1, lane] += (model[P_M2] + model[P_M3] + model[P_MP]) * model[P_G]


class Probe(Controller):
    name = "test-probe"
    gains_type = ProbeGains
    law = staticmethod(probe_law)
    diag_names = ("q1_seen", "q2_seen", "q3_seen", "qd1_seen", "qd2_seen", "qd3_seen")


ARM = ct.CylindricalArm()
HOME = Constant((0.0, 0.4, 0.6))


def _grid(duration: float) -> np.ndarray:
    return np.arange(round(duration / DT) + 1) * DT


# --------------------------------------------------------------------------------------------
# 6. disturbances


def test_step_on_joint3_from_the_sample_at_onset() -> None:
    res = simulate(ARM, Probe(), HOME, 1.0, disturbance=Step(3, 40.0, onset=0.5))
    k0 = 500
    assert res.t[k0] == 0.5
    np.testing.assert_array_equal(res.d[:k0], 0.0)
    np.testing.assert_array_equal(res.d[k0:, 2], 40.0)
    np.testing.assert_array_equal(res.d[:, :2], 0.0)


@pytest.mark.parametrize("onset", [0.1, 0.3, 0.7, 0.123, 0.999])
def test_step_onset_lands_on_its_sample(onset: float) -> None:
    end = round(onset + 0.2, 12)  # the decimal end, not onset + 0.2 in binary
    d = Step(2, -3.0, onset=onset, end=end).sample(_grid(1.5))
    active = np.flatnonzero(d[:, 1])
    assert active[0] == round(onset / DT)
    assert active.size == 200


def test_disturbance_enters_the_plant_and_is_held() -> None:
    """The free joint 3 (θ̇1 = 0, no friction) with a step: m3 q̈3 = d, held per period."""
    amp, onset, T = 40.0, 0.25, 0.5
    res = simulate(ARM, Probe(), HOME, T, disturbance=Step(3, amp, onset=onset))
    m = ARM.params.m3
    t = res.t
    tl = np.clip(t - onset, 0.0, None)
    np.testing.assert_allclose(res.q[:, 2], 0.6 + amp * tl**2 / (2 * m), rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.qd[:, 2], amp * tl / m, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(res.tau[:, 2], 0.0)


def test_pulse_values_inside_its_window() -> None:
    t = _grid(1.0)
    d = Pulse(1, 7.5, onset=0.2, width=0.0505).sample(t)[:, 0]
    # the window [0.2, 0.2505) holds the samples 200 … 250, away from any rounding tie
    expected = np.where((np.arange(t.size) >= 200) & (np.arange(t.size) <= 250), 7.5, 0.0)
    np.testing.assert_array_equal(d, expected)


def test_pulse_width_is_a_whole_number_of_periods() -> None:
    t = _grid(1.0)
    for onset in (0.1, 0.13, 0.2, 0.5):
        d = Pulse(3, 1.0, onset=onset, width=0.05).sample(t)[:, 2]
        active = np.flatnonzero(d)
        assert active[0] == round(onset / DT)
        assert active.size == 50, (onset, active.size)


def test_sine_and_ramp_closed_forms() -> None:
    t = _grid(2.0)
    sine = Sine(2, 12.0, frequency=3.0, onset=0.4, end=1.6, phase=0.3).sample(t)[:, 1]
    on = (t >= 0.4) & (t < 1.6)
    np.testing.assert_allclose(sine, np.where(on, 12.0 * np.sin(2 * np.pi * 3.0 * (t - 0.4)
                                                               + 0.3), 0.0),
                               rtol=0, atol=1e-13)
    assert sine[400] == pytest.approx(12.0 * math.sin(0.3), abs=1e-13)
    ramp = Ramp(1, -5.0, onset=1.0).sample(t)[:, 0]
    np.testing.assert_allclose(ramp, np.where(t >= 1.0, -5.0 * (t - 1.0), 0.0), rtol=0,
                               atol=1e-13)


def test_disturbance_list_adds_up() -> None:
    items = [Step(3, 10.0, onset=0.2), Sine(3, 2.0, frequency=5.0), Ramp(1, 1.0, onset=0.5),
             Pulse(2, -4.0, onset=0.3, width=0.1005)]
    res = simulate(ARM, Probe(), HOME, 1.0, disturbance=items)
    t = res.t
    total = sum(item.sample(t) for item in items)
    np.testing.assert_array_equal(res.d, total)
    assert res.config["disturbance"][0] == {"kind": "step", "joint": 3, "amplitude": 10.0,
                                            "onset": 0.2, "end": None}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_band_limited_noise_std_and_spectrum(seed: int,
                                             record_figure: Callable[[str, float],
                                                                     None]) -> None:
    std, band = 3.0, 10.0
    t = _grid(20.0)
    d = BandLimitedNoise(2, std=std, bandwidth=band).sample(t, np.random.default_rng(seed))
    x = d[:, 1]
    np.testing.assert_array_equal(d[:, [0, 2]], 0.0)
    # variance of the random-phase multisine: n·(std·√(2/n))²/2 = std²
    assert np.std(x) == pytest.approx(std, rel=0.1)
    # power above the bandwidth (Blackman window; its leakage ~1e-10 at 10 bins away)
    X = np.abs(np.fft.rfft(x * np.blackman(x.size))) ** 2
    f = np.fft.rfftfreq(x.size, DT)
    above = float(X[f > band + 0.5].sum() / X.sum())
    record_figure(f"BandLimitedNoise fraction of power above bandwidth + 0.5 Hz (seed {seed})",
                  above)
    assert above < 1e-8
    # the test can tell: a white sequence of the same std puts most power above 10 Hz
    w = np.random.default_rng(seed).standard_normal(x.size) * std
    W = np.abs(np.fft.rfft(w * np.blackman(w.size))) ** 2
    assert W[f > band + 0.5].sum() / W.sum() > 0.9


def test_band_limited_noise_respects_onset() -> None:
    d = BandLimitedNoise(1, std=1.0, bandwidth=5.0, onset=0.3).sample(_grid(1.0),
                                                                        np.random.default_rng(3))
    assert np.all(d[:300] == 0.0)
    assert np.count_nonzero(d[300:, 0]) > 600


# --------------------------------------------------------------------------------------------
# 6b. saturation and delay


def _varying_probe() -> Probe:
    # peaks 150 N·m, 355 + 1200 N, 450 N: beyond the arm's tau_max = (100, 1000, 300) part of
    # the time
    return Probe(offset=(0.0, 0.0, -50.0), amp=(150.0, 1200.0, 400.0), freq=2.0)


def test_saturation_arm_clips_applied_but_not_commanded() -> None:
    res = simulate(ARM, _varying_probe(), HOME, 1.0, saturation="arm",
                   bounds={"q": 1e6, "qd": 1e6})
    lim = np.asarray(ARM.params.tau_max)
    np.testing.assert_array_equal(res.tau, np.clip(res.tau_cmd, -lim, lim))
    assert np.all(np.abs(res.tau) <= lim)
    for j in range(3):
        assert np.any(np.abs(res.tau_cmd[:, j]) > lim[j]), j
    # τ_cmd is the law's unclipped output
    s = np.sin(2 * np.pi * 2.0 * res.t[:-1])
    g2 = (ARM.params.m2 + ARM.params.m3) * ARM.params.g
    np.testing.assert_allclose(res.tau_cmd[:-1, 1], 1200.0 * s + g2, rtol=0, atol=1e-10)
    assert res.config["saturation"] == list(lim)


def test_saturation_custom_limits() -> None:
    lim = np.array([10.0, 500.0, 20.0])
    res = simulate(ARM, _varying_probe(), HOME, 0.5, saturation=tuple(lim),
                   bounds={"q": 1e6, "qd": 1e6})
    np.testing.assert_array_equal(res.tau, np.clip(res.tau_cmd, -lim, lim))


@pytest.mark.parametrize("delay", [1, 3, 10])
def test_delay_applies_the_command_from_d_periods_ago(delay: int) -> None:
    res = simulate(ARM, _varying_probe(), HOME, 0.5, delay_steps=delay,
                   bounds={"q": 1e6, "qd": 1e6})
    n = res.t.size - 1
    np.testing.assert_array_equal(res.tau[:delay], 0.0)
    np.testing.assert_array_equal(res.tau[delay:n], res.tau_cmd[:n - delay])
    # the last row repeats the last applied torque (the law is not called at t_n)
    np.testing.assert_array_equal(res.tau[n], res.tau[n - 1])


def test_delay_then_saturation() -> None:
    lim = np.asarray(ARM.params.tau_max)
    res = simulate(ARM, _varying_probe(), HOME, 0.5, delay_steps=2, saturation="arm",
                   bounds={"q": 1e6, "qd": 1e6})
    n = res.t.size - 1
    np.testing.assert_array_equal(res.tau[2:n], np.clip(res.tau_cmd[:n - 2], -lim, lim))


def test_delay_zero_is_no_delay() -> None:
    res = simulate(ARM, _varying_probe(), HOME, 0.2, bounds={"q": 1e6, "qd": 1e6})
    np.testing.assert_array_equal(res.tau, res.tau_cmd)


# --------------------------------------------------------------------------------------------
# 7. measurement noise: the law sees q + n, the record is the true state


def test_measurement_noise_reaches_the_law_only() -> None:
    noise = MeasurementNoise(q_std=(1e-3, 2e-3, 3e-3), qd_std=(1e-2, 2e-2, 3e-2))
    ctrl = _varying_probe()
    res = simulate(ARM, ctrl, HOME, 2.0, noise=noise, seed=11, bounds={"q": 1e6, "qd": 1e6})
    clean = simulate(ARM, ctrl, HOME, 2.0, seed=11, bounds={"q": 1e6, "qd": 1e6})
    # the probe's torque ignores q, so the true trajectory is the noise-free one, bit for bit
    np.testing.assert_array_equal(res.q, clean.q)
    np.testing.assert_array_equal(res.qd, clean.qd)
    n = res.t.size - 1
    seen_q = np.column_stack([res.diag[f"q{j}_seen"] for j in (1, 2, 3)])
    seen_qd = np.column_stack([res.diag[f"qd{j}_seen"] for j in (1, 2, 3)])
    # the law saw exactly q_k + n_q[k], with n_q the run's seeded draw
    prep = prepare(ARM, ctrl, HOME, 2.0, noise=noise, seed=11)
    np.testing.assert_array_equal(seen_q[:n], res.q[:n] + prep.Nq[:n])
    np.testing.assert_array_equal(seen_qd[:n], res.qd[:n] + prep.Nqd[:n])
    np.testing.assert_allclose(np.std(seen_q[:n] - res.q[:n], axis=0), noise.q_std, rtol=0.1)
    np.testing.assert_allclose(np.std(seen_qd[:n] - res.qd[:n], axis=0), noise.qd_std,
                               rtol=0.1)
    assert res.config["noise"] == {"q_std": [1e-3, 2e-3, 3e-3], "qd_std": [1e-2, 2e-2, 3e-2]}


def test_measurement_noise_changes_a_feedback_loop(record_figure: Callable[[str, float],
                                                                          None]) -> None:
    ref = Sinusoid((math.pi / 6, 0.15, 0.15), 1.0, offset=(0.0, 0.375, 0.6))
    noise = MeasurementNoise(q_std=(1e-4, 1e-4, 1e-4))
    noisy = simulate(ARM, PDGravity(), ref, 0.5, noise=noise, seed=1)
    clean = simulate(ARM, PDGravity(), ref, 0.5)
    assert not np.array_equal(noisy.tau_cmd, clean.tau_cmd)
    # the recorded state is the true one, not the measurement: its second difference is
    # Δ²·q̈ of the plant under the applied torques (to O(Δ² × the jump of q̈ at t_k)), while a
    # noisy record would show second differences of √6·1e-4 ≈ 2.4e-4
    q, qd, tau, n = noisy.q, noisy.qd, noisy.tau, noisy.t.size - 1
    dd = q[2:] - 2 * q[1:-1] + q[:-2]
    qdd = np.array([0.5 * (ARM.forward_dynamics(q[k], qd[k], tau[k - 1])
                           + ARM.forward_dynamics(q[k], qd[k], tau[k])) for k in range(1, n)])
    gap = float(np.max(np.abs(dd - DT**2 * qdd)))
    record_figure("noisy loop: |Δ²q − Δ² q̈| max (true-state check)", gap)
    assert gap < 1e-7


# --------------------------------------------------------------------------------------------
# 8. bad input is a ValueError naming the argument and the constraint


class _TwoColumnReference:
    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z = np.zeros((np.asarray(t).size, 2))
        return z, z, z


class _NaNReference:
    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q = np.zeros((np.asarray(t).size, 3))
        q[5, 1] = np.nan
        return q, q * 0, q * 0


BAD_RUNS: list[tuple[dict[str, Any], str]] = [
    ({"reference": _TwoColumnReference()}, r"reference: q_d must have shape \(101, 3\)"),
    ({"reference": _NaNReference()}, r"reference: q_d is not finite at t = 0\.005"),
    ({"reference": np.zeros(3)}, r"reference: expected .*sample"),
    ({"dt_control": 0.0}, r"dt_control: must be > 0"),
    ({"dt_control": -1e-3}, r"dt_control: must be > 0"),
    ({"dt_control": math.nan}, r"dt_control: must be finite"),
    ({"substeps": 0}, r"substeps: must be an integer >= 1"),
    ({"substeps": 2.0}, r"substeps: must be an integer >= 1"),
    ({"substeps": 1.5}, r"substeps: must be an integer >= 1"),
    ({"substeps": True}, r"substeps: must be an integer >= 1"),
    ({"duration": 0.1005}, r"duration: must be a whole multiple of dt_control"),
    ({"duration": 0.0}, r"duration: must be > 0"),
    ({"delay_steps": -1}, r"delay_steps: must be an integer >= 0"),
    ({"delay_steps": 1.0}, r"delay_steps: must be an integer >= 0"),
    ({"bounds": {"x": 1.0}}, r"bounds: unknown key\(s\) \['x'\]"),
    ({"bounds": {"q": -1.0}}, r"bounds\['q'\]: must be > 0"),
    ({"plant": ct.PaperArm()}, r"plant: expected CylindricalArm"),
    ({"nominal": ct.PaperArm()}, r"nominal: expected CylindricalArm"),
    ({"controller": "pd"}, r"controller: expected"),
    ({"q0": (0.0, 0.4)}, r"q0: expected shape \(3,\)"),
    ({"q0": (0.0, math.nan, 0.6)}, r"q0: must be finite"),
    ({"qd0": np.zeros((3, 1))}, r"qd0: expected shape \(3,\)"),
    ({"saturation": "motor"}, r"saturation: must be None, 'arm' or 3 limits"),
    ({"saturation": (100.0, -1.0, 100.0)}, r"saturation: joint 2 must be > 0"),
    ({"noise": (1e-3, 1e-3, 1e-3)}, r"noise: expected MeasurementNoise"),
    ({"disturbance": [Step(3, 1.0), "kick"]}, r"disturbance\[1\]: expected Step"),
    ({"on_divergence": "ignore"}, r"on_divergence: must be 'stop' or 'raise'"),
]


@pytest.mark.parametrize(("change", "message"), BAD_RUNS,
                         ids=[f"{next(iter(c))}-{i}" for i, (c, _) in enumerate(BAD_RUNS)])
def test_bad_run_arguments_raise_value_error(change: dict[str, Any], message: str) -> None:
    kwargs: dict[str, Any] = {"plant": ARM, "controller": PDGravity(), "reference": HOME,
                              "duration": 0.1}
    kwargs.update(change)
    with pytest.raises(ValueError, match=message):
        simulate(**kwargs)


@pytest.mark.parametrize(("build", "message"), [
    (lambda: PDGravity(kp=(math.nan, 1.0, 1.0)), r"PDGravityGains\.kp: must be finite"),
    (lambda: PDGravity(kd=(1.0, -1.0, 1.0)), r"PDGravityGains\.kd: must be >= 0"),
    (lambda: PDGravity(kp=(1.0, 2.0)), r"PDGravityGains\.kp: expected 3 per-joint numbers"),
    (lambda: PDGravity(ki=1.0), r"unknown gain\(s\) \['ki'\]"),
    (lambda: Step(4, 1.0), r"joint: must be 1, 2 or 3"),
    (lambda: Step(3, math.inf), r"amplitude: must be finite"),
    (lambda: Step(3, 1.0, onset=0.5, end=0.4), r"end: must be after onset"),
    (lambda: Step(3, 1.0, onset=-0.1), r"onset: must be >= 0"),
    (lambda: Pulse(3, 1.0, onset=0.1, width=0.0), r"width: must be > 0"),
    (lambda: Sine(3, 1.0, frequency=0.0), r"frequency: must be > 0"),
    (lambda: Ramp(3, math.nan), r"slope: must be finite"),
    (lambda: BandLimitedNoise(3, std=-1.0, bandwidth=1.0), r"std: must be >= 0"),
    (lambda: BandLimitedNoise(3, std=1.0, bandwidth=0.0), r"bandwidth: must be > 0"),
    (lambda: BandLimitedNoise(3, std=1.0, bandwidth=1.0, n=0), r"n: must be an integer >= 1"),
    (lambda: MeasurementNoise(q_std=(0.0, -1e-3, 0.0)), r"q_std: joint 2 must be >= 0"),
    (lambda: MeasurementNoise(qd_std=(0.0, 0.0)), r"qd_std: expected shape \(3,\)"),
])
def test_bad_component_arguments_raise_value_error(build: Callable[[], object],
                                                   message: str) -> None:
    with pytest.raises(ValueError, match=message):
        build()


@pytest.mark.parametrize("n", [1.5, True])
def test_band_limited_noise_rejects_non_integer_n(n: Any) -> None:
    with pytest.raises(ValueError, match=r"n: "):
        BandLimitedNoise(3, std=1.0, bandwidth=1.0, n=n).sample(_grid(0.1),
                                                                np.random.default_rng(0))


# --------------------------------------------------------------------------------------------
# 10. the result as a table and on disk

COLUMNS = (["t"] + [f"{name}{j}" for name in ("q", "qd", "q_d", "qd_d", "qdd_d", "e", "tau",
                                              "tau_cmd", "d") for j in (1, 2, 3)]
           + list(Probe.diag_names))


def _saved_run() -> Result:
    ref = Sinusoid((math.pi / 6, 0.15, 0.15), 1.0, offset=(0.0, 0.375, 0.6))
    return simulate(ARM, _varying_probe(), ref, 0.3, seed=42,
                    disturbance=BandLimitedNoise(3, std=5.0, bandwidth=10.0),
                    bounds={"q": 1e6, "qd": 1e6})


def test_to_frame_columns_and_values() -> None:
    res = _saved_run()
    frame = res.to_frame()
    assert list(frame.columns) == COLUMNS
    assert len(frame) == res.t.size
    np.testing.assert_array_equal(frame["t"], res.t)
    for name in ("q", "qd", "q_d", "qd_d", "qdd_d", "e", "tau", "tau_cmd", "d"):
        for j in range(3):
            np.testing.assert_array_equal(frame[f"{name}{j + 1}"], getattr(res, name)[:, j])
    np.testing.assert_array_equal(frame["e2"], res.q_d[:, 1] - res.q[:, 1])
    np.testing.assert_array_equal(frame["q3_seen"], res.diag["q3_seen"])


def test_save_writes_csv_and_config(tmp_path: Path) -> None:
    res = _saved_run()
    out = res.save(tmp_path / "run")
    assert out == tmp_path / "run"
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "result.csv"]
    meta = json.loads((out / "config.json").read_text())
    assert meta["seed"] == 42
    assert meta["cyltrack_version"] == ct.__version__
    assert meta["divergence"] is None
    assert meta["dt_control"] == DT and meta["substeps"] == 1 and meta["duration"] == 0.3
    assert meta["controller"]["name"] == "test-probe"
    assert meta["disturbance"][0]["kind"] == "bandlimitednoise"
    back = pd.read_csv(out / "result.csv")
    assert list(back.columns) == COLUMNS
    # pandas writes floats with repr (17 significant digits) and its default parser reads them
    # back correctly rounded (pandas >= 3; "round_trip" precision before): the trip is exact
    np.testing.assert_array_equal(back[["q1", "q2", "q3"]].to_numpy(), res.q)
    np.testing.assert_array_equal(back["t"].to_numpy(), res.t)
    np.testing.assert_array_equal(back["q3_seen"].to_numpy(), res.diag["q3_seen"])


def test_save_rejects_unknown_format(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"fmt: must be 'csv' or 'parquet'"):
        _saved_run().save(tmp_path, fmt="xlsx")
