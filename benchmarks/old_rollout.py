"""The single-rollout loop as it was before the one engine (cyltrack 0.1.0's
``sim/kernel.py``: ``rollout_core``), kept here as the reference ``bench_sim.py`` times the
engine's one-lane instantiation against. Not used by the package.

Its semantics are the engine's for one lane (the same checks, delay line, saturation, noise and
last-sample rule, the same RK4 on ``accel_s``), so the two give the same trajectory bit for bit
(``bench_sim.py`` checks it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from cyltrack.model.dynamics import accel_s


@njit(cache=True, inline="always")
def _rk4(p, q, qd, u, h, n):
    """``n`` classical RK4 steps of length h on the plant, input u held constant (in place)."""
    u1, u2, u3 = u[0], u[1], u[2]
    x1, x2, x3 = q[0], q[1], q[2]
    v1, v2, v3 = qd[0], qd[1], qd[2]
    hh = 0.5 * h
    for _ in range(n):
        # θ1 and q2 never enter M, C or G: only q3 is carried through the stages
        a1, a2, a3 = accel_s(p, x3, v1, v2, v3, u1, u2, u3)
        b1, b2, b3 = v1 + hh * a1, v2 + hh * a2, v3 + hh * a3
        c1, c2, c3 = accel_s(p, x3 + hh * v3, b1, b2, b3, u1, u2, u3)
        d1, d2, d3 = v1 + hh * c1, v2 + hh * c2, v3 + hh * c3
        e1, e2, e3 = accel_s(p, x3 + hh * b3, d1, d2, d3, u1, u2, u3)
        f1, f2, f3 = v1 + h * e1, v2 + h * e2, v3 + h * e3
        g1, g2, g3 = accel_s(p, x3 + h * d3, f1, f2, f3, u1, u2, u3)
        x1 += h / 6.0 * (v1 + 2.0 * b1 + 2.0 * d1 + f1)
        x2 += h / 6.0 * (v2 + 2.0 * b2 + 2.0 * d2 + f2)
        x3 += h / 6.0 * (v3 + 2.0 * b3 + 2.0 * d3 + f3)
        v1 += h / 6.0 * (a1 + 2.0 * c1 + 2.0 * e1 + g1)
        v2 += h / 6.0 * (a2 + 2.0 * c2 + 2.0 * e2 + g2)
        v3 += h / 6.0 * (a3 + 2.0 * c3 + 2.0 * e3 + g3)
    q[0], q[1], q[2] = x1, x2, x3
    qd[0], qd[1], qd[2] = v1, v2, v3


@njit(cache=True)
def rollout_core(law, p_plant, p_model, gains, state, dt, substeps, Qd, Qdd, Qddd, D, Nq, Nqd,
                 tau_limit, delay, q0, qd0, bounds, out_q, out_qd, out_tau, out_cmd, out_diag,
                 status):
    n = Qd.shape[0] - 1
    nd = out_diag.shape[1]
    q = q0.copy()
    qd = qd0.copy()
    # the law's lane arrays, one lane: column 0
    qm = np.empty((3, 1))
    qdm = np.empty((3, 1))
    # the reference rows are copied into these: a view Qd[k] per period costs reference-count
    # updates that are dearer than three copies
    rd = np.empty(3)
    rdd = np.empty(3)
    rddd = np.empty(3)
    cmd = np.empty((3, 1))
    u = np.empty(3)
    diag = np.zeros((nd, 1))
    buf = np.zeros((delay + 1, 3))
    noisy = Nq.shape[0] > 0
    h = dt / substeps
    status[0] = n + 1
    status[1] = 0
    status[2] = 0
    status[3] = 0
    for k in range(n + 1):
        for j in range(3):
            out_q[k, j] = q[j]
            out_qd[k, j] = qd[j]
        for j in range(3):
            if not (math.isfinite(q[j]) and math.isfinite(qd[j])):
                status[0], status[1], status[2], status[3] = k, 1, j + 1, 1
                return
            if abs(q[j]) > bounds[j]:
                status[0], status[1], status[2], status[3] = k, 1, j + 1, 2
                return
            if abs(qd[j]) > bounds[3 + j]:
                status[0], status[1], status[2], status[3] = k, 1, j + 1, 3
                return
        if k == n:
            if n > 0:
                for j in range(3):
                    out_tau[k, j] = out_tau[k - 1, j]
                    out_cmd[k, j] = out_cmd[k - 1, j]
                for i in range(nd):
                    out_diag[k, i] = out_diag[k - 1, i]
            else:
                for j in range(3):
                    out_tau[k, j] = 0.0
                    out_cmd[k, j] = 0.0
            break
        if noisy:
            for j in range(3):
                qm[j, 0] = q[j] + Nq[k, j]
                qdm[j, 0] = qd[j] + Nqd[k, j]
        else:
            for j in range(3):
                qm[j, 0] = q[j]
                qdm[j, 0] = qd[j]
        for j in range(3):
            rd[j] = Qd[k, j]
            rdd[j] = Qdd[k, j]
            rddd[j] = Qddd[k, j]
        law(k * dt, dt, qm, qdm, rd, rdd, rddd, gains, p_model, state, cmd, diag)
        for j in range(3):
            if not math.isfinite(cmd[j, 0]):
                status[0], status[1], status[2], status[3] = k, 1, j + 1, 4
                return
            if abs(cmd[j, 0]) > bounds[6 + j]:
                status[0], status[1], status[2], status[3] = k, 1, j + 1, 5
                return
        slot = k % (delay + 1)
        for j in range(3):
            buf[slot, j] = cmd[j, 0]
        old = (k + 1) % (delay + 1)
        for j in range(3):
            a = buf[old, j]
            lim = tau_limit[j]
            if a > lim:
                a = lim
            elif a < -lim:
                a = -lim
            out_cmd[k, j] = cmd[j, 0]
            out_tau[k, j] = a
            u[j] = a + D[k, j]
        for i in range(nd):
            out_diag[k, i] = diag[i, 0]
        _rk4(p_plant, q, qd, u, h, substeps)
