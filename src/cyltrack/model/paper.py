"""The paper's model exactly as printed (eq. 2 with its A, B, C, D lists), and its audit.

    τ = A(q) q̈ + B(q) [θ̇1², q̇2², q̇3²]ᵀ + C(q) [θ̇1 q̇2, θ̇1 q̇3, q̇2 q̇3]ᵀ + D

    A11 = (4 m1 sin θ1 − 4 m2 cos θ1) q3 + I3      A13 = (m1 + m2) sin θ1 cos θ1 q3
    A22 = m3                                      A31 = m1 sin θ1 cos θ1
    A33 = 2 (m1 sin θ1 + m2 cos θ1)               A12 = A21 = A23 = A32 = 0
    B11 = (m1 sin θ1 − 4 m2 cos θ1) q3            B13 = −m1 cos θ1 + m2 sin θ1
    B31 = 2 q3 (m1 sin θ1 − m2 cos θ1)            other B = 0
    C12 = −(m1 + m2) sin θ1 cos θ1 q3             C32 = −(m1 + m2) sin θ1 cos θ1
    other C = 0                                   D = (0, g (m2 + m3), 0)

Reading of the typos (docs: *Audit*, §1): "sin th" in B13 is sin θ1; "B21" in the list of zero C
entries is C21. This model is kept only so its defects can be shown: A is not symmetric, is
indefinite on about half the workspace and singular six times per period of the paper's own
sinusoid. :class:`cyltrack.model.CylindricalArm` is the consistent model every run uses.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from cyltrack import validation as v
from cyltrack.model.params import ArmParameters
from cyltrack.validation import FloatArray

#: The paper's set-point (θ1, q2, q3) = (π/3, π/2, π), where the asymmetry is quoted.
PAPER_SETPOINT = (np.pi / 3, np.pi / 2, np.pi)


class SingularInertiaError(ArithmeticError):
    """The printed inertia matrix A(q) is singular or not positive definite at q."""

    def __init__(self, q: FloatArray, min_eigenvalue: float, det: float) -> None:
        super().__init__(
            f"printed inertia matrix A(q) is singular or not positive definite at "
            f"q = {np.array2string(q, precision=6)}: smallest eigenvalue of sym(A) = "
            f"{min_eigenvalue:.6g}, det A = {det:.6g}; the printed model has no forward dynamics "
            f"here (docs: *Audit*, §1)")
        self.q = q
        self.min_eigenvalue = min_eigenvalue
        self.det = det


def paper_sinusoid(t: float) -> FloatArray:
    """The paper's sinusoidal reference θ1 = q2 = q3 = sin(2πt)."""
    return np.full(3, np.sin(2.0 * np.pi * t))


@dataclass(frozen=True)
class AuditReport:
    """What :meth:`PaperArm.audit` found. Angles in rad, lengths in m, masses in kg."""

    q_asymmetry: tuple[float, float, float]
    A13: float
    A31: float
    asymmetry: float                 # A13 − A31 at q_asymmetry
    grid_theta: FloatArray           # (nθ,)
    grid_q3: FloatArray              # (nr,)
    grid_min_eig: FloatArray         # (nθ, nr) smallest eigenvalue of sym(A)
    indefinite_fraction: float       # share of the grid where sym(A) has an eigenvalue < 0
    singular_fraction: float         # share of the grid with |det A| ≤ 1e-3·max|det A|
    a33_negative_theta: tuple[float, float]   # θ1 interval (mod 2π) where A33 < 0
    det_zero_times: tuple[float, ...]         # roots of det A(q(t)) on one period of the path
    indefinite_time_fraction: float           # share of that period where sym(A) is indefinite

    def table(self) -> list[tuple[str, str]]:
        """(defect, measured) rows for a report."""
        lo, hi = self.a33_negative_theta
        return [
            ("A not symmetric", f"A13 = {self.A13:.2f}, A31 = {self.A31:.2f} at q = "
             f"({self.q_asymmetry[0]:.4f}, {self.q_asymmetry[1]:.4f}, {self.q_asymmetry[2]:.4f})"),
            ("sym(A) indefinite", f"{100 * self.indefinite_fraction:.1f} % of the θ1 × q3 grid"),
            ("A33 < 0", f"θ1 ∈ ({lo:.4f}, {hi:.4f}) rad for every q3"),
            ("det A = 0 on the sinusoid", ", ".join(f"{t:.5f}" for t in self.det_zero_times)
             + " s"),
            ("indefinite along the sinusoid", f"{100 * self.indefinite_time_fraction:.1f} % of "
             "the period"),
        ]


