"""The closed-form dynamics, re-derived with sympy from the links' kinematics.

Lagrangian L = T − V of the four bodies (docs: *Corrections*, §1, the tip datum):

- column: a solid cylinder turning about z, T = ½ I1 θ̇1²;
- carriage: turns with θ1 (I2) and slides along z, T = ½ I2 θ̇1² + ½ m2 q̇2², V = m2 g q2;
- arm: centre of mass at p_a = ((q3 − c3) cos θ1, (q3 − c3) sin θ1, q2), inertia I3 about its
  centre, T = ½ m3 |ṗ_a|² + ½ I3 θ̇1², V = m3 g q2;
- tip payload: point mass m_p at p_t = (q3 cos θ1, q3 sin θ1, q2), T = ½ m_p |ṗ_t|², V = m_p g q2.

Euler–Lagrange, τ = d/dt ∂L/∂q̇ − ∂L/∂q (+ friction F, a non-conservative generalised force),
gives M = ∂²T/∂q̇², G = ∂V/∂q, C q̇ = τ − M q̈ − G, and the Christoffel matrix
C_ij = Σ_k ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k. These are compared symbolically with
the closed form of :mod:`cyltrack.model.dynamics` and with the kernels' own Python source run on
sympy symbols (``.py_func``), and numerically with the compiled kernels.
"""

from __future__ import annotations

import types
from typing import Any

import numpy as np
import pytest
import sympy as sp

from cyltrack.model import ArmParameters, CylindricalArm
from cyltrack.model import dynamics as dyn
from cyltrack.model import params as prm_layout

t = sp.symbols("t", real=True)
m1, m2, m3, mp, I1, I2, I3, c3, g = sp.symbols("m1 m2 m3 m_p I1 I2 I3 c3 g", positive=True)
b = sp.symbols("b1:4", positive=True)
fc = sp.symbols("fc1:4", positive=True)
vc = sp.symbols("v_c", positive=True)
qs = sp.symbols("theta1 q2 q3", real=True)
qds = sp.symbols("thetad1 qd2 qd3", real=True)
qdds = sp.symbols("thetadd1 qdd2 qdd3", real=True)
taus = sp.symbols("tau1:4", real=True)


def _derive() -> dict[str, Any]:
    th, z, r = (sp.Function(n)(t) for n in ("theta1", "q2", "q3"))
    pa = sp.Matrix([(r - c3) * sp.cos(th), (r - c3) * sp.sin(th), z])
    pt = sp.Matrix([r * sp.cos(th), r * sp.sin(th), z])
    va, vt = pa.diff(t), pt.diff(t)
    T = (sp.Rational(1, 2) * I1 * th.diff(t) ** 2
         + sp.Rational(1, 2) * I2 * th.diff(t) ** 2 + sp.Rational(1, 2) * m2 * z.diff(t) ** 2
         + sp.Rational(1, 2) * m3 * va.dot(va) + sp.Rational(1, 2) * I3 * th.diff(t) ** 2
         + sp.Rational(1, 2) * mp * vt.dot(vt))
    V = (m2 + m3 + mp) * g * z
    L = T - V
    funcs = (th, z, r)
    # plain symbols for q, q̇, q̈ (highest derivatives first so they are replaced whole)
    subs = {}
    for f, q_, qd_, qdd_ in zip(funcs, qs, qds, qdds, strict=True):
        subs[f.diff(t, 2)] = qdd_
        subs[f.diff(t)] = qd_
        subs[f] = q_
    el = [sp.expand(sp.simplify((L.diff(f.diff(t)).diff(t) - L.diff(f)).subs(subs)))
          for f in funcs]
    T_s = sp.expand(sp.trigsimp(sp.expand(T.subs(subs))))
    V_s = V.subs(subs)
    M = sp.Matrix(3, 3, lambda i, j: sp.diff(T_s, qds[i], qds[j]))
    G = sp.Matrix([sp.diff(V_s, q_) for q_ in qs])
    Cqd = sp.Matrix(el) - M * sp.Matrix(qdds) - G
    Chr = sp.Matrix(3, 3, lambda i, j: sum(
        sp.Rational(1, 2) * (M[i, j].diff(qs[k]) + M[i, k].diff(qs[j]) - M[j, k].diff(qs[i]))
        * qds[k] for k in range(3)))
    F = sp.Matrix([b[i] * qds[i] + fc[i] * sp.tanh(qds[i] / vc) for i in range(3)])
    return {"T": T_s, "V": V_s, "EL": sp.Matrix(el), "M": M, "G": G, "Cqd": Cqd, "C": Chr, "F": F}


