"""Posture-dependent moment arms (settings.moment_arms = "wrapping", sim/thesis/wrapping.py)."""

import json
import re
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from synergist.demo import data as demo_data
from synergist.errors import SynergistError
from synergist.sim.thesis import adapt as A
from synergist.demo import targets as demo_targets
from synergist.sim.thesis import description as D
from synergist.sim.thesis import model as Mo
from synergist.sim.thesis import muscle as M
from synergist.sim.thesis import simulate as S
from synergist.sim.thesis import wrapping as Wr

Q_REST = [D.REST_ANGLES_RAD[n] for n in D.DOFS]


@pytest.fixture(scope="module")
def wdesc():
    return D.with_moment_arms(D.default_description(), "wrapping")


@pytest.fixture(scope="module")
def warm(wdesc):
    return Mo.build_model(wdesc)


def _lengths(model, qpos):
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_fwdPosition(model, data)
    return data.ten_length.copy()


def _fd_moment_arm(model, j, q, h=1e-6):
    """-dL/dq (m) of all tendons w.r.t. DoF j at angle q (others at their rest angles)."""
    lo, hi = np.array(Q_REST), np.array(Q_REST)
    lo[j], hi[j] = q - h, q + h
    return -(_lengths(model, hi) - _lengths(model, lo)) / (2 * h)


def test_structure_and_constant_path_untouched(warm, wdesc):
    assert (warm.ntendon, warm.nu, warm.njnt) == (6, 6, 3)
    assert all(warm.wrap_type[warm.tendon_adr[t]] == mujoco.mjtWrap.mjWRAP_SITE for t in range(6))
    for m in wdesc["muscles"]:
        g = mujoco.mj_name2id(warm, mujoco.mjtObj.mjOBJ_GEOM, f"wrap_{m['name']}")
        assert warm.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER
        assert warm.geom_size[g, 0] == pytest.approx(abs(m["r_m"]))  # radius |r|
    np.testing.assert_allclose(warm.body_mass, Mo.build_model(D.default_description()).body_mass)
    np.testing.assert_allclose(warm.body_inertia, Mo.build_model(D.default_description()).body_inertia)
    const = Mo.build_model(D.default_description())
    assert all(const.wrap_type[const.tendon_adr[t]] == mujoco.mjtWrap.mjWRAP_JOINT for t in range(6))
    with pytest.raises(SynergistError, match="unwrap_angle_rad"):
        D.with_moment_arms(D.default_description(), "wrapping", unwrap_angle_rad=3.5)
    with pytest.raises(SynergistError, match="moment_arms"):
        D.with_moment_arms(D.default_description(), "spline")


def test_moment_arm_is_r_where_wrapped_and_varies_where_free(warm, wdesc):
    q_star = Wr.unwrap_angle(wdesc)
    qs = np.linspace(-1.45, 1.5, 60)  # inside every muscle's modelled window (module doc)
    for j, dof in enumerate(D.DOFS):
        arms = np.array([_fd_moment_arm(warm, j, q) for q in qs])
        for name in D.muscles_on(wdesc, dof):
            i, m = D.MUSCLES.index(name), D.muscle(wdesc, name)
            rho, r = arms[:, i], m["r_m"]
            beta = Wr.offset_angle(wdesc, name)
            documented = Wr.moment_arm(qs, r, q_star, beta)
            wrapped = documented == r
            assert wrapped.sum() >= 10, name
            np.testing.assert_allclose(rho[wrapped], r, rtol=0.01, err_msg=name)  # = r within 1 %
            np.testing.assert_allclose(rho, documented, rtol=0.01, atol=1e-5, err_msg=name)
            free = ~wrapped
            if name in ("m1", "m2", "m3", "m5"):  # these leave their cylinder inside qs
                assert free.sum() >= 5, name
                assert np.ptp(rho[free]) > 0.05 * abs(r), name  # posture-dependent
                assert np.all(np.abs(rho[free]) >= abs(r) * (1 - 1e-6)), name
            assert np.all(np.sign(rho) == np.sign(r)), name  # action kept
    # MuJoCo's own actuator moment (sparse) agrees with -dL/dq, sign convention dL/dq
    data = mujoco.MjData(warm)
    data.qpos[:] = [1.45, 1.3, -0.4]
    mujoco.mj_forward(warm, data)
    dense = np.zeros((warm.nu, warm.nv))
    mujoco.mju_sparse2dense(dense, data.actuator_moment, data.moment_rownnz, data.moment_rowadr, data.moment_colind)
    for j in range(3):
        lo, hi = data.qpos.copy(), data.qpos.copy()
        lo[j] -= 1e-6
        hi[j] += 1e-6
        fd = (_lengths(warm, hi) - _lengths(warm, lo)) / 2e-6
        np.testing.assert_allclose(dense[:, j], fd, atol=1e-7)
    # a table for the record: the shoulder flexor m1 (cm) at 0, 0.6, 1.2, 1.5, 2.0 rad
    table = {q: 100 * _fd_moment_arm(warm, 0, q)[0] for q in (0.0, 0.6, 1.2, 1.5, 2.0)}
    assert table[0.0] == pytest.approx(5.0, rel=1e-3) and table[2.0] > table[1.5] > table[1.2] + 0.5


