"""Fuzzy inference for fuzzy sliding-mode control: a Mamdani 7×7 rule table on normalised (s, ṡ).

The paper compares against "fuzzy-SMC" without defining it. The design chosen
here is the usual one for manipulators: the discontinuous switching term sign(s) of SMC is
replaced by the output of a fuzzy system on the normalised sliding variable and its rate,

    τᵢ = τ_eq,i + Kᵢ · u(sᵢ/φ_s, ṡᵢ/φ_ṡ),      s = ė + λe,  e = q_d − q,

so u plays the part of sign(s) (it has the sign of s) and is smooth. This module is only the
inference u(s_n, ṡ_n); the law, its gains and scale factors φ live with the law.

Sets and rule base (Palm 1994; Liu & Wang 2011)
-----------------------------------------------
Inputs and output each have n = 7 triangular sets NB, NM, NS, ZE, PS, PM, PB, indexed 0 … 6, with
peaks p_k = (k − 3)/3 on the universe [−1, 1]. Set k rises from p_{k−1} to 1 at p_k and falls to
0 at p_{k+1}; the end sets NB and PB are the half-triangles that peak at −1 and +1 (inputs are
clipped to [−1, 1] first, so at the ends they act as shoulders). The sets of each input form a
partition of unity, so at most 2 × 2 = 4 rules fire at once.

The table is the diagonal (Toeplitz) rule base of fuzzy sliding-mode control: with centred
indices i' = i − 3, j' = j − 3,

    IF s_n is Aᵢ AND ṡ_n is A_j THEN u is B_k,   k' = sat(i' + j') = clip(i' + j', −3, 3),

i.e. the output set depends only on i' + j', the discrete distance from the switching line
s + ṡ = 0 of the phase plane (Palm 1994). The sign convention makes u increase in both inputs with
u > 0 where s, ṡ > 0 (PB, PB → PB), the sign of s as in τ = … + K·sign(s) above. The table is
antisymmetric, k(6 − i, 6 − j) = 6 − k(i, j), so u is odd: u(−s, −ṡ) = −u(s, ṡ), u(0, 0) = 0.

Inference (Mamdani, as scikit-fuzzy's ``skfuzzy.control`` does it; compared in the tests)
-----------------------------------------------------------------------------------------
- Rule strength: w_ij = μᵢ(s_n) · μ_j(ṡ_n) (AND = product, default) or min(μᵢ, μ_j).
- Accumulation of the rules that share an output set k:
  α_k = min(1, Σ_{k(i,j)=k} w_ij) (bounded sum, default) or max w_ij.
- Implication clips each output set at its level, aggregation over sets is the maximum:
  μ(y) = max_k min(α_k, B_k(y)).
- Defuzzification is the centroid over the output universe [−1, 1]:
  u = ∫ y μ(y) dy / ∫ μ(y) dy.

Why product/sum by default: with scikit-fuzzy's defaults (AND = min, accumulation = max) u is not
monotone. At s_n = 1 the rules (PB, PS) and (PB, PM) both give PB; at ṡ_n = 1/3 one of them fires
fully (α_PB = 1, u = 8/9), at ṡ_n = 1/2 each fires at ½ and the maximum keeps α_PB = ½, so u drops
to 47/54 = 8/9 − 1/54 before rising again to 8/9 at ṡ_n = 2/3. Summing the strengths of rules
that share a consequent removes the dip: with product AND, Σ_k α_k = Σ_ij μᵢμ_j = 1 (the bound
never binds), α is bilinear in the inputs, and u is non-decreasing in each input (checked on a
grid in the tests). Both variants are selectable (``conjunction``, ``accumulation``) and both are
compared with scikit-fuzzy.

Exact centroid
--------------
The centroid is integrated exactly, not sampled. On [p_k, p_{k+1}] (width w, midpoint m,
t = (y − p_k)/w ∈ [0, 1]) only B_k = 1 − t and B_{k+1} = t are non-zero, so with a = α_k,
b = α_{k+1}

    μ = max(g, h),  g = min(a, 1 − t),  h = min(b, t),  and  max(g, h) = g + h − min(g, h),

where min(g, h) = min(c, t, 1 − t), c = min(a, b), is a trapezoid symmetric about t = ½. With
R(c) = c − c²/2 (area of min(c, t) on [0, 1]), Q(c) = c²/4 − c³/6 (its first moment about t = ½)
and c̄ = min(c, ½),

    A = R(a) + R(b) − (c̄ − c̄²),         Q_t = Q(b) − Q(a),
    ∫ μ dy = w·A,                         ∫ y μ dy = w·(m·A + w·Q_t).

The intervals are summed in mirror pairs (k, n − 2 − k) and the rule strengths in a mirror-closed
order, so for antisymmetric peaks and table u is odd to the last bit and u(0, 0) is exactly 0.
Because the output end sets are half-triangles, the largest output is the centroid of a fully
fired PB, u(1, 1) = 1 − (1/3)/3 = 8/9 for the default sets (:attr:`FuzzyRuleBase.u_saturation`):
the switching term K·u saturates at 8/9·K, not K.

Packed layout (``FuzzyRuleBase.pack()``, read by :func:`fuzzy_switch`)
----------------------------------------------------------------------
=========================  ======  ===========================================================
slice                      length  content
=========================  ======  ===========================================================
``[FZ_N]``                 1       n, the number of sets per variable
``[FZ_AND]``               1       0 = min, 1 = product
``[FZ_ACC]``               1       0 = max, 1 = bounded sum
``[FZ_PEAKS : +n]``        n       input set peaks (shared by s_n and ṡ_n)
``[FZ_PEAKS + n : +n]``    n       output set peaks
``[FZ_PEAKS + 2n : +n²]``  n²      rule table, row-major: entry i·n + j = k(i, j)
=========================  ======  ===========================================================

References: R. Palm, "Robust control by fuzzy sliding mode", Automatica 30(9):1429–1437, 1994;
J. Liu and X. Wang, *Advanced Sliding Mode Control for Mechanical Systems*, Springer/Tsinghua
University Press, 2011; scikit-fuzzy (``skfuzzy.control``, ``skfuzzy.defuzz``), the test oracle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from cyltrack import validation
from cyltrack.control.abi import NO_REFCOUNT
from cyltrack.validation import FloatArray

__all__ = [
    "ACCUMULATIONS",
    "CONJUNCTIONS",
    "FZ_ACC",
    "FZ_AND",
    "FZ_N",
    "FZ_PEAKS",
    "SET_NAMES_7",
    "FuzzyRuleBase",
    "diagonal_table",
    "fuzzy_switch",
    "infer",
    "packed_size",
    "rule_base_size",
    "uniform_peaks",
]

# Layout of the packed array (see the module table).
FZ_N, FZ_AND, FZ_ACC = 0, 1, 2
FZ_PEAKS = 3


def _rule_base_length(n: int) -> int:
    return FZ_PEAKS + 2 * n + n * n


#: the length of a packed rule base with ``n`` sets per variable (the layout above), compiled:
#: for a law that checks the rule base it is given (:func:`packed_size` is the validated,
#: plain-Python twin)
rule_base_size = njit(cache=True)(_rule_base_length)

#: Names of the 7 sets, index 0 … 6.
SET_NAMES_7 = ("NB", "NM", "NS", "ZE", "PS", "PM", "PB")

#: Allowed ``conjunction`` and ``accumulation`` names → their packed codes.
CONJUNCTIONS = {"min": 0.0, "product": 1.0}
ACCUMULATIONS = {"max": 0.0, "sum": 1.0}


def _check_n(name: str, n: object, least: int) -> int:
    return validation.integer(name, n, minimum=least, limit="fuzzy_sets")


def packed_size(n_sets: int) -> int:
    """Length of the packed array for ``n_sets`` sets per variable: 3 + 2n + n²."""
    return _rule_base_length(_check_n("n_sets", n_sets, 2))


def uniform_peaks(n_sets: int) -> FloatArray:
    """Equally spaced peaks p_k = (k − z)/z on [−1, 1], z = (n − 1)/2; exactly antisymmetric."""
    n = _check_n("n_sets", n_sets, 2)
    z = (n - 1) / 2.0
    return np.array([(k - z) / z for k in range(n)], dtype=np.float64)


def diagonal_table(n_sets: int = 7) -> NDArray[np.int64]:
    """The diagonal rule table k(i, j) = clip(i + j − z, 0, n − 1), z = (n − 1)/2, n odd.

    In centred indices k' = sat(i' + j') (Palm 1994; Liu & Wang 2011).
    """
    n = _check_n("n_sets", n_sets, 3)
    if n % 2 == 0:
        raise ValueError(f"n_sets: the diagonal table needs an odd number of sets (with a ZE "
                         f"set), got {n}")
    z = (n - 1) // 2
    i, j = np.indices((n, n))
    return np.clip(i + j - z, 0, n - 1).astype(np.int64)


def _check_peaks(name: str, value: ArrayLike | None, n: int) -> FloatArray:
    if value is None:
        return uniform_peaks(n)
    try:
        p = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected {n} real numbers, got {value!r}") from exc
    if p.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},) for n_sets = {n}, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: must be finite, got {p}")
    if p[0] != -1.0 or p[-1] != 1.0:
        raise ValueError(f"{name}: the first and last peaks must be -1 and 1 (the universe "
                         f"[-1, 1]), got {p[0]} and {p[-1]}")
    if not np.all(np.diff(p) > 0.0):
        raise ValueError(f"{name}: peaks must be strictly increasing, got {p}")
    return p


def _check_table(value: ArrayLike | None, n: int) -> NDArray[np.int64]:
    if value is None:
        try:
            return diagonal_table(n)
        except ValueError as exc:
            raise ValueError(f"table: no default for n_sets = {n} ({exc}); pass one") from exc
    try:
        raw = np.array(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"table: expected an ({n}, {n}) array of set indices, "
                         f"got {value!r}") from exc
    if raw.shape != (n, n):
        raise ValueError(f"table: expected shape ({n}, {n}) for n_sets = {n}, "
                         f"got shape {raw.shape}")
    if raw.dtype == np.bool_ or not np.issubdtype(raw.dtype, np.integer):
        raise ValueError(f"table: entries must be integer set indices, got dtype {raw.dtype}")
    if raw.min() < 0 or raw.max() > n - 1:
        raise ValueError(f"table: entries must lie in [0, {n - 1}], got min {raw.min()} and "
                         f"max {raw.max()}")
    return raw.astype(np.int64)


@dataclass(frozen=True, eq=False)
class FuzzyRuleBase:
    """The sets, rule table and operators of the fuzzy switching term (module docstring).

    ============  ==========================  ===================================================
    field         default                     meaning
    ============  ==========================  ===================================================
    n_sets        7                           sets per variable (NB … PB for 7)
    table         diagonal, k' = sat(i'+j')   (n, n) int: output set of the rule (s_n set i,
                                              ṡ_n set j); stored as a read-only array
    input_peaks   (k − 3)/3                   peaks of the input sets on [−1, 1], shared by s_n
                                              and ṡ_n; strictly increasing, ends exactly at ±1
    output_peaks  (k − 3)/3                   peaks of the output sets on [−1, 1], same rules
    conjunction   "product"                   rule AND: "product" or "min"
    accumulation  "sum"                       rules sharing an output set: "sum" (bounded) or
                                              "max"; ("min", "max") is scikit-fuzzy's default
                                              and is not monotone (module docstring)
    ============  ==========================  ===================================================

    Each set k is the triangle with feet at the neighbouring peaks p_{k−1}, p_{k+1} and apex 1 at
    p_k (the end sets are half-triangles), so the peaks are all the breakpoints there are. All
    quantities are dimensionless. Equality compares the packed arrays.
    """

    n_sets: int = 7
    table: NDArray[np.int64] = None  # type: ignore[assignment]
    input_peaks: FloatArray = None  # type: ignore[assignment]
    output_peaks: FloatArray = None  # type: ignore[assignment]
    conjunction: str = "product"
    accumulation: str = "sum"
    _packed: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = _check_n("n_sets", self.n_sets, 2)
        table = _check_table(self.table, n)
        p_in = _check_peaks("input_peaks", self.input_peaks, n)
        p_out = _check_peaks("output_peaks", self.output_peaks, n)
        if self.conjunction not in CONJUNCTIONS:
            raise ValueError(f"conjunction: must be one of {sorted(CONJUNCTIONS)}, "
                             f"got {self.conjunction!r}")
        if self.accumulation not in ACCUMULATIONS:
            raise ValueError(f"accumulation: must be one of {sorted(ACCUMULATIONS)}, "
                             f"got {self.accumulation!r}")
        for arr in (table, p_in, p_out):
            arr.flags.writeable = False
        packed = np.empty(packed_size(n), dtype=np.float64)
        packed[FZ_N] = n
        packed[FZ_AND] = CONJUNCTIONS[self.conjunction]
        packed[FZ_ACC] = ACCUMULATIONS[self.accumulation]
        packed[FZ_PEAKS:FZ_PEAKS + n] = p_in
        packed[FZ_PEAKS + n:FZ_PEAKS + 2 * n] = p_out
        packed[FZ_PEAKS + 2 * n:] = table.ravel().astype(np.float64)
        packed.flags.writeable = False
        object.__setattr__(self, "n_sets", n)
        object.__setattr__(self, "table", table)
        object.__setattr__(self, "input_peaks", p_in)
        object.__setattr__(self, "output_peaks", p_out)
        object.__setattr__(self, "_packed", packed)

    def pack(self) -> FloatArray:
        """The flat, read-only float64 array :func:`fuzzy_switch` takes (layout in the module)."""
        return self._packed

    @property
    def u_saturation(self) -> float:
        """u(1, 1); for the diagonal table the largest output, 8/9 with the default sets.

        The switching term K·u of the law then saturates at K·u_saturation, not at K.
        """
        return float(fuzzy_switch(1.0, 1.0, self._packed))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FuzzyRuleBase):
            return NotImplemented
        return bool(np.array_equal(self._packed, other._packed))

    def __hash__(self) -> int:
        return hash(self._packed.tobytes())


# --------------------------------------------------------------------------- compiled kernel


@njit(cache=True)
def _ramp_area(c: float) -> float:
    """∫₀¹ min(c, t) dt = c − c²/2 for c ∈ [0, 1]."""
    return c - 0.5 * c * c


@njit(cache=True)
def _ramp_moment(c: float) -> float:
    """∫₀¹ (t − ½) min(c, t) dt = c²/4 − c³/6 for c ∈ [0, 1]."""
    return c * c * (0.25 - c / 6.0)


@njit(cache=True, **NO_REFCOUNT)
def _locate(x: float, rules: np.ndarray, off: int, n: int) -> tuple[int, float, float]:
    """Interval i with p_i ≤ x ≤ p_{i+1} and the memberships of sets i and i+1 at x."""
    i = 0
    while i < n - 2 and x > rules[off + i + 1]:
        i += 1
    lo = rules[off + i]
    hi = rules[off + i + 1]
    w = hi - lo
    return i, (hi - x) / w, (x - lo) / w


@njit(cache=True)
def _level(k: int, sum_acc: bool, o00: int, o01: int, o10: int, o11: int,
           w00: float, w01: float, w10: float, w11: float) -> float:
    """α_k, the accumulated strength of the four firing rules whose output set is k.

    Bounded sum min(1, Σ w) or maximum; the terms are combined as (w00 ⊕ w11) ⊕ (w01 ⊕ w10),
    an order the mirror (s, ṡ) → (−s, −ṡ) maps onto itself, so α is exactly mirror-symmetric.
    """
    d = w00 if o00 == k else 0.0
    e = w11 if o11 == k else 0.0
    f = w01 if o01 == k else 0.0
    g = w10 if o10 == k else 0.0
    if sum_acc:
        return min((d + e) + (f + g), 1.0)
    return max(max(d, e), max(f, g))


@njit(cache=True)
def _interval(lo: float, hi: float, a: float, b: float) -> tuple[float, float]:
    """(∫ μ dy, ∫ y μ dy) over [lo, hi] of μ = max(min(a, B_lo), min(b, B_hi)) (module doc)."""
    if a == 0.0 and b == 0.0:
        return 0.0, 0.0
    w = hi - lo
    mid = 0.5 * (lo + hi)
    c = min(a, b, 0.5)
    area_t = _ramp_area(a) + _ramp_area(b) - (c - c * c)
    moment_t = _ramp_moment(b) - _ramp_moment(a)
    return w * area_t, w * (mid * area_t + w * moment_t)


# called per lane many times a period (inside FSMC's implicit step's root search) with the rule
# base, a slice of the law's gains that a batch's threads share: abi.NO_REFCOUNT
@njit(cache=True, **NO_REFCOUNT)
def fuzzy_switch(s_n: float, sd_n: float, rules: np.ndarray) -> float:
    """The fuzzy switching term u(s_n, ṡ_n) ∈ [−1, 1] (Mamdani inference, exact centroid).

    ``s_n`` = s/φ_s and ``sd_n`` = ṡ/φ_ṡ are the normalised sliding variable and its rate
    (dimensionless), clipped here to [−1, 1]; ``rules`` is ``FuzzyRuleBase.pack()``. A NaN
    input gives NaN (so a diverging loop stays visible). Allocation-free; ``rules`` is not
    validated here (the dataclass did it).
    """
    if not (s_n == s_n and sd_n == sd_n):
        return np.nan
    n = int(rules[FZ_N])
    product_and = rules[FZ_AND] == 1.0
    sum_acc = rules[FZ_ACC] == 1.0
    off_in = FZ_PEAKS
    off_out = FZ_PEAKS + n
    off_tab = FZ_PEAKS + 2 * n
    x = min(max(s_n, -1.0), 1.0)
    y = min(max(sd_n, -1.0), 1.0)
    i, ms0, ms1 = _locate(x, rules, off_in, n)
    j, md0, md1 = _locate(y, rules, off_in, n)
    # the four rules that can fire: (i, j), (i, j+1), (i+1, j), (i+1, j+1)
    o00 = int(rules[off_tab + i * n + j])
    o01 = int(rules[off_tab + i * n + j + 1])
    o10 = int(rules[off_tab + (i + 1) * n + j])
    o11 = int(rules[off_tab + (i + 1) * n + j + 1])
    if product_and:
        w00, w01, w10, w11 = ms0 * md0, ms0 * md1, ms1 * md0, ms1 * md1
    else:
        w00, w01, w10, w11 = min(ms0, md0), min(ms0, md1), min(ms1, md0), min(ms1, md1)
    # sum the n − 1 output intervals in mirror pairs (k, n − 2 − k): exact oddness
    n_int = n - 1
    area = 0.0
    moment = 0.0
    for k in range(n_int // 2):
        kk = n_int - 1 - k
        a1, m1 = _interval(
            rules[off_out + k], rules[off_out + k + 1],
            _level(k, sum_acc, o00, o01, o10, o11, w00, w01, w10, w11),
            _level(k + 1, sum_acc, o00, o01, o10, o11, w00, w01, w10, w11))
        a2, m2 = _interval(
            rules[off_out + kk], rules[off_out + kk + 1],
            _level(kk, sum_acc, o00, o01, o10, o11, w00, w01, w10, w11),
            _level(kk + 1, sum_acc, o00, o01, o10, o11, w00, w01, w10, w11))
        area += a1 + a2
        moment += m1 + m2
    if n_int % 2 == 1:
        k = n_int // 2
        a1, m1 = _interval(
            rules[off_out + k], rules[off_out + k + 1],
            _level(k, sum_acc, o00, o01, o10, o11, w00, w01, w10, w11),
            _level(k + 1, sum_acc, o00, o01, o10, o11, w00, w01, w10, w11))
        area += a1
        moment += m1
    return moment / area


@njit(cache=True)
def _infer_many(s_n: np.ndarray, sd_n: np.ndarray, rules: np.ndarray, out: np.ndarray) -> None:
    for k in range(s_n.size):
        out[k] = fuzzy_switch(s_n[k], sd_n[k], rules)


_DEFAULT = FuzzyRuleBase()


def infer(s_n: ArrayLike, sd_n: ArrayLike,
          rule_base: FuzzyRuleBase | None = None) -> float | FloatArray:
    """u(s_n, ṡ_n) for scalars or broadcastable arrays (Python side of :func:`fuzzy_switch`).

    Inputs are dimensionless (already divided by their scale factors) and clipped to [−1, 1];
    ±inf is allowed (it clips), NaN raises ``ValueError``. Returns a float for scalar inputs,
    else an array of the broadcast shape.
    """
    rb = _DEFAULT if rule_base is None else rule_base
    if not isinstance(rb, FuzzyRuleBase):
        raise ValueError(f"rule_base: expected a FuzzyRuleBase, got {type(rb).__name__}")
    arrays = []
    for name, value in (("s_n", s_n), ("sd_n", sd_n)):
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: expected real numbers, got {value!r}") from exc
        if np.any(np.isnan(arr)):
            raise ValueError(f"{name}: must not be NaN")
        arrays.append(arr)
    try:
        s_b, sd_b = np.broadcast_arrays(*arrays)
    except ValueError as exc:
        raise ValueError(f"s_n, sd_n: shapes {arrays[0].shape} and {arrays[1].shape} do not "
                         f"broadcast") from exc
    s_flat = np.ascontiguousarray(s_b).ravel()
    sd_flat = np.ascontiguousarray(sd_b).ravel()
    out = np.empty(s_flat.size, dtype=np.float64)
    _infer_many(s_flat, sd_flat, rb.pack(), out)
    if s_b.ndim == 0:
        return float(out[0])
    return out.reshape(s_b.shape)
