"""How the discrete-time defaults of the sliding-mode laws were chosen: rerunnable.

Run: ``python benchmarks/tune_discrete.py levant`` and ``python benchmarks/tune_discrete.py
compare [SCENARIO ...]``.

``levant``: the bound L on |Δ̇| (the rate of the torque the nominal model misses) and the
super-twisting gains from it. L is the largest |Δ̇| of ``physical/mismatch`` after its start
(t ≥ 0.5 s), measured at 0.1 ms on the exact Δ the run reports (``Result.delta``), rounded up; it
is the smoothed Coulomb term f_c tanh(q̇/v_c) crossing zero velocity, f_c·max|q̈_d|/v_c. In the
normalised variables of Levant's analysis (ṡ = −(k1/M)|s|^½ sgn s + w, ẇ = −(k2/M) sgn s +
Δ̇/M) the recommended gains α = 1.1 C, λ = 1.5 C^½ (A. Levant, "Robust exact differentiation via
sliding mode technique", Automatica 34(3), 1998) with C = L/M give, in torque terms,

    k2 = 1.1 L,     k1 = 1.5 (L · max M̂_jj)^½,

the largest M̂_jj over the workspace being the worst case for k1 (k2 does not depend on M̂).

``compare``: every sliding law with each discretisation (and, for the SMC family, the switch
``sign`` or ``ratio``) on each scenario: median per-sample |Δτ|, total variation of τ per second,
the RMSE at the samples and between them (benchmarks/chatter_table.py); for the sliding-mode
laws also the model torque's hold (``sample`` or ``midpoint``, :mod:`cyltrack.control.sliding`).
The rule for the defaults: the lowest median |Δτ| on ``physical/sinusoid`` on every joint (the
criterion the discretisation is for), ties (medians within 1 % on every joint) broken by the RMSE
there.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np

import cyltrack as ct
from chatter_table import intersample_rmse  # beside this script, on sys.path when it runs
from cyltrack import metrics, scenarios
from cyltrack.control.sampled import inertia_range

VARIANTS: list[tuple[str, dict[str, object]]] = [
    (name, {"discretisation": disc, "switch": sw, "hold": hold})
    for name in ("smc", "asmc-nn", "asmc-gain")
    for disc, sw in (("explicit", "ratio"), ("implicit", "ratio"), ("implicit", "sign"))
    for hold in ("sample", "midpoint")
] + [
    (name, {"discretisation": disc, "hold": hold})
    for name in ("stsmc", "fsmc")
    for disc in ("explicit", "implicit") for hold in ("sample", "midpoint")
]


def levant() -> None:
    sc = scenarios.get("physical/mismatch")
    kw = {**sc.run_kwargs(), "dt_control": 1e-4}
    res = ct.simulate(sc.plant, ct.control.make("smc"), sc.reference, 5.0, **kw)
    delta = res.delta
    assert delta is not None
    rate = np.abs(np.diff(delta, axis=0)) / 1e-4
    L_measured = rate[res.t[1:] >= 0.5].max(axis=0)
    L = np.ceil(L_measured / 200.0) * 200.0  # rounded up to 200 N·m/s, N/s
    m_max = inertia_range(sc.model.params)[:, 1]
    print(f"max |dΔ/dt| on physical/mismatch, t >= 0.5 s, dt = 0.1 ms: {np.round(L_measured)}")
    print(f"L (rounded up): {L}; max M̂_jj over the workspace: {np.round(m_max, 3)}")
    print(f"k2 = 1.1 L = {np.round(1.1 * L)}")
    print(f"k1 = 1.5 (L max M̂)^½ = {np.round(1.5 * np.sqrt(L * m_max))}")


def compare(ids: list[str]) -> None:
    for sid in ids or ["physical/sinusoid", "physical/mismatch", "physical/noise",
                       "physical/disturbance", "physical/friction"]:
        sc = scenarios.get(sid)
        win = sc.metrics_window or (1.0, sc.duration)
        print(f"{sc.id} (RMSE over {win} s)")
        for name, gains in VARIANTS:
            ctrl = ct.control.make(name, **{**sc.gains.get(name, {}), **gains})
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = ct.simulate(sc.plant, ctrl, sc.reference, sc.duration, **sc.run_kwargs())
            label = f"{name} " + " ".join(f"{v}" for v in gains.values())
            if res.diverged:
                print(f"  {label:28s} diverged: {res.divergence}")
                continue
            med = np.median(np.abs(np.diff(res.tau, axis=0)), axis=0)
            tv = metrics.chattering(res.t, res.tau)
            rm = metrics.rmse(res.t, res.e, window=win)
            ri = intersample_rmse(res, win[0])
            print(f"  {label:28s} median |dtau| {_fmt(med, '.3g')}  TV {_fmt(tv, '.0f')}  "
                  f"RMSE {_fmt(rm, '.2e')}  between samples {_fmt(ri, '.2e')}")


def _fmt(a: np.ndarray, spec: str) -> str:
    return "(" + ", ".join(format(float(x), spec) for x in a) + ")"


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "compare"
    if what == "levant":
        levant()
    elif what == "compare":
        compare(sys.argv[2:])
    else:
        raise SystemExit("usage: tune_discrete.py levant | compare [SCENARIO ...]")