def test_extensor_jump_is_beyond_the_documented_angle(warm, wdesc):
    """The measured limitation of the module doc: the extensors keep their action up to
    pi/2 + beta (m2 2.42 rad, m4 2.14 rad) and not far beyond."""
    for name, j in (("m2", 0), ("m4", 1)):
        beta = Wr.offset_angle(wdesc, name)
        i = D.MUSCLES.index(name)
        assert _fd_moment_arm(warm, j, 0.5 * np.pi + beta - 0.05)[i] < 0
        assert _fd_moment_arm(warm, j, 0.5 * np.pi + beta + 0.1)[i] > 0


def test_normalised_length_at_rest_angle(wdesc):
    d2 = json.loads(json.dumps(wdesc))
    for m, ratio in zip(d2["muscles"], (0.85, 1.1, 0.9, 1.2, 0.8, 1.05)):
        m["l_mr_m"] = ratio * m["l_o_m"]
    arm = Mo.build_model(d2)
    rng = d2["muscle_curve"]["range"]
    data = mujoco.MjData(arm)
    data.qpos[:] = Q_REST
    mujoco.mj_forward(arm, data)
    for i, m in enumerate(d2["muscles"]):
        lr = arm.actuator_lengthrange[i]
        assert (lr[1] - lr[0]) / (rng[1] - rng[0]) == pytest.approx(m["l_o_m"])  # L_opt = l_o
        assert M.normalised_length(data.actuator_length[i], lr, rng) == pytest.approx(m["l_mr_m"] / m["l_o_m"],
                                                                                     rel=1e-12)
    # the rest lengths differ from the constant model's -r q_r: they were measured
    const = Mo.build_model(D.default_description())
    assert not np.allclose(const.actuator_lengthrange, Mo.build_model(wdesc).actuator_lengthrange)


@pytest.mark.parametrize("q, act", [((1.2, 1.4, 0.5), 0.6), ((1.45, 0.9, -0.5), 0.8), ((0.2, 2.0, 1.1), 0.3)])
def test_static_force_matches_documented_formula(warm, wdesc, q, act):
    data = mujoco.MjData(warm)
    data.qpos[:] = q
    data.act[:] = act
    mujoco.mj_forward(warm, data)
    curve, rng = wdesc["muscle_curve"], wdesc["muscle_curve"]["range"]
    for i, m in enumerate(wdesc["muscles"]):
        L = data.ten_length[i]  # the wrapped length
        assert data.actuator_length[i] == L
        l = float(M.normalised_length(L, warm.actuator_lengthrange[i], rng))
        tension = float(M.hill_force(act, l, 0.0, m["F0_N"], curve))
        assert -data.actuator_force[i] == pytest.approx(tension, rel=1e-9, abs=1e-9)
    for j, dof in enumerate(D.DOFS):  # joint torque = sum tension x rho(q)
        lo, hi = np.array(q, float), np.array(q, float)
        lo[j] -= 1e-6
        hi[j] += 1e-6
        rho = -(_lengths(warm, hi) - _lengths(warm, lo)) / 2e-6
        torque = sum(-data.actuator_force[i] * rho[i] for i, n in enumerate(D.MUSCLES) if D.muscle(wdesc, n)["dof"] == dof)
        assert data.qfrc_actuator[j] == pytest.approx(torque, rel=1e-6)