DERIVED = _derive()


def is_zero(expr: sp.Basic | sp.MatrixBase) -> bool:
    """simplify(expr) == 0 for every entry; rational functions (tanh and trig as generators) are
    put over a common denominator first, which decides them quickly, before ``simplify``."""
    entries = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
    return all(sp.cancel(sp.expand(e)) == 0 or sp.simplify(e) == 0 for e in entries)


# -- the closed form of the dynamics module docstring ------------------------------------------

h = m3 * (qs[2] - c3) + mp * qs[2]
J0 = I1 + I2 + I3
M_closed = sp.diag(J0 + m3 * (qs[2] - c3) ** 2 + mp * qs[2] ** 2, m2 + m3 + mp, m3 + mp)
C_closed = h * sp.Matrix([[qds[2], 0, qds[0]], [0, 0, 0], [-qds[0], 0, 0]])
G_closed = sp.Matrix([0, (m2 + m3 + mp) * g, 0])


def test_mass_matrix_is_the_lagrangian_one() -> None:
    assert is_zero(DERIVED["M"] - M_closed)
    # negative control: the comparison sees a missing payload term
    assert not is_zero(DERIVED["M"] - M_closed.subs(mp, 0))


def test_gravity_is_the_lagrangian_one() -> None:
    assert is_zero(DERIVED["G"] - G_closed)


def test_coriolis_force_and_christoffel_matrix() -> None:
    qd_v = sp.Matrix(qds)
    assert is_zero(DERIVED["Cqd"] - C_closed * qd_v)
    assert is_zero(DERIVED["C"] - C_closed)
    assert is_zero(DERIVED["C"] * qd_v - DERIVED["Cqd"])
    # the payload term is there: ∂(C q̇)/∂m_p ≠ 0 and equals the point mass's own contribution
    assert is_zero(sp.diff(DERIVED["Cqd"], mp)
                   - sp.Matrix([2 * qs[2] * qds[0] * qds[2], 0, -qs[2] * qds[0] ** 2]))


def test_energy_kernel_is_T_plus_V(symbolic_kernels: types.ModuleType) -> None:
    """energy_k run on symbols is the Lagrangian's T + V (potential zero at q2 = 0)."""
    p = packed_symbols()
    E = _py(symbolic_kernels.energy_k)(p, np.array(qs, dtype=object), np.array(qds, dtype=object))
    assert is_zero(E - DERIVED["T"] - DERIVED["V"])


# -- the kernels' own source, run on symbols ------------------------------------------------

def packed_symbols() -> np.ndarray:
    """The packed parameter vector with symbols in the ``P_*`` slots."""
    p = np.zeros(prm_layout.P_SIZE, dtype=object)
    p[prm_layout.P_M1], p[prm_layout.P_M2], p[prm_layout.P_M3], p[prm_layout.P_J0] = m1, m2, m3, J0
    p[prm_layout.P_C3], p[prm_layout.P_G], p[prm_layout.P_MP], p[prm_layout.P_VC] = c3, g, mp, vc
    for i in range(3):
        p[prm_layout.P_VISC + i], p[prm_layout.P_COUL + i] = b[i], fc[i]
    return p


