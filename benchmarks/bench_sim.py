"""Simulator speed: the one engine for a single rollout and for batches, against references.

Run: ``python benchmarks/bench_sim.py [--batch N] [--repeat R]``. For a 10 s, 1 kHz rollout with
SMC and with ASMC-NN (the RBF law: 50 centres on 9 inputs, 3 outputs, weights updated every
step) it prints:

- "engine": the rollout itself through the engine's one-lane instantiation (``run_prepared``:
  inputs already sampled on the grid), and "simulate", the whole ``cyltrack.simulate`` call
  (validation and reference sampling included);
- "old loop": the same rollout through ``old_rollout.rollout_core`` (the separate single-rollout
  loop the package had before the one engine), checked to give the same trajectory bit for bit;
- "numpy": the same law and plant written as a plain numpy loop in this file.

Then batch throughput (rollouts/s): ``simulate_batch`` (the engine's ``LANES``-lane
instantiation, groups in a ``prange``) against the plain batch, a ``prange`` over rollouts each
running the one-lane engine and the engine's metrics (``plain_prange`` here), whose metrics it
must equal bit for bit. Last, a whole process: import plus one SMC rollout, warm cache, beside
numba's own floor (``numba_floor.py``: import numba, one cached trivial function). Ratios
are what to compare across machines; name the CPU beside every figure.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit, prange

import cyltrack as ct
from cyltrack.control.rbf import rbf_centres
from cyltrack.reference import Sinusoid
from cyltrack.sim.engine import (
    BATCH_METRICS,
    LANES,
    aligned_rows,
    compiled,
    rollout_one,
    trajectory_metrics,
)
from cyltrack.sim.simulate import prepare, run_prepared

sys.path.insert(0, str(Path(__file__).resolve().parent))
from old_rollout import rollout_core  # noqa: E402

REF = Sinusoid(amplitude=(math.pi / 6, 0.15, 0.15), frequency=1.0, offset=(0, 0.375, 0.6))
DT, T = 1e-3, 10.0


def plain_rollout(arm: ct.CylindricalArm, law: str, n_steps: int) -> np.ndarray:
    """The same closed loop as cyltrack.simulate, per step in numpy (the reference loop)."""
    g = ct.control.make(law).gains
    lam, k, kd, eps = (np.array(getattr(g, a)) for a in ("lam", "k", "kd", "eps"))
    t = np.arange(n_steps + 1) * DT
    Qd, Qdd, Qddd = REF.sample(t)
    q, qd = Qd[0].copy(), np.zeros(3)
    if law == "asmc-nn":
        c = rbf_centres(50, 0)
        W = np.zeros((50, 3))
        gam = np.array(g.gamma)
    for i in range(n_steps):
        e, ed = Qd[i] - q, Qdd[i] - qd
        s = ed + lam * e
        qr, ar = Qdd[i] + lam * e, Qddd[i] + lam * ed
        M = arm.mass_matrix(q)
        tau = M @ ar + arm.coriolis(q, qd) @ qr + arm.gravity(q) + kd * s + k * s / (eps + abs(s))
        if law == "asmc-nn":
            x = np.concatenate([(q - np.array(g.q_c)) / np.array(g.q_s), qd / np.array(g.qd_s),
                                s / np.array(g.s_s)])
            phi = np.exp(-((x - c) ** 2).sum(axis=1) / (2 * g.width**2))
            tau = tau + W.T @ phi
            leak = g.kappa * np.linalg.norm(s)
            W = (W + DT * gam * np.outer(phi, s)) / (1 + DT * gam * leak)
        fd = arm.forward_dynamics
        a1 = fd(q, qd, tau)
        a2 = fd(q + DT / 2 * qd, qd + DT / 2 * a1, tau)
        a3 = fd(q + DT / 2 * (qd + DT / 2 * a1), qd + DT / 2 * a2, tau)
        a4 = fd(q + DT * (qd + DT / 2 * a2), qd + DT * a3, tau)
        v2, v3, v4 = qd + DT / 2 * a1, qd + DT / 2 * a2, qd + DT * a3
        q = q + DT / 6 * (qd + 2 * v2 + 2 * v3 + v4)
        qd = qd + DT / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return q


@njit(parallel=True, cache=True)
def plain_prange(law, P, p_model, gains, state0, dt, substeps, ref, D, limits, delay, q0,
                 qd0, nd, out):  # type: ignore[no-untyped-def]
    """The plain batch: a prange over rollouts, each the one-lane engine into its own
    trajectory buffers, then its metrics: the reference the lanes are timed against (and must
    equal)."""
    n1 = ref[0].shape[0]
    none = np.zeros((0, n1, 3))
    one = np.ones((1, 3))
    for i in prange(P.shape[0]):
        rec = (np.empty((1, n1, 3)), np.empty((1, n1, 3)), np.empty((1, n1, 3)),
               np.empty((1, n1, 3)))
        diag = np.empty((1, n1, nd))
        status = np.zeros((1, 4), dtype=np.int64)
        events = np.zeros((1, 3, 3))
        state = aligned_rows(1, state0.shape[0])  # as the engine's, on a cache line
        state[0, :] = state0
        rollout_one(law, P[i:i + 1], 0, 1, p_model, gains, state, dt, substeps, ref, D, one,
                    (none, none), limits[i:i + 1], delay, q0, qd0, nd, 0, np.zeros((0, 9, 3)),
                    status, events, rec, diag)
        trajectory_metrics(dt, 0, rec[0][0], ref[0], rec[2][0], out[i])


def plain_batch(plants: list[ct.CylindricalArm], ctrl: ct.control.Controller,
                arm: ct.CylindricalArm) -> np.ndarray:
    prep = prepare(arm, ctrl, REF, T)
    ctrl = prep.controller or ctrl  # the law as this run prepares it (Controller.for_run)
    out = np.empty((len(plants), len(BATCH_METRICS), 3))
    state0 = np.ascontiguousarray(ctrl.initial_state(arm.params, DT), dtype=np.float64)
    plain_prange(ctrl.law, np.stack([p.pack() for p in plants]), arm.pack().copy(),
                 ctrl.law_gains(), state0, prep.dt, prep.substeps,
                 (prep.Qd, prep.Qdd, prep.Qddd), prep.D[None],
                 prep.limits_for_many(plants, arm), prep.delay, prep.q0,
                 prep.qd0, len(ctrl.diag_names), out)
    return out


def old_bounds(b: np.ndarray) -> np.ndarray:
    """The old loop's symmetric bounds (9,), |q|, |q̇|, |τ|, from the engine's (12,): the larger
    side of q's (the trajectory is the same while no bound is met)."""
    return np.concatenate([np.maximum(-b[0:3], b[3:6]), b[6:9], b[9:12]])


