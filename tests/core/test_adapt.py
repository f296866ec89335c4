"""Muscle-parameter adaptation (Eq 4.8) on the demo, and the simulate / adapt verbs."""

import json

import numpy as np
import pytest

from synergist import cli
from synergist.demo import data as demo_data
from synergist.errors import SynergistError
from synergist.sim.thesis import adapt as A
from synergist.demo import targets as demo_targets
from synergist.sim.thesis import description as D


@pytest.fixture(scope="module")
def throw():
    W, trials = demo_data.make_trials(seed=0)
    trial = trials[-1]  # a 7 m throw
    return W, trial["C"], demo_targets.target_angles(W, trial["C"])


def test_perturb_is_plus_minus_fraction_and_seeded():
    d0 = D.default_description()
    d1 = A.perturb(d0, 0.3, seed=5)
    assert d1 == A.perturb(d0, 0.3, seed=5) and d1 != A.perturb(d0, 0.3, seed=6)
    for m0, m1 in zip(d0["muscles"], d1["muscles"]):
        for key in ("F0_N", "r_m"):
            assert m1[key] / m0[key] == pytest.approx(1.3) or m1[key] / m0[key] == pytest.approx(0.7)
        assert 0.8 - 1e-12 <= m1["l_mr_m"] / m1["l_o_m"] <= 1.2 + 1e-12
        assert m1["l_mr_m"] != m0["l_mr_m"]
    for q0, q1 in zip(d0["dofs"], d1["dofs"]):
        assert abs(q1["rest_angle_rad"] / q0["rest_angle_rad"] - 1) == pytest.approx(0.3)


def test_adaptation_recovers_the_demo_from_30_percent_perturbation(throw):
    W, C, q = throw
    start = A.perturb(D.default_description(), 0.3, seed=1)
    res = A.adapt(start, W, C, q, starts=4, seed=1)
    assert res.seed == 1 and res.seconds > 0
    for dof in D.DOFS:
        assert res.r2_after[dof] >= 0.95, res.r2_after
        assert res.r2_after[dof] > res.r2_before[dof]
        assert res.per_dof[dof]["r2_isolated_after"] >= 0.95
    assert min(res.r2_before.values()) < 0.5  # the perturbation really hurt
    # the physiological bounds hold in the result (F0 0.5-2 x Holzbaur, l_mr/l_o 0.8-1.2,
    # |r| 0.5-2 x the model's start, sign kept, q_r inside the joint's range)
    d0 = D.default_description()
    for m0, m in zip(d0["muscles"], res.desc["muscles"]):
        assert 0.5 - 1e-9 <= m["F0_N"] / D.HOLZBAUR_2005[m["name"]][1] <= 2.0 + 1e-9
        assert np.sign(m["r_m"]) == np.sign(m0["r_m"])
        assert 0.5 - 1e-9 <= m["r_m"] / m0["r_m"] <= 2.0 + 1e-9
        assert 0.8 - 1e-9 <= m["l_mr_m"] / m["l_o_m"] <= 1.2 + 1e-9
    for d in res.desc["dofs"]:
        lo, hi = d["range_rad"]
        assert lo - 1e-9 <= d["rest_angle_rad"] <= hi + 1e-9
    # the report: every fitted value beside its start (and published value where there is one)
    rows = res.parameters
    assert len(rows) == 3 * (2 * 3 + 1)
    for r in rows:
        assert r["lower"] - 1e-9 <= r["fitted"] <= r["upper"] + 1e-9
        assert r["start"] == (D.muscle(start, r["muscle"])[r["parameter"]] if r["muscle"]
                              else D.dof(start, r["dof"])["rest_angle_rad"])
        assert r["fitted"] == (D.muscle(res.desc, r["muscle"])[r["parameter"]] if r["muscle"]
                               else D.dof(res.desc, r["dof"])["rest_angle_rad"])
    f0 = [r for r in rows if r["parameter"] == "F0_N"]
    assert [r["published"] for r in f0] == [D.HOLZBAUR_2005[m][1] for m in D.MUSCLES]
    for dof in D.DOFS:
        assert res.per_dof[dof]["solver"] and all(s["iterations"] is not None and s["reason"]
                                                   for s in res.per_dof[dof]["solver"])
    json.dumps(res.desc)
    json.dumps(res.per_dof)
    json.dumps(rows)


def test_parameter_table_says_when_a_value_sits_on_a_bound():
    start = D.default_description()
    fitted = D.default_description()
    D.muscle(fitted, "m3")["F0_N"] = 2.0 * D.HOLZBAUR_2005["m3"][1]     # the upper bound
    D.muscle(fitted, "m4")["l_mr_m"] = 0.8 * D.muscle(fitted, "m4")["l_o_m"]  # the lower bound
    D.dof(fitted, "elbow")["rest_angle_rad"] = 0.7                      # inside
    rows = {(r["muscle"] or r["dof"], r["parameter"]): r for r in A.parameter_table(start, fitted, ("elbow",))}
    assert rows[("m3", "F0_N")]["at_bound"] == "upper"
    assert rows[("m4", "l_mr_m")]["at_bound"] == "lower"
    assert rows[("elbow", "rest_angle_rad")]["at_bound"] is None
    assert rows[("m3", "r_m")]["at_bound"] is None
    assert rows[("m3", "F0_N")]["start"] == D.HOLZBAUR_2005["m3"][1]
    notes = A.on_bounds(A.parameter_table(start, fitted, ("elbow",)))
    assert len(notes) == 2 and "m3 F0_N" in notes[0] and "upper" in notes[0]