class PaperArm:
    """The printed model of eq. 2 (see the module docstring), evaluated as printed."""

    __slots__ = ("params",)
    params: ArmParameters

    def __init__(self, params: ArmParameters | None = None) -> None:
        if params is not None and not isinstance(params, ArmParameters):
            raise ValueError(f"params: expected ArmParameters, got {type(params).__name__}")
        object.__setattr__(self, "params", params if params is not None else ArmParameters())

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"PaperArm is immutable ({name})")

    def __reduce__(self) -> tuple[type, tuple[ArmParameters]]:
        return (PaperArm, (self.params,))

    def A(self, q: ArrayLike) -> FloatArray:
        """The printed 'inertia' matrix A(q), (3, 3)."""
        th, _, q3 = v.vector("q", q)
        p = self.params
        s, c = np.sin(th), np.cos(th)
        A = np.zeros((3, 3))
        A[0, 0] = (4 * p.m1 * s - 4 * p.m2 * c) * q3 + p.I3
        A[0, 2] = (p.m1 + p.m2) * s * c * q3
        A[1, 1] = p.m3
        A[2, 0] = p.m1 * s * c
        A[2, 2] = 2 * (p.m1 * s + p.m2 * c)
        return A

    def B(self, q: ArrayLike) -> FloatArray:
        """Coefficients of the squared velocities (θ̇1², q̇2², q̇3²), (3, 3)."""
        th, _, q3 = v.vector("q", q)
        p = self.params
        s, c = np.sin(th), np.cos(th)
        B = np.zeros((3, 3))
        B[0, 0] = (p.m1 * s - 4 * p.m2 * c) * q3
        B[0, 2] = -p.m1 * c + p.m2 * s
        B[2, 0] = 2 * q3 * (p.m1 * s - p.m2 * c)
        return B

    def C(self, q: ArrayLike) -> FloatArray:
        """Coefficients of the velocity products (θ̇1 q̇2, θ̇1 q̇3, q̇2 q̇3), (3, 3)."""
        th, _, q3 = v.vector("q", q)
        p = self.params
        sc = np.sin(th) * np.cos(th)
        C = np.zeros((3, 3))
        C[0, 1] = -(p.m1 + p.m2) * sc * q3
        C[2, 1] = -(p.m1 + p.m2) * sc
        return C

    def D(self) -> FloatArray:
        """The printed gravity vector, (0, g (m2 + m3), 0) — the one correct list."""
        p = self.params
        return np.array([0.0, p.g * (p.m2 + p.m3), 0.0])

    @staticmethod
    def _velocity_terms(qd: FloatArray) -> tuple[FloatArray, FloatArray]:
        sq = qd * qd
        prod = np.array([qd[0] * qd[1], qd[0] * qd[2], qd[1] * qd[2]])
        return sq, prod

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> FloatArray:
        """τ of eq. 2 as printed."""
        qv, qdv, qddv = v.vector("q", q), v.vector("qd", qd), v.vector("qdd", qdd)
        sq, prod = self._velocity_terms(qdv)
        return self.A(qv) @ qddv + self.B(qv) @ sq + self.C(qv) @ prod + self.D()

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> FloatArray:
        """q̈ = A⁻¹ (τ − B v² − C v× − D); raises :class:`SingularInertiaError` where A is
        singular or sym(A) is not positive definite (no meaningful acceleration exists)."""
        qv, qdv, tv = v.vector("q", q), v.vector("qd", qd), v.vector("tau", tau)
        A = self.A(qv)
        lam_min = float(np.linalg.eigvalsh(0.5 * (A + A.T))[0])
        det = float(np.linalg.det(A))
        if lam_min <= 1e-9 * np.abs(A).max() or np.linalg.cond(A) > 1e12:
            raise SingularInertiaError(qv, lam_min, det)
        sq, prod = self._velocity_terms(qdv)
        rhs = tv - self.B(qv) @ sq - self.C(qv) @ prod - self.D()
        return np.asarray(np.linalg.solve(A, rhs), dtype=np.float64)

    def det_A(self, q: ArrayLike) -> float:
        """det A(q) = A22 (A11 A33 − A13 A31)."""
        return float(np.linalg.det(self.A(q)))

    def audit(self, q: ArrayLike = PAPER_SETPOINT, *, n_theta: int = 721, n_q3: int = 61,
              q3_range: tuple[float, float] | None = None,
              path: Callable[[float], FloatArray] = paper_sinusoid, period: float = 1.0,
              n_path: int = 20001) -> AuditReport:
        """Check the printed model: asymmetry at ``q``, definiteness and singularity on a
        θ1 × q3 grid (A depends on nothing else), and det A along ``path`` over one ``period``
        (default: the paper's sinusoid), its roots refined by Brent's method."""
        qv = v.vector("q", q)
        A = self.A(qv)
        lo, hi = q3_range if q3_range is not None else (self.params.q_min[2],
                                                       self.params.q_max[2])
        thetas = np.linspace(-np.pi, np.pi, n_theta)
        q3s = np.linspace(lo, hi, n_q3)
        min_eig = np.empty((n_theta, n_q3))
        dets = np.empty((n_theta, n_q3))
        for i, th in enumerate(thetas):
            for j, r in enumerate(q3s):
                Ag = self.A((th, 0.0, r))
                min_eig[i, j] = np.linalg.eigvalsh(0.5 * (Ag + Ag.T))[0]
                dets[i, j] = np.linalg.det(Ag)
        p = self.params
        phi = float(np.arctan2(p.m2, p.m1))

        from scipy.optimize import brentq  # scipy.optimize costs ~0.4 s at import: only here

        ts = np.linspace(0.0, period, n_path)
        dpath = np.array([self.det_A(path(t)) for t in ts])
        roots = []
        for k in np.flatnonzero(np.sign(dpath[:-1]) * np.sign(dpath[1:]) < 0):
            roots.append(float(brentq(lambda t: self.det_A(path(t)), ts[k], ts[k + 1],
                                      xtol=1e-14)))
        eig_path = np.array([np.linalg.eigvalsh(0.5 * (Ap + Ap.T))[0]
                             for Ap in (self.A(path(t)) for t in ts)])
        return AuditReport(
            q_asymmetry=(float(qv[0]), float(qv[1]), float(qv[2])),
            A13=float(A[0, 2]), A31=float(A[2, 0]), asymmetry=float(A[0, 2] - A[2, 0]),
            grid_theta=thetas, grid_q3=q3s, grid_min_eig=min_eig,
            indefinite_fraction=float(np.mean(min_eig < 0.0)),
            singular_fraction=float(np.mean(np.abs(dets) <= 1e-3 * np.abs(dets).max())),
            a33_negative_theta=(np.pi - phi, 2 * np.pi - phi),
            det_zero_times=tuple(roots),
            indefinite_time_fraction=float(np.mean(eig_path[:-1] < 0.0)),
        )
