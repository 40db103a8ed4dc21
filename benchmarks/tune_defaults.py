"""How the sliding-mode defaults were chosen: the two scans, rerunnable.

Run: ``python benchmarks/tune_defaults.py``.

1. SMC's λ and K_D (shared by asmc-nn, stsmc, asmc-gain, fsmc) on the paper's literal set-point
   (π/3, π/2, π) from rest, exact model: 2 % settling, overshoot and peak torque per joint. The
   default (λ = 10, K_D = (500, 1000, 700)) is the smallest-torque row that settles every joint
   within 0.5 s with no overshoot; K_D = 8000 is unstable at 1 ms.
2. ASMC-NN's learning rate Γ and RBF width b on the model-mismatch case (masses and I3 +30 %,
   friction the model lacks; physical sinusoid; RMSE over the last 10 of 20 s), as the factor by
   which the network lowers the RMSE of the same law with Γ = 0. The default (Γ = (3e3, 3e4, 3e4),
   b = 3) was the best stable row while the leakage was explicit (then Γ = 1e5 diverged at 1 ms);
   with the implicit leakage now used, larger Γ and b are stable and better on this case.
"""

from __future__ import annotations

import math

import numpy as np

import cyltrack as ct
from cyltrack import scenarios


def scan_smc() -> None:
    sc = scenarios.get("paper/constant")
    print("SMC on the literal set-point: lam, kd -> settling [s], overshoot [%], peak tau")
    for kd in [(300, 600, 400), (500, 1000, 700), (1000, 1000, 1000), (2000, 2000, 2000),
               (8000, 8000, 8000)]:
        for lam in (10.0, 12.0):
            res = ct.simulate(sc.plant, ct.control.make("smc", kd=kd, lam=lam), sc.reference,
                              2.0, q0=sc.q0)
            if res.diverged:
                print(f"  {lam:5.1f} {kd}: diverged ({res.divergence})")
                continue
            m = res.metrics()
            print(f"  {lam:5.1f} {kd}: {np.round(m['settling_time'], 3)} "
                  f"{np.round(m['overshoot'], 4)} {np.round(m['peak_tau'])}")


def scan_asmc_nn() -> None:
    sc = scenarios.get("physical/mismatch")
    win = sc.metrics_window or (10.0, 20.0)

    def rmse(**gains: object) -> np.ndarray | None:
        res = ct.simulate(sc.plant, ct.control.make("asmc-nn", **gains), sc.reference,
                          sc.duration, nominal=sc.model)
        return None if res.diverged else res.metrics(window=win)["rmse"]

    base = rmse(gamma=(0.0, 0.0, 0.0))
    assert base is not None
    print("ASMC-NN on the mismatch case: gamma (joint 2, 3; joint 1 a tenth), width -> "
          "RMSE(network off) / RMSE(network on)")
    for g in (1e4, 3e4, 1e5):
        for b in (1.0, 2.0, 3.0, 4.0):
            r = rmse(gamma=(g / 10, g, g), width=b)
            print(f"  {g:8.0e} {b:3.1f}: " + ("diverged" if r is None else
                                              str(np.round(base / r, 2))))


if __name__ == "__main__":
    print(f"(angles in rad; π/3 = {math.pi / 3:.4f})")
    scan_smc()
    scan_asmc_nn()