def test_a_start_outside_its_range_is_moved_into_it(throw):
    W, C, q = throw
    start = D.default_description()
    D.muscle(start, "m5")["F0_N"] = 10.0 * D.HOLZBAUR_2005["m5"][1]   # far above 2 x published
    D.dof(start, "wrist")["rest_angle_rad"] = 3.0                      # outside the wrist's range
    res = A.adapt(start, W, C, q, starts=1, seed=0, dofs=("wrist",), max_iter=2, scatter=4)
    rows = {(r["muscle"] or r["dof"], r["parameter"]): r for r in res.parameters}
    assert rows[("m5", "F0_N")]["start_moved"] and rows[("m5", "F0_N")]["fitted"] <= 2.0 * 74.0 + 1e-9
    assert rows[("wrist", "rest_angle_rad")]["start_moved"]
    assert rows[("wrist", "rest_angle_rad")]["fitted"] <= D.dof(start, "wrist")["range_rad"][1] + 1e-9
    assert not rows[("m6", "F0_N")]["start_moved"]


def test_adapting_one_dof_leaves_the_others(throw):
    W, C, q = throw
    start = A.perturb(D.default_description(), 0.3, seed=2)
    res = A.adapt(start, W, C, q, starts=1, seed=0, dofs=("wrist",), max_iter=3, scatter=8)
    for name in ("m1", "m2", "m3", "m4"):
        assert D.muscle(res.desc, name) == D.muscle(start, name)
    assert D.muscle(res.desc, "m5") != D.muscle(start, "m5")
    assert set(res.per_dof) == {"wrist"}


def test_adapt_rejects_bad_input(throw):
    W, C, q = throw
    with pytest.raises(SynergistError, match="target angles"):
        A.adapt(D.default_description(), W, C, q[:-1])
    with pytest.raises(SynergistError, match="DoF"):
        A.adapt(D.default_description(), W, C, q, dofs=("knee",))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    return demo_data.write_dataset(out, seed=0)


def test_simulate_verb(dataset, tmp_path):
    out = tmp_path / "sim.json"
    xml = tmp_path / "arm.xml"
    rc = cli.main(["simulate", "--truth", str(dataset.parent), "--out", str(out), "--model-out", str(xml),
                   "--trial", "throw_2m_01,throw_7m_06"])
    assert rc == 0
    result = json.loads(out.read_text())
    assert set(result["trials"]) == {"throw_2m_01", "throw_7m_06"}
    assert min(result["r2"].values()) > 0.999
    assert result["realtime_factor"] > 1 and result["seed"] == 0
    assert xml.read_text().startswith("<mujoco")
    assert cli.main(["simulate", "--truth", str(dataset.parent), "--trial", "nope"]) == 1


def test_adapt_verb(dataset, tmp_path):
    out, desc_out = tmp_path / "adapt.json", tmp_path / "desc.json"
    rc = cli.main(["adapt", "--truth", str(dataset), "--trial", "throw_4m_01", "--starts", "1",
                   "--out", str(out), "--desc-out", str(desc_out), "--seed", "3"])
    assert rc == 0
    result = json.loads(out.read_text())
    assert result["seed"] == 3 and result["trial"] == "throw_4m_01"
    assert min(result["r2_after"].values()) > 0.99  # unperturbed start: already at the optimum
    D.validate(json.loads(desc_out.read_text()))
    assert cli.main(["adapt", "--truth", str(dataset), "--perturb", "1.5"]) == 1


class _Ctx:
    def __init__(self, out, truth):
        self.out, self.seed, self.report, self.data = out, 0, {}, {"truth": truth}

    def log(self, msg):
        pass


def test_demo_stages(dataset, tmp_path):
    from synergist.demo import core_stages

    ctx = _Ctx(tmp_path, demo_data.load_truth(dataset))
    core_stages.stage_simulate(ctx)
    assert (tmp_path / "arm.xml").exists()
    sim = ctx.report["simulate"]
    assert set(sim["r2"]) == set(D.DOFS) and min(sim["r2_min"].values()) > 0.999
    assert sim["realtime_factor"] > 1
    core_stages.stage_adapt(ctx)
    rep = ctx.report["adapt"]
    assert min(rep["r2_after"].values()) >= 0.95 and rep["seconds"] > 0 and rep["perturb"] == 0.3
    assert json.loads((tmp_path / "arm_adapted.json").read_text())["muscles"][0]["name"] == "m1"
    json.dumps(ctx.report)
