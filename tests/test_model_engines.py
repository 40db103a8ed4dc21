"""CylindricalArm against two independent rigid-body engines reading the shipped URDF.

Pinocchio (``pin``: crba, nonLinearEffects, rnea, aba, computeCoriolisMatrix) and MuJoCo
(mj_fullM, qfrc_bias, mj_inverse, mj_forward) build the dynamics from the link inertials of
:func:`cyltrack.model.urdf_string`; CylindricalArm uses the closed form of the docs'
*Corrections*, §1. They must agree on M, C q̇ + G, inverse and forward dynamics to 1e-9
norm-wise relative error, ‖a − b‖ / max(‖b‖, 1) with b the engine's value, over 1000 seeded
random states per arm (half inside the joint limits, half anywhere in a box three times as
wide), with and without a 2.5 kg tip payload. Friction is not in the URDF, so the arm here
has none (the default).

The largest discrepancy per engine is recorded for the end-of-run summary (``record_figure``).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from cyltrack.model import ArmParameters, CylindricalArm, urdf_path, urdf_string

N_STATES = 1000
RTOL = 1e-9
PAYLOAD = 2.5  # kg
JOINTS = ("theta1", "q2", "q3")


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """‖a − b‖ / max(‖b‖, 1) (Frobenius norm for matrices); b is the reference."""
    return float(np.linalg.norm(a - b) / max(float(np.linalg.norm(b)), 1.0))


def random_states(rng: np.random.Generator, params: ArmParameters, n: int) -> dict[str, np.ndarray]:
    """n states: q inside the limits for the first half, in a box 3× as wide for the rest."""
    lo, hi = np.asarray(params.q_min), np.asarray(params.q_max)
    span = hi - lo
    half = n // 2
    q = np.vstack((rng.uniform(lo, hi, size=(half, 3)),
                   rng.uniform(lo - span, hi + span, size=(n - half, 3))))
    qd = rng.uniform(-1.0, 1.0, size=(n, 3)) * np.array([4.0, 2.0, 2.0])
    qdd = rng.uniform(-1.0, 1.0, size=(n, 3)) * np.array([30.0, 20.0, 20.0])
    tau = rng.uniform(-2.0, 2.0, size=(n, 3)) * np.asarray(params.tau_max)
    return {"q": q, "qd": qd, "qdd": qdd, "tau": tau}


# -- the two engines -------------------------------------------------------------------------

class PinocchioArm:
    """Pinocchio's view of a URDF; vectors are permuted to cyltrack's joint order by name."""

    def __init__(self, urdf: str, g: float) -> None:
        self.model = pin.buildModelFromXML(urdf)
        self.model.gravity.linear = np.array([0.0, 0.0, -g])
        self.data = self.model.createData()
        assert self.model.nq == self.model.nv == 3
        self.idx = np.array([self.model.idx_qs[self.model.getJointId(n)] for n in JOINTS])

    def _to_pin(self, x: np.ndarray) -> np.ndarray:
        out = np.empty(3)
        out[self.idx] = x
        return out

    def evaluate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 tau: np.ndarray) -> dict[str, np.ndarray]:
        m, d = self.model, self.data
        qp, vp, ap, tp = (self._to_pin(x) for x in (q, qd, qdd, tau))
        M = pin.crba(m, d, qp).copy()
        M = np.triu(M) + np.triu(M, 1).T          # crba fills the upper triangle
        ix = np.ix_(self.idx, self.idx)
        return {
            "M": M[ix],
            "bias": pin.nonLinearEffects(m, d, qp, vp)[self.idx],
            "inverse": pin.rnea(m, d, qp, vp, ap)[self.idx],
            "forward": pin.aba(m, d, qp, vp, tp)[self.idx],
            "coriolis": pin.computeCoriolisMatrix(m, d, qp, vp).copy()[ix],
        }


class MujocoArm:
    """MuJoCo's view of a URDF with joint limits and contacts disabled (random states may lie
    beyond the limits, where MuJoCo would otherwise add constraint forces)."""

    def __init__(self, urdf: str, g: float) -> None:
        self.model = mujoco.MjModel.from_xml_string(urdf)
        self.model.opt.gravity[:] = (0.0, 0.0, -g)
        self.model.jnt_limited[:] = 0
        self.model.opt.disableflags |= (mujoco.mjtDisableBit.mjDSBL_LIMIT
                                        | mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.data = mujoco.MjData(self.model)
        assert self.model.nq == self.model.nv == 3   # the fixed base is fused into the world
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINTS]
        self.qadr = self.model.jnt_qposadr[ids].copy()
        self.vadr = self.model.jnt_dofadr[ids].copy()

    def evaluate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 tau: np.ndarray) -> dict[str, np.ndarray]:
        m, d = self.model, self.data
        d.qpos[self.qadr] = q
        d.qvel[self.vadr] = qd
        d.qfrc_applied[self.vadr] = tau
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        assert d.nefc == 0, "a constraint acted on a random state"
        M = np.empty((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)   # MuJoCo >= 3.3 signature (m, d, dst)
        out = {"M": M[np.ix_(self.vadr, self.vadr)], "bias": d.qfrc_bias[self.vadr].copy(),
               "forward": d.qacc[self.vadr].copy()}
        d.qacc[self.vadr] = qdd
        mujoco.mj_inverse(m, d)
        out["inverse"] = d.qfrc_inverse[self.vadr].copy()
        return out


def cyltrack_values(arm: CylindricalArm, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                    tau: np.ndarray) -> dict[str, np.ndarray]:
    return {"M": arm.mass_matrix(q), "bias": arm.bias(q, qd),
            "inverse": arm.inverse_dynamics(q, qd, qdd),
            "forward": arm.forward_dynamics(q, qd, tau), "coriolis": arm.coriolis(q, qd)}


ENGINES: dict[str, Callable[[str, float], PinocchioArm | MujocoArm]] = {
    "pinocchio": PinocchioArm, "mujoco": MujocoArm}


# -- tests ---------------------------------------------------------------------------------------

def test_shipped_urdf_is_the_generated_one() -> None:
    assert urdf_path().read_text() == urdf_string()
    assert urdf_string(ArmParameters()) == urdf_string()
    assert urdf_string(ArmParameters(payload=PAYLOAD)) != urdf_string()


@pytest.mark.parametrize("engine", ["pinocchio", "mujoco"])
def test_engine_reads_the_arm_masses_and_joint_order(engine: str) -> None:
    """The URDF round trip: three joints named and ordered as cyltrack's, the link masses."""
    if engine == "pinocchio":
        pm = pin.buildModelFromUrdf(str(urdf_path()))
        assert [pm.names[i] for i in range(1, pm.njoints)] == list(JOINTS)
        masses = [pm.inertias[i].mass for i in range(1, pm.njoints)]
    else:
        mm = mujoco.MjModel.from_xml_path(str(urdf_path()))
        assert [mm.joint(i).name for i in range(mm.njnt)] == list(JOINTS)
        assert list(mm.jnt_qposadr) == [0, 1, 2]
        masses = [mm.body(mm.jnt_bodyid[i]).mass[0] for i in range(mm.njnt)]
    p = ArmParameters()
    np.testing.assert_allclose(masses, [p.m1, p.m2, p.m3], rtol=1e-15)


