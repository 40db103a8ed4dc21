"""simulate_batch: rollout i of a batch is the single rollout with the same inputs, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cyltrack as ct
from cyltrack import metrics
from cyltrack.model.dynamics import accel_s
from cyltrack.sim import BandLimitedNoise, MeasurementNoise, Step
from cyltrack.sim.batch import BATCH_METRICS, result_metrics, simulate_batch
from cyltrack.sim.engine import LANES, ROW_X, _plant, bank, has_coulomb, rk4_lanes, rk4_step

ARM = ct.CylindricalArm()
REF = ct.reference.Sinusoid(amplitude=(math.pi / 6, 0.15, 0.15), frequency=1.0,
                            offset=(0, 0.375, 0.6))
T = 1.0


def _plants(n: int, seed: int = 3) -> list[ct.CylindricalArm]:
    rng = np.random.default_rng(seed)
    return [ARM.perturbed(rng, 0.3) for _ in range(n)]


def _batch_row(df, i: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    return df[df.rollout == i].sort_values("joint")[list(BATCH_METRICS)].to_numpy().T


@pytest.mark.parametrize("name", ["smc", "asmc-nn", "fsmc", "pid", "stsmc", "asmc-gain"])
def test_batch_rollout_equals_single_rollout_bit_for_bit(name: str) -> None:
    n = 6
    plants = _plants(n)
    scale = np.random.default_rng(5).uniform(0.5, 1.5, (n, 3))
    seeds = list(range(100, 100 + n))
    dist = [Step(3, 30.0, onset=0.3), BandLimitedNoise(2, std=5.0, bandwidth=3.0)]
    noise = MeasurementNoise(q_std=(1e-4, 1e-4, 1e-4), qd_std=(1e-3, 1e-3, 1e-3))
    ctrl = ct.control.make(name)
    df = simulate_batch(plants, ctrl, REF, T, nominal=ARM, seeds=seeds, disturbance_scale=scale,
                        disturbance=dist, noise=noise, chunk=4).to_frame()
    for i in range(n):
        single = ct.simulate(plants[i], ctrl, REF, T, nominal=ARM, seed=seeds[i],
                             disturbance=dist, noise=noise, disturbance_scale=scale[i])
        assert np.array_equal(_batch_row(df, i), result_metrics(single)), (name, i)


def test_batch_metrics_agree_with_the_metrics_module() -> None:
    plants = _plants(3)
    df = simulate_batch(plants, ct.control.make("smc"), REF, T, nominal=ARM,
                        window_start=0.5).to_frame()
    for i, plant in enumerate(plants):
        res = ct.simulate(plant, ct.control.make("smc"), REF, T, nominal=ARM)
        ref = metrics.summary(res.t, res.e, res.tau, q=res.q, q_d=res.q_d, window=(0.5, T))
        got = dict(zip(BATCH_METRICS, _batch_row(df, i), strict=True))
        for key in ("rmse", "max_abs_error", "iae", "ise", "itae", "control_energy", "rms_tau",
                    "peak_tau", "chattering"):
            np.testing.assert_allclose(got[key], ref[key], rtol=1e-12, atol=1e-15, err_msg=key)


def test_results_do_not_depend_on_the_chunk_size() -> None:
    plants = _plants(7)
    ctrl = ct.control.make("asmc-nn")
    a = simulate_batch(plants, ctrl, REF, T, nominal=ARM, seeds=list(range(7)), chunk=7)
    b = simulate_batch(plants, ctrl, REF, T, nominal=ARM, seeds=list(range(7)), chunk=2)
    a, b = a.to_frame(), b.to_frame()
    assert a.equals(b)


def test_diverging_rollouts_are_flagged_and_the_batch_finishes() -> None:
    # 2 nominal plants and 2 whose joint-3 pushes are 1e6 × larger than the actuator can hold
    plants = _plants(4)
    scale = np.array([[1, 1, 1], [1, 1, 1], [1, 1, 1e6], [1, 1, 1e6]], dtype=float)
    df = simulate_batch(plants, ct.control.make("smc"), REF, T, nominal=ARM,
                        disturbance=Step(3, 1e3, onset=0.2), disturbance_scale=scale,
                        bounds={"q": 50.0}).to_frame()
    div = df.groupby("rollout").diverged.first().to_numpy()
    assert div.tolist() == [False, False, True, True]
    bad = df[df.diverged]
    assert bad[list(BATCH_METRICS)].isna().all().all()
    assert (bad.divergence_joint == 3).all()
    assert (bad.divergence_time > 0.2).all() and (bad.divergence_time < T).all()
    assert df[~df.diverged][list(BATCH_METRICS)].notna().all().all()


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"seeds": [1, 2]}, "seeds: expected 3 seeds"),
    ({"disturbance_scale": np.ones((2, 3))}, "disturbance_scale: expected finite shape"),
    ({"chunk": 0}, "chunk: must be an integer >= 1"),
    ({"window_start": 5.0}, "window_start: must lie in"),
])
def test_bad_batch_input_raises_value_error(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        simulate_batch(_plants(3), ct.control.make("smc"), REF, T, nominal=ARM, **kwargs)


def test_no_plants_or_a_wrong_plant_is_rejected() -> None:
    with pytest.raises(ValueError, match="plants: need at least one plant"):
        simulate_batch([], ct.control.make("smc"), REF, T)
    with pytest.raises(ValueError, match=r"plants\[1\]: expected CylindricalArm"):
        simulate_batch([ARM, "arm"], ct.control.make("smc"), REF, T)  # type: ignore[list-item]


def test_a_shared_disturbance_gives_the_single_rollouts_too() -> None:
    # no per-rollout scale and no random disturbance: the batch passes the disturbance once
    plants = _plants(3)
    dist = Step(3, 30.0, onset=0.3)
    ctrl = ct.control.make("smc")
    df = simulate_batch(plants, ctrl, REF, T, nominal=ARM, disturbance=dist).to_frame()
    for i in range(3):
        single = ct.simulate(plants[i], ctrl, REF, T, nominal=ARM, disturbance=dist)
        assert np.array_equal(_batch_row(df, i), result_metrics(single)), i


# ---- lanes of rollouts (cyltrack.sim.engine): the lockstep loop behind simulate_batch ----

def _lane_plants(rng: np.random.Generator, coulomb: bool) -> np.ndarray:
    # perturbed masses, random viscous friction, and (optionally) Coulomb friction on some
    # joints of some lanes only, so both the tanh and the no-tanh branch of accel_s are taken
    rows = []
    for _ in range(LANES):
        fc = tuple(float(x) for x in rng.uniform(0.5, 5.0, 3) * (rng.random(3) < 0.6)) \
            if coulomb else (0.0, 0.0, 0.0)
        arm = ct.CylindricalArm(ARM.perturbed(rng, 0.3).params,
                                viscous=tuple(float(x) for x in rng.uniform(0.0, 3.0, 3)),
                                coulomb=fc, v_coulomb=float(rng.uniform(0.005, 0.05)))
        rows.append(arm.pack())
    return np.array(rows)


def _lane_states(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    X = np.column_stack([rng.uniform(-3, 3, LANES), rng.uniform(0.05, 0.7, LANES),
                         rng.uniform(0.3, 0.9, LANES), rng.normal(0, 2, (LANES, 3))])
    X[0, 3:] = 0.0  # one lane at rest: tanh(0) and the zero-velocity products
    return X, rng.normal(0, 100, (LANES, 3))


def test_per_rollout_disturbances_give_the_single_rollouts_bit_for_bit() -> None:
    """Each rollout its own disturbance (onsets, joints, a random one, none), with per-rollout
    scales and seeds: rollout i equals simulate with disturbance=disturbances[i]."""
    n = 5
    plants = _plants(n)
    dists = [Step(3, 30.0, onset=0.1), Step(3, 30.0, onset=0.45), None,
             [Step(2, -50.0, onset=0.2), BandLimitedNoise(3, std=4.0, bandwidth=5.0)],
             Step(1, 5.0, onset=0.0, end=0.5)]
    scale = np.random.default_rng(8).uniform(0.5, 1.5, (n, 3))
    seeds = list(range(40, 40 + n))
    ctrl = ct.control.make("smc")
    df = simulate_batch(plants, ctrl, REF, T, nominal=ARM, seeds=seeds, disturbance_scale=scale,
                        disturbances=dists, chunk=3).to_frame()
    for i in range(n):
        single = ct.simulate(plants[i], ctrl, REF, T, nominal=ARM, seed=seeds[i],
                             disturbance=dists[i], disturbance_scale=scale[i])
        assert np.array_equal(_batch_row(df, i), result_metrics(single)), i


def test_per_rollout_disturbances_are_checked() -> None:
    plants = _plants(3)
    ctrl = ct.control.make("smc")
    with pytest.raises(ValueError, match="disturbances: expected 3"):
        simulate_batch(plants, ctrl, REF, T, disturbances=[None, None])
    with pytest.raises(ValueError, match="not both"):
        simulate_batch(plants, ctrl, REF, T, disturbances=[None] * 3,
                       disturbance=Step(3, 1.0))
    with pytest.raises(ValueError, match=r"disturbances\[2\]: .*expected Step"):
        simulate_batch(plants, ctrl, REF, T, disturbances=[None, None, "kick"])


@pytest.mark.parametrize("coulomb", [False, True])
def test_a_lanes_parameters_read_from_the_bank_give_accel_s_of_its_packed_array(
        coulomb: bool) -> None:
    # the engine reads each lane's plant from the bank as a tuple; accel_s of that tuple must be
    # accel_s of the packed array, bit for bit, in every lane
    rng = np.random.default_rng(11)
    for _ in range(20):
        P = _lane_plants(rng, coulomb)
        X, U = _lane_states(rng)
        S = bank(P, X, U)
        assert has_coulomb(S, LANES) == bool(np.any(P[:, 10:13] != 0.0))
        for lane in range(LANES):
            p = _plant(S, LANES, lane)
            assert np.array_equal(np.array(p), P[lane]), lane
            got = accel_s(p, X[lane, 2], *X[lane, 3:], *U[lane])
            assert got == accel_s(P[lane], X[lane, 2], *X[lane, 3:], *U[lane]), lane


@pytest.mark.parametrize(("coulomb", "n", "L"), [(False, 1, LANES), (False, 3, 7),
                                                 (True, 4, LANES), (True, 2, 1)])
def test_rk4_over_lanes_equals_rk4_step_per_lane_bit_for_bit(coulomb: bool, n: int,
                                                              L: int) -> None:
    # whatever the lane count L, each lane ends where rk4_step applied n times takes its plant
    rng = np.random.default_rng(12)
    P = _lane_plants(rng, coulomb)[:L]
    X, U = _lane_states(rng)
    X, U = X[:L], U[:L]
    S = bank(P, X, U)
    h = 1e-3 / n
    for _ in range(5):
        rk4_lanes(S, L, h, n, has_coulomb(S, L), False)
        for lane in range(L):
            x = tuple(X[lane])
            for _ in range(n):
                x = rk4_step(P[lane], *x, *U[lane], h, True)
            X[lane] = x
        got = S[ROW_X * L:(ROW_X + 6) * L].reshape(6, L).T
        assert np.array_equal(got, X)
        assert np.all(X[:, 3:] != 0.0)  # the states did move


def test_lane_bank_rejects_wrong_shapes() -> None:
    with pytest.raises(ValueError, match=rf"X: expected shape \({LANES}, 6\)"):
        bank(np.zeros((LANES, 14)), np.zeros((LANES, 5)), np.zeros((LANES, 3)))


def _assert_batch_equals_singles(df, plants, ctrl, **kw) -> None:  # type: ignore[no-untyped-def]
    seeds = kw.pop("seeds", [None] * len(plants))
    scale = kw.pop("disturbance_scale", None)
    for i, plant in enumerate(plants):
        single = ct.simulate(plant, ctrl, REF, T, nominal=ARM, seed=seeds[i],
                             disturbance_scale=None if scale is None else scale[i], **kw)
        row = df[df.rollout == i].iloc[0]
        if single.divergence is None:
            assert not row.diverged, i
            assert np.array_equal(_batch_row(df, i), result_metrics(single)), i
        else:
            assert row.diverged, i
            assert row.divergence_time == single.divergence.time, i
            assert row.divergence_joint == single.divergence.joint, i
            assert row.divergence_reason == single.divergence.reason, i


@pytest.mark.parametrize("window_start", [0.001, 0.5, T - 0.002])
def test_a_metric_window_gives_the_single_rollouts_metrics_bit_for_bit(
        window_start: float) -> None:
    # the batch accumulates its metrics as it runs; from a window start w0 > 0 (down to the last
    # two samples) they must still equal trajectory_metrics over the stored single rollout
    plants = _plants(LANES + 1, seed=4)
    ctrl = ct.control.make("smc")
    dist = Step(1, 5.0, onset=0.4)
    df = simulate_batch(plants, ctrl, REF, T, nominal=ARM, disturbance=dist,
                        window_start=window_start).to_frame()
    for i, plant in enumerate(plants):
        single = ct.simulate(plant, ctrl, REF, T, nominal=ARM, disturbance=dist)
        want = result_metrics(single, window_start=window_start)
        assert np.array_equal(_batch_row(df, i), want), i
        assert np.all(want[:, 1] > 0)  # joint 2 tracks with a non-zero error in every metric


@pytest.mark.parametrize("chunk", [512, LANES + 1])
def test_a_ragged_last_group_of_lanes_gives_the_single_rollouts(chunk: int) -> None:
    # 2·LANES + 3 rollouts: the last group of lanes (and, with chunk = LANES + 1, the last
    # group of every chunk) holds fewer than LANES rollouts
    n = 2 * LANES + 3
    plants = _plants(n, seed=8)
    seeds = list(range(300, 300 + n))
    kw = {"disturbance": BandLimitedNoise(1, std=3.0, bandwidth=5.0),
          "noise": MeasurementNoise(q_std=(1e-4, 1e-4, 1e-4), qd_std=(1e-3, 1e-3, 1e-3))}
    ctrl = ct.control.make("smc")
    df = simulate_batch(plants, ctrl, REF, T, nominal=ARM, seeds=seeds, chunk=chunk,
                        **kw).to_frame()
    assert sorted(set(df.rollout)) == list(range(n))
    assert not df.diverged.any()
    _assert_batch_equals_singles(df, plants, ctrl, seeds=seeds, **kw)


def test_lanes_diverge_independently_with_their_own_time_joint_and_reason() -> None:
    # one group of LANES + 2 rollouts; the joint-3 push is scaled per rollout so that lanes leave
    # their bounds at different periods (or not at all) and for different reasons, while the
    # remaining lanes run to the end and equal their single rollouts bit for bit
    mult = [1.0, 15.0, 1.0, 30.0, 60.0, 1.0, 120.0, 1.0, 1e4, 1.0]
    n = len(mult)
    plants = _plants(n, seed=9)
    scale = np.array([[1.0, 1.0, m] for m in mult])
    scale[7] = [3e3, 1.0, 1.0]  # this one leaves on joint 1, after the others
    kw = {"disturbance": [Step(1, 10.0, onset=0.4), Step(3, 1e3, onset=0.2)],
          "bounds": {"q": 50.0, "qd": 40.0, "tau": 2e4}}
    ctrl = ct.control.make("smc")
    df = simulate_batch(plants, ctrl, REF, T, nominal=ARM, disturbance_scale=scale,
                        **kw).to_frame()
    per = df.groupby("rollout").first()
    bad = per[per.diverged]
    assert 3 <= len(bad) <= n - 3
    assert bad.divergence_time.nunique() >= 3
    assert bad.divergence_time.max() < T
    assert bad.divergence_reason.nunique() >= 2
    assert set(bad.divergence_joint) >= {1, 3}
    _assert_batch_equals_singles(df, plants, ctrl, disturbance_scale=scale, **kw)


@pytest.mark.parametrize("name", ["smc", "asmc-nn", "stsmc"])
def test_substeps_delay_saturation_and_friction_in_lanes_give_the_single_rollouts(
        name: str) -> None:
    rng = np.random.default_rng(21)
    n = LANES + 2
    plants = [ct.CylindricalArm(ARM.perturbed(rng, 0.2).params, viscous=(0.5, 2.0, 1.0),
                                coulomb=(1.0, 0.0, 3.0) if i % 2 else (0.0, 0.0, 0.0))
              for i in range(n)]
    seeds = list(range(40, 40 + n))
    kw = {"substeps": 3, "delay_steps": 2, "saturation": (60.0, 700.0, 150.0),
          "disturbance": [Step(2, 40.0, onset=0.25), BandLimitedNoise(3, std=4.0, bandwidth=4.0)],
          "noise": MeasurementNoise(q_std=(1e-4, 1e-4, 1e-4), qd_std=(1e-3, 1e-3, 1e-3))}
    ctrl = ct.control.make(name)
    df = simulate_batch(plants, ctrl, REF, T, nominal=ARM, seeds=seeds, **kw).to_frame()
    assert not df.diverged.any()
    _assert_batch_equals_singles(df, plants, ctrl, seeds=seeds, **kw)


# ---- what a batch returns, and what it saves ----

def test_a_batch_saves_trajectories_equal_to_the_single_rollouts_when_asked() -> None:
    # save="both": the engine records every rollout (L = LANES) as a single rollout (L = 1) does
    n = LANES + 3
    plants = _plants(n, seed=6)
    seeds = list(range(500, 500 + n))
    kw = {"disturbance": BandLimitedNoise(3, std=4.0, bandwidth=4.0), "delay_steps": 1,
          "noise": MeasurementNoise(q_std=(1e-4, 1e-4, 1e-4), qd_std=(1e-3, 1e-3, 1e-3))}
    ctrl = ct.control.make("asmc-nn")
    both = simulate_batch(plants, ctrl, REF, T, nominal=ARM, seeds=seeds, save="both", **kw)
    only = simulate_batch(plants, ctrl, REF, T, nominal=ARM, seeds=seeds, **kw)
    assert only.trajectories is None
    assert np.array_equal(both.metrics, only.metrics)
    for i in (0, LANES - 1, LANES, n - 1):
        single = ct.simulate(plants[i], ctrl, REF, T, nominal=ARM, seed=seeds[i], **kw)
        got = both.result(i)
        for name in ("t", "q", "qd", "tau", "tau_cmd", "q_d"):
            assert np.array_equal(getattr(got, name), getattr(single, name)), (i, name)
        for name, v in single.diag.items():
            assert np.array_equal(got.diag[name], v), (i, name)
        assert np.array_equal(result_metrics(got), both.metrics[i])


def test_a_diverged_rollouts_saved_trajectory_stops_where_the_single_one_does() -> None:
    plants = _plants(3)
    scale = np.array([[1, 1, 1], [1, 1, 1e6], [1, 1, 1]], dtype=float)
    kw = {"disturbance": Step(3, 1e3, onset=0.2), "bounds": {"q": 50.0}}
    b = simulate_batch(plants, ct.control.make("smc"), REF, T, nominal=ARM,
                       disturbance_scale=scale, save="trajectory", **kw)
    assert b.metrics is None and b.diverged.tolist() == [False, True, False]
    single = ct.simulate(plants[1], ct.control.make("smc"), REF, T, nominal=ARM,
                         disturbance_scale=scale[1], **kw)
    got = b.result(1)
    assert got.divergence == single.divergence
    assert np.array_equal(got.q, single.q) and np.array_equal(got.tau, single.tau)
    ((i, div),) = b.divergences
    assert i == 1 and div == single.divergence


def test_the_batch_result_frames_and_draws() -> None:
    plants = _plants(4)
    b = simulate_batch(plants, ct.control.make("smc"), REF, T, seeds=[1, 2, 3, 4])
    df = b.to_frame()
    assert len(b) == 4 and df.shape[0] == 12
    assert list(df.columns[:2]) == ["rollout", "joint"]
    assert set(BATCH_METRICS) <= set(df.columns)
    draws = b.draws()
    assert draws.seed.tolist() == [1, 2, 3, 4]
    assert draws.m3.tolist() == [p.params.m3 for p in plants]
    with pytest.raises(ValueError, match="kept no trajectories"):
        b.result(0)
    fig = b.plot("rmse")
    assert len(fig.axes) == 3


def test_the_nominal_model_defaults_to_the_nominal_arm_never_a_perturbed_plant() -> None:
    plants = _plants(3)
    ctrl = ct.control.make("smc")
    default = simulate_batch(plants, ctrl, REF, T)
    explicit = simulate_batch(plants, ctrl, REF, T, nominal=ct.CylindricalArm())
    first = simulate_batch(plants, ctrl, REF, T, nominal=plants[0])
    assert np.array_equal(default.metrics, explicit.metrics)
    assert not np.array_equal(default.metrics, first.metrics)


def test_model_is_a_deprecated_alias_of_nominal() -> None:
    plants = _plants(2)
    ctrl = ct.control.make("smc")
    with pytest.warns(DeprecationWarning, match="use nominal="):
        old = simulate_batch(plants, ctrl, REF, T, model=ARM)
    assert np.array_equal(old.metrics, simulate_batch(plants, ctrl, REF, T, nominal=ARM).metrics)
    with pytest.warns(DeprecationWarning, match="use nominal="):
        single = ct.simulate(plants[0], ctrl, REF, T, model=ARM)
    assert np.array_equal(single.q, ct.simulate(plants[0], ctrl, REF, T, nominal=ARM).q)
    with pytest.raises(ValueError, match="not both"):
        simulate_batch(plants, ctrl, REF, T, model=ARM, nominal=ARM)
    with pytest.raises(ValueError, match="save: must be one of"):
        simulate_batch(plants, ctrl, REF, T, save="all")