def test_demo_throw_with_wrapping_runs_and_differs(warm):
    W, trials = demo_data.make_trials(seed=0)
    trial = trials[-1]  # a 7 m throw
    q_target = demo_targets.target_angles(W, trial["C"])
    a = S.activations_from_synergies(W, trial["C"])
    res = S.simulate(warm, a, q0=q_target[0])
    lo = np.array([D.DOF_RANGES_RAD[n][0] for n in D.DOFS])
    hi = np.array([D.DOF_RANGES_RAD[n][1] for n in D.DOFS])
    assert np.all(np.isfinite(res.q))
    assert np.all(res.q >= lo) and np.all(res.q <= hi)
    const = S.simulate(Mo.build_model(D.default_description()), a, q0=q_target[0])
    np.testing.assert_allclose(const.q, q_target, atol=1e-9)  # the constant arm reproduces the demo
    assert np.max(np.abs(res.q - const.q)) > 0.02  # rad: the posture-dependent arms change the throw


def test_export_keeps_lengthranges(tmp_path, warm, wdesc):
    path = Mo.export_mjcf(wdesc, tmp_path / "arm_wrap.xml")
    loaded = mujoco.MjModel.from_xml_path(str(path))
    # MjSpec.to_xml() writes 6 significant digits: the reload agrees to 1e-5 relative
    for name in ("actuator_lengthrange", "geom_size", "site_pos"):
        np.testing.assert_allclose(getattr(loaded, name), getattr(warm, name), rtol=1e-5, atol=1e-9, err_msg=name)
    root = ET.parse(path).getroot()
    muscles = [el for el in root.iter("general") if el.get("dyntype") == "muscle"]
    assert len(muscles) == 6
    for i, el in enumerate(muscles):  # the measured lengthranges are in the file, not recomputed
        np.testing.assert_allclose([float(v) for v in el.get("lengthrange").split()],
                                   warm.actuator_lengthrange[i], rtol=1e-5)
    assert len(re.findall("<spatial ", path.read_text())) == 6


def test_set_parameters_equals_recompiling(wdesc):
    d2 = json.loads(json.dumps(wdesc))
    D.muscle(d2, "m3").update(F0_N=700.0, l_mr_m=0.11, r_m=0.045)
    D.muscle(d2, "m2").update(r_m=-0.03)
    D.dof(d2, "elbow")["rest_angle_rad"] = 1.1
    fresh = Mo.build_model(d2)
    patched = Mo.set_parameters(Mo.build_model(wdesc), d2)
    for name in ("actuator_gainprm", "actuator_biasprm", "actuator_lengthrange", "geom_size", "site_pos"):
        np.testing.assert_allclose(getattr(patched, name), getattr(fresh, name), rtol=1e-12, atol=1e-14, err_msg=name)
    np.testing.assert_allclose(_lengths(patched, [0.3, 1.7, 0.2]), _lengths(fresh, [0.3, 1.7, 0.2]), atol=1e-14)
    bad = {"name": "m3", "F0_N": 1.0, "l_o_m": 0.1, "l_mr_m": 0.1, "r_m": -0.03}  # flexor -> extensor
    with pytest.raises(SynergistError, match="m3"):
        Mo.set_muscle(Mo.build_model(wdesc), bad, 1.0)


def test_batch_and_adapt_with_wrapping(wdesc, warm):
    rng = np.random.default_rng(4)
    batch = rng.uniform(0, 0.5, (3, 30, 6))
    qb = S.simulate_batch(warm, batch, threads=2)
    for i in range(3):
        np.testing.assert_allclose(qb[i], S.simulate(warm, batch[i]).q, atol=1e-12)
    W, trials = demo_data.make_trials(seed=0)
    C = trials[-1]["C"]
    q = S.simulate(warm, S.activations_from_synergies(W, C), q0=demo_targets.target_angles(W, C)[0]).q
    start = A.perturb(wdesc, 0.3, seed=2)
    res = A.adapt(start, W, C, q, starts=1, seed=0, dofs=("wrist",), max_iter=3, scatter=8)
    assert res.desc["settings"]["moment_arms"] == "wrapping"
    assert res.per_dof["wrist"]["r2_isolated_after"] > res.per_dof["wrist"]["r2_isolated_before"]
    assert res.per_dof["wrist"]["r2_isolated_after"] > 0.9