@pytest.fixture
def symbolic_kernels(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    """The dynamics module with every kernel replaced by its plain-Python source (``py_func``)
    and ``math.tanh`` by sympy's, so kernels calling kernels run on sympy objects."""
    for name, obj in vars(dyn).copy().items():
        if hasattr(obj, "py_func"):
            monkeypatch.setattr(dyn, name, obj.py_func)
    monkeypatch.setattr(dyn, "math", types.SimpleNamespace(tanh=sp.tanh))
    return dyn


def _py(kernel: Any) -> Any:
    """The plain-Python function behind a Numba dispatcher (or the function itself)."""
    return getattr(kernel, "py_func", kernel)


def _vec(syms: tuple[sp.Symbol, ...]) -> np.ndarray:
    return np.array(syms, dtype=object)


def test_kernels_on_symbols_equal_the_derivation(symbolic_kernels: types.ModuleType) -> None:
    k = symbolic_kernels
    p, q, qd, qdd, tau = packed_symbols(), _vec(qs), _vec(qds), _vec(qdds), _vec(taus)
    out33 = np.zeros((3, 3), dtype=object)
    out3 = np.zeros(3, dtype=object)
    _py(k.mass_matrix_k)(p, q, out33)
    assert is_zero(sp.Matrix(out33) - DERIVED["M"])
    _py(k.mass_diag_k)(p, q, out3)
    assert is_zero(sp.Matrix(out3) - sp.Matrix([DERIVED["M"][i, i] for i in range(3)]))
    _py(k.coriolis_k)(p, q, qd, out33)
    assert is_zero(sp.Matrix(out33) - DERIVED["C"])
    w = _vec(sp.symbols("w1:4", real=True))
    _py(k.coriolis_times_k)(p, q, qd, w, out3)
    assert is_zero(sp.Matrix(out3) - DERIVED["C"] * sp.Matrix(w))
    _py(k.gravity_k)(p, q, out3)
    assert is_zero(sp.Matrix(out3) - DERIVED["G"])
    _py(k.friction_k)(p, qd, out3)
    assert is_zero(sp.Matrix(out3) - DERIVED["F"])
    _py(k.bias_k)(p, q, qd, out3)
    assert is_zero(sp.Matrix(out3) - DERIVED["Cqd"] - DERIVED["G"] - DERIVED["F"])
    _py(k.inverse_dynamics_k)(p, q, qd, qdd, out3)
    assert is_zero(sp.Matrix(out3) - DERIVED["EL"] - DERIVED["F"])
    _py(k.forward_dynamics_k)(p, q, qd, tau, out3)
    qdd_ref = DERIVED["M"].LUsolve(sp.Matrix(taus) - DERIVED["Cqd"] - DERIVED["G"] - DERIVED["F"])
    assert is_zero(sp.Matrix(out3) - qdd_ref)


# -- the compiled kernels at random numbers -----------------------------------------------

def test_compiled_kernels_match_lambdified_derivation(rng: np.random.Generator) -> None:
    args = (m1, m2, m3, mp, I1, I2, I3, c3, g, *b, *fc, vc, *qs, *qds, *qdds)
    f_M = sp.lambdify(args, DERIVED["M"], "numpy")
    f_C = sp.lambdify(args, DERIVED["C"], "numpy")
    f_G = sp.lambdify(args, DERIVED["G"], "numpy")
    f_tau = sp.lambdify(args, DERIVED["EL"] + DERIVED["F"], "numpy")
    for _ in range(5):
        prm = ArmParameters(m1=rng.uniform(5, 50), m2=rng.uniform(5, 50), m3=rng.uniform(5, 50),
                            payload=rng.uniform(0, 5), l1=rng.uniform(0.02, 0.1),
                            I3=rng.uniform(0.1, 2), c3=rng.uniform(0.1, 0.8),
                            viscous=tuple(rng.uniform(0, 3, 3)),
                            coulomb=tuple(rng.uniform(0, 3, 3)), v_coulomb=rng.uniform(0.01, 1))
        arm = CylindricalArm(prm)
        q, qd, qdd = rng.normal(size=(3, 3))
        vals = (prm.m1, prm.m2, prm.m3, prm.payload, prm.I1, prm.I2, prm.I3, prm.c3, prm.g,
                *prm.viscous, *prm.coulomb, prm.v_coulomb, *q, *qd, *qdd)
        np.testing.assert_allclose(arm.mass_matrix(q), f_M(*vals), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(arm.coriolis(q, qd), f_C(*vals), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(arm.gravity(q), f_G(*vals).ravel(), rtol=1e-13)
        tau = f_tau(*vals).ravel()
        np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd), tau, rtol=1e-12,
                                   atol=1e-12)
        np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), qdd, rtol=1e-10,
                                   atol=1e-10)