def old_loop(arm: ct.CylindricalArm, ctrl: ct.control.Controller, prep) -> np.ndarray:  # type: ignore[no-untyped-def]
    """One rollout through the pre-engine loop (old_rollout.rollout_core); returns q."""
    ctrl = prep.controller or ctrl  # the law as this run prepares it (Controller.for_run)
    n1 = prep.t.shape[0]
    outs = [np.empty((n1, 3)) for _ in range(4)]
    diag = np.empty((n1, len(ctrl.diag_names)))
    status = np.zeros(4, dtype=np.int64)
    state0 = ctrl.initial_state(arm.params, prep.dt)
    state = aligned_rows(1, state0.shape[0])
    state[0] = state0
    none = np.zeros((0, 3))
    rollout_core(ctrl.law, arm.pack().copy(), arm.pack().copy(), ctrl.law_gains(), state,
                 prep.dt, prep.substeps, prep.Qd, prep.Qdd, prep.Qddd, prep.D, none, none,
                 prep.tau_limit, prep.delay, prep.q0, prep.qd0, old_bounds(prep.bounds), *outs,
                 diag,
                 status)
    return outs[0]


def best_of(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=1, help="keep the fastest of R batch timings")
    args = ap.parse_args()
    arm = ct.CylindricalArm()
    n = int(T / DT)
    print(f"{'law':10s} {'engine ms':>10s} {'simulate ms':>12s} {'old loop ms':>12s} "
          f"{'old/engine':>11s} {'numpy ms':>9s} {'numpy/engine':>13s}")
    for law in ("smc", "asmc-nn"):
        ctrl = ct.control.make(law)
        res = ct.simulate(arm, ctrl, REF, T)
        prep = prepare(arm, ctrl, REF, T)
        compiled(rollout_one)
        assert np.array_equal(old_loop(arm, ctrl, prep), res.q)  # the same trajectory
        # interleaved, best of 20 each, so that the machine's load hits both alike
        roll = old = math.inf
        for _ in range(20):
            roll = min(roll, best_of(lambda c=ctrl, p=prep: run_prepared(arm, c, arm, p), 1))
            old = min(old, best_of(lambda c=ctrl, p=prep: old_loop(arm, c, p), 1))
        fast = best_of(lambda c=ctrl: ct.simulate(arm, c, REF, T), 20)
        plain_steps = 1000
        slow = best_of(lambda lw=law, k=plain_steps: plain_rollout(arm, lw, k), 2) * n / plain_steps
        print(f"{law:10s} {roll * 1e3:10.2f} {fast * 1e3:12.2f} {old * 1e3:12.2f} "
              f"{old / roll:11.2f} {slow * 1e3:9.0f} {slow / roll:13.0f}")
    rng = np.random.default_rng(0)
    plants = [arm.perturbed(rng, 0.2) for _ in range(args.batch)]
    for law in ("smc", "asmc-nn"):
        ctrl = ct.control.make(law)
        ct.simulate_batch(plants[:2], ctrl, REF, T, nominal=arm)
        plain_batch(plants[:2], ctrl, arm)
        res_b: dict[str, object] = {}
        el = best_of(lambda c=ctrl, r=res_b: r.update(
            lanes=ct.simulate_batch(plants, c, REF, T, nominal=arm)), args.repeat)
        el_plain = best_of(lambda c=ctrl, r=res_b: r.update(plain=plain_batch(plants, c, arm)),
                           args.repeat)
        lanes = res_b["lanes"]
        plain = res_b["plain"]
        assert isinstance(plain, np.ndarray)
        # the two agree bit for bit
        np.testing.assert_array_equal(lanes.metrics, plain)  # type: ignore[attr-defined]
        print(f"batch {law:8s} N={args.batch}: lanes of {LANES} {args.batch / el:8.0f} "
              f"rollouts/s, plain prange {args.batch / el_plain:8.0f} rollouts/s, "
              f"ratio {el_plain / el:5.2f}, identical metrics ({len(BATCH_METRICS)} per joint)")
    code = ("import cyltrack as ct; ct.simulate(ct.CylindricalArm(), ct.control.make('smc'), "
            "ct.reference.Constant((1, 0.5, 0.75)), 10.0)")
    el = best_of(lambda: subprocess.run([sys.executable, "-c", code], check=True), 3)
    imp = best_of(lambda: subprocess.run([sys.executable, "-c", "import cyltrack"], check=True),
                  3)
    floor_py = str(Path(__file__).with_name("numba_floor.py"))
    subprocess.run([sys.executable, floor_py], check=True)  # fills its cache
    floor = best_of(lambda: subprocess.run([sys.executable, floor_py], check=True), 3)
    print(f"whole process, warm cache: import cyltrack {imp:.2f} s; import + one SMC rollout "
          f"{el:.2f} s; numba's floor (import numba, one cached trivial function) {floor:.2f} s")


if __name__ == "__main__":
    main()
