"""Bad input to the model layer raises ValueError naming the argument and the constraint;
variants (payload, perturbed) are reproducible and stay within their stated bounds."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from cyltrack.model import ArmParameters, CylindricalArm, PaperArm
from cyltrack.model import params as layout

GOOD = np.array([0.1, 0.3, 0.6])


def call_with(method: str, arm: CylindricalArm | PaperArm, **bad: object) -> object:
    args = {"q": GOOD, "qd": GOOD, "qdd": GOOD, "tau": GOOD}
    args.update(bad)
    names = {"mass_matrix": ("q",), "gravity": ("q",), "friction": ("qd",),
             "coriolis": ("q", "qd"), "bias": ("q", "qd"), "energy": ("q", "qd"),
             "inverse_dynamics": ("q", "qd", "qdd"), "forward_dynamics": ("q", "qd", "tau"),
             "A": ("q",)}[method]
    return getattr(arm, method)(*(args[n] for n in names))


ARM_METHODS = [("mass_matrix", "q"), ("gravity", "q"), ("friction", "qd"), ("coriolis", "q"),
               ("coriolis", "qd"), ("bias", "qd"), ("energy", "q"), ("inverse_dynamics", "qdd"),
               ("forward_dynamics", "tau"), ("forward_dynamics", "q")]


@pytest.mark.parametrize(("method", "arg"), ARM_METHODS)
@pytest.mark.parametrize("value", [np.zeros(2), np.zeros((3, 1)), np.zeros(4), 1.0])
def test_wrong_shape(method: str, arg: str, value: object) -> None:
    with pytest.raises(ValueError, match=rf"^{arg}: expected shape \(3,\), got shape "):
        call_with(method, CylindricalArm(), **{arg: value})


@pytest.mark.parametrize(("method", "arg"), ARM_METHODS)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite(method: str, arg: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"^{arg}: must be finite, joint\(s\) \[2\]"):
        call_with(method, CylindricalArm(), **{arg: [0.1, value, 0.5]})


def test_not_numbers() -> None:
    with pytest.raises(ValueError, match=r"^q: expected 3 real numbers"):
        CylindricalArm().mass_matrix(["a", "b", "c"])


@pytest.mark.parametrize(("method", "arg"), [("A", "q"), ("inverse_dynamics", "qd"),
                                             ("forward_dynamics", "tau")])
def test_paper_arm_checks_its_input(method: str, arg: str) -> None:
    with pytest.raises(ValueError, match=rf"^{arg}: expected shape \(3,\)"):
        call_with(method, PaperArm(), **{arg: [1.0, 2.0]})
    with pytest.raises(ValueError, match=rf"^{arg}: must be finite"):
        call_with(method, PaperArm(), **{arg: [1.0, math.nan, 2.0]})


@pytest.mark.parametrize(("field", "value", "message"), [
    ("m1", -1.0, "m1: must be > 0, got -1.0"),
    ("m2", 0.0, "m2: must be > 0, got 0.0"),
    ("m3", math.nan, "m3: must be finite, got nan"),
    ("I3", -0.5, "I3: must be > 0, got -0.5"),
    ("l1", math.inf, "l1: must be finite, got inf"),
    ("g", -9.8, "g: must be > 0, got -9.8"),
    ("v_coulomb", 0.0, "v_coulomb: must be > 0, got 0.0"),
    ("payload", -2.5, "payload: must be >= 0, got -2.5"),
    ("c3", -0.1, "c3: must be >= 0, got -0.1"),
    ("c3", 1.0, "c3: must be <= l3 = 0.9"),
    ("m1", "heavy", "m1: expected a real number, got 'heavy'"),
    ("viscous", (1.0, -1.0, 0.0), "viscous: joint 2 must be >= 0.0, got -1.0"),
    ("coulomb", (0.0, 0.0, math.nan), "coulomb: must be finite, joint(s) [3]"),
    ("coulomb", (1.0, 2.0), "coulomb: expected shape (3,), got shape (2,)"),
    ("tau_max", (0.0, 1.0, 1.0), "tau_max: joint 1 must be > 0.0, got 0.0"),
    ("q_min", (0.0, 0.8, 0.3), "q_min/q_max: joint 2 needs q_min < q_max, got 0.8 >= 0.7"),
    # a check across two fields, broken by changing the other one (replace validates only the
    # fields it changes, and the checks that involve them)
    ("l3", 0.4, "c3: must be <= l3 = 0.4"),
    ("q_max", (1.0, 0.04, 0.9), "q_min/q_max: joint 2 needs q_min < q_max, got 0.05 >= 0.04"),
    ("stop_damping", (0.0, -1.0, 0.0), "stop_damping: joint 2 must be >= 0.0, got -1.0"),
])
def test_bad_parameters(field: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        ArmParameters(**{field: value})
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        ArmParameters().replace(**{field: value})
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        CylindricalArm(**{field: value})


def test_unknown_fields_are_named() -> None:
    pat = r"^ArmParameters: unknown field\(s\) \['foo'\]; known: \[.*'m1'.*\]"
    with pytest.raises(ValueError, match=pat):
        ArmParameters().replace(foo=1)
    with pytest.raises(ValueError, match=pat):
        ArmParameters.from_dict({"foo": 1, "m1": 2.0})
    with pytest.raises(ValueError, match=pat):
        CylindricalArm(foo=1)
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['_packed'\]"):
        ArmParameters().replace(_packed=np.zeros(layout.P_SIZE))
    with pytest.raises(ValueError, match=r"^params: expected ArmParameters, got dict"):
        CylindricalArm(params={"m1": 1.0})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^params: expected ArmParameters, got int"):
        PaperArm(params=42)  # type: ignore[arg-type]


def test_from_dict_rejects_non_mappings() -> None:
    with pytest.raises(ValueError, match=r"^data: expected a mapping"):
        ArmParameters.from_dict([("m1", 1.0)])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^data: keys must be field names \(str\), got 1"):
        ArmParameters.from_dict({1: 2.0})  # type: ignore[dict-item]


@pytest.mark.parametrize(("field", "value"), [
    ("m1", np.float64(30.0)), ("m2", 7), ("m3", 20.5), ("l1", 0.06), ("l2", 0.8), ("l3", 0.95),
    ("I3", 1.5), ("c3", 0.5), ("g", 9.81), ("payload", 1.25), ("viscous", [1.0, 2.0, 3.0]),
    ("coulomb", np.array([0.5, 0.0, 1.0])), ("v_coulomb", 0.02),
    ("q_min", (-3.0, 0.1, 0.35)), ("q_max", [3.0, 0.6, 0.85]), ("tau_max", (50, 500, 150)),
    ("stop_stiffness", (1e4, 1e5, 1e5)), ("stop_damping", (10.0, 100.0, 100.0)),
])
def test_replace_equals_a_new_set_of_parameters(field: str, value: object) -> None:
    # replace validates only the changed field: the same values, types and packed vector as
    # building the whole set anew
    base = ArmParameters(payload=0.5, viscous=(0.1, 0.2, 0.3))
    kwargs = {f.name: getattr(base, f.name) for f in dataclasses.fields(base) if f.init}
    fresh = ArmParameters(**{**kwargs, field: value})
    got = base.replace(**{field: value})
    assert got == fresh
    for f in dataclasses.fields(base):
        assert type(getattr(got, f.name)) is type(getattr(fresh, f.name)), f.name
    assert np.array_equal(got.pack(), fresh.pack()) and not got.pack().flags.writeable
    assert base.pack() is not got.pack() and base == ArmParameters(payload=0.5,
                                                                   viscous=(0.1, 0.2, 0.3))


def test_from_dict_and_replace_build_the_same_parameters() -> None:
    a = ArmParameters.from_dict({"m1": 30.0, "viscous": [1.0, 2.0, 3.0]})
    assert a == ArmParameters(m1=30.0, viscous=(1.0, 2.0, 3.0))
    assert a.viscous == (1.0, 2.0, 3.0) and isinstance(a.viscous, tuple)


def test_packed_layout_and_immutability() -> None:
    p = ArmParameters(payload=1.5, viscous=(1.0, 2.0, 3.0), coulomb=(4.0, 5.0, 6.0),
                      v_coulomb=0.2)
    v = p.pack()
    assert v.shape == (layout.P_SIZE,) and v.dtype == np.float64 and not v.flags.writeable
    assert (v[layout.P_M1], v[layout.P_M2], v[layout.P_M3]) == (p.m1, p.m2, p.m3)
    assert v[layout.P_J0] == pytest.approx(0.5 * (p.m1 + p.m2) * p.l1**2 + p.I3, rel=1e-15)
    assert (v[layout.P_C3], v[layout.P_G], v[layout.P_MP], v[layout.P_VC]) == (0.45, 9.8, 1.5,
                                                                                0.2)
    assert tuple(v[layout.P_VISC:layout.P_VISC + 3]) == (1.0, 2.0, 3.0)
    assert tuple(v[layout.P_COUL:layout.P_COUL + 3]) == (4.0, 5.0, 6.0)
    arm = CylindricalArm(p)
    with pytest.raises(AttributeError):
        arm.params = ArmParameters()  # type: ignore[misc]
    with pytest.raises(AttributeError):
        p.m1 = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        v[0] = 1.0


def test_with_payload() -> None:
    arm = CylindricalArm().with_payload(2.5)
    assert arm.params.payload == 2.5 and arm == CylindricalArm(payload=2.5)
    assert arm.mass_matrix(GOOD)[2, 2] == pytest.approx(arm.params.m3 + 2.5, rel=1e-15)
    with pytest.raises(ValueError, match=r"^mass: must be >= 0, got -1.0"):
        CylindricalArm().with_payload(-1.0)


# -- perturbed ------------------------------------------------------------------------------

PERTURBED = ("m1", "m2", "m3", "I3", "payload")


def test_perturbed_is_reproducible_and_seed_dependent() -> None:
    nominal = CylindricalArm(payload=2.0)
    a = nominal.perturbed(np.random.default_rng(7), 0.2)
    b = nominal.perturbed(np.random.default_rng(7), 0.2)
    c = nominal.perturbed(np.random.default_rng(8), 0.2)
    assert a == b and a.pack().tobytes() == b.pack().tobytes()
    assert a != c and a != nominal
    assert all(getattr(a.params, n) != getattr(c.params, n) for n in PERTURBED)
    assert nominal.perturbed(np.random.default_rng(7), 0.0) == nominal


@pytest.mark.parametrize("rel", [0.05, 0.3, 0.99])
def test_perturbed_stays_within_rel(rel: float) -> None:
    nominal = CylindricalArm(payload=2.0, viscous=(1.0, 1.0, 1.0))
    rng = np.random.default_rng(11)
    ratios = []
    for _ in range(200):
        arm = nominal.perturbed(rng, rel)
        r = [getattr(arm.params, n) / getattr(nominal.params, n) for n in PERTURBED]
        ratios.append(r)
        for name in ("l1", "l2", "l3", "c3", "g", "viscous", "coulomb", "q_min", "q_max",
                     "tau_max", "v_coulomb"):
            assert getattr(arm.params, name) == getattr(nominal.params, name)
        assert math.isclose(arm.params.I1, 0.5 * arm.params.m1 * arm.params.l1**2, rel_tol=1e-15)
    ratios_a = np.array(ratios)
    assert np.all(ratios_a >= 1.0 - rel) and np.all(ratios_a <= 1.0 + rel)
    # the draws use the band: some above 1 + rel/2, some below 1 − rel/2, per mass
    assert np.all((ratios_a > 1 + rel / 2).any(axis=0)) and np.all((ratios_a < 1 - rel / 2)
                                                                   .any(axis=0))


@pytest.mark.parametrize(("rng", "rel", "message"), [
    (np.random.default_rng(0), 1.0, "rel: must be < 1 (masses stay positive), got 1.0"),
    (np.random.default_rng(0), 2.5, "rel: must be < 1"),
    (np.random.default_rng(0), -0.1, "rel: must be >= 0, got -0.1"),
    (np.random.default_rng(0), math.nan, "rel: must be finite"),
    (42, 0.1, "rng: expected numpy.random.Generator, got int"),
    (np.random.RandomState(0), 0.1, "rng: expected numpy.random.Generator, got RandomState"),
    (None, 0.1, "rng: expected numpy.random.Generator, got NoneType"),
])
def test_perturbed_bad_arguments(rng: object, rel: float, message: str) -> None:
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        CylindricalArm().perturbed(rng, rel)  # type: ignore[arg-type]


def test_arms_pickle_and_come_back_equal() -> None:
    import pickle

    arm = CylindricalArm(payload=1.5, viscous=(1.0, 2.0, 3.0))
    back = pickle.loads(pickle.dumps(arm))
    assert back == arm and back.params == arm.params
    paper = pickle.loads(pickle.dumps(PaperArm()))
    assert paper.params == PaperArm().params