@pytest.mark.parametrize("payload", [0.0, PAYLOAD])
@pytest.mark.parametrize("engine", ["pinocchio", "mujoco"])
def test_dynamics_agree_with_engine(engine: str, payload: float, rng: np.random.Generator,
                                    record_figure: Callable[[str, float], None]) -> None:
    params = ArmParameters(payload=payload)
    arm = CylindricalArm(params)
    urdf = urdf_path().read_text() if payload == 0.0 else urdf_string(params)
    eng = ENGINES[engine](urdf, params.g)
    states = random_states(rng, params, N_STATES)
    worst: dict[str, float] = {}
    for k in range(N_STATES):
        args = tuple(states[n][k] for n in ("q", "qd", "qdd", "tau"))
        ours = cyltrack_values(arm, *args)
        theirs = eng.evaluate(*args)
        for name, ref in theirs.items():
            worst[name] = max(worst.get(name, 0.0), rel_err(ours[name], ref))
    for name, err in worst.items():
        record_figure(f"{engine} payload={payload:g} kg: max rel. error {name}", err)
    assert set(worst) >= {"M", "bias", "inverse", "forward"}
    bad = {name: err for name, err in worst.items() if not err <= RTOL}
    assert not bad, f"{engine}, payload {payload} kg: relative error above {RTOL}: {bad}"


def test_engines_see_the_payload() -> None:
    """The payload variant is not silently the bare arm: M33 grows by the payload mass."""
    params = ArmParameters(payload=PAYLOAD)
    q, z = np.array([0.3, 0.4, 0.6]), np.zeros(3)
    for cls in (PinocchioArm, MujocoArm):
        eng = cls(urdf_string(params), params.g)
        M = eng.evaluate(q, z, z, z)["M"]
        assert M[2, 2] == pytest.approx(params.m3 + PAYLOAD, rel=1e-12)
        assert M[0, 0] == pytest.approx(CylindricalArm(params).mass_matrix(q)[0, 0], rel=1e-12)


def test_comparison_detects_a_one_ppm_model_error(rng: np.random.Generator) -> None:
    """Negative control: the same comparison flags an arm whose m3 is off by one part in 1e6."""
    params = ArmParameters()
    wrong = CylindricalArm(params.replace(m3=params.m3 * (1 + 1e-6)))
    eng = PinocchioArm(urdf_path().read_text(), params.g)
    states = random_states(rng, params, 20)
    worst = max(rel_err(cyltrack_values(wrong, *a)["M"], eng.evaluate(*a)["M"])
                for a in zip(states["q"], states["qd"], states["qdd"], states["tau"], strict=True))
    assert worst > 100 * RTOL


def test_mujoco_limits_would_act_beyond_the_limits() -> None:
    """Why MujocoArm disables limits: with them on, a state past q3's upper limit gets a
    constraint row and the accelerations stop being the unconstrained dynamics."""
    model = mujoco.MjModel.from_xml_path(str(urdf_path()))
    assert model.jnt_limited.all()
    data = mujoco.MjData(model)
    data.qpos[:] = (0.0, 0.3, ArmParameters().q_max[2] + 0.1)
    mujoco.mj_forward(model, data)
    assert data.nefc >= 1
