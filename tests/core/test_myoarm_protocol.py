"""MyoArm's thesis protocol (METHOD.md section 6): prescribed arm DoF beside muscle-driven ones.

``Options.kinematic`` / ``--myoarm protocol=thesis|driven=...|kinematic=...``: the named DoF
follow the recorded coordinates (armature + base-style actuator), the rest are moved by the
muscles; the CLI test runs the whole adaptation + c_i optimisation on the shared trial.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from synergist.cli import main
from synergist.cli import myoarm as cli_myoarm
from synergist.errors import SynergistError
from synergist.sim.base import at_rest
from synergist.sim.myoarm import simulate as MS
from synergist.sim.myoarm import spec as Sp
from synergist.sim.myoarm import targets as Tg

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real" / "markers_analogs.c3d"
KIN = ("elv_angle", "shoulder_rot", "pro_sup", "deviation")


@pytest.fixture(scope="module")
def kin_model():
    return Sp.build(Sp.Options(girdle="locked", hand_muscles="none", timestep_s=0.005, kinematic=KIN))[0]


def test_options_and_cli_parsing():
    assert Sp.Options(kinematic=["pro_sup", "elv_angle"]).kinematic == ("elv_angle", "pro_sup")
    assert cli_myoarm._options("protocol=thesis")["kinematic"] == KIN
    assert cli_myoarm._options("driven=shoulder_elv+elbow_flexion+flexion,girdle=locked")["kinematic"] == KIN
    assert cli_myoarm._options("kinematic=deviation+elv_angle")["kinematic"] == ("deviation", "elv_angle")
    with pytest.raises(SynergistError, match="'wrist' is not one of"):
        cli_myoarm._options("driven=wrist")
    with pytest.raises(SynergistError, match="at least one must be muscle-driven"):
        Sp.Options(kinematic=Sp.DOFS).check()
    with pytest.raises(SynergistError, match="need the moving base"):
        Sp.Options(kinematic=("pro_sup",), base=False).check()


def test_prescribed_dofs_follow_their_trajectory_and_the_rest_move_freely(kin_model):
    inf = MS.info(kin_model)
    assert inf.kinematic == KIN and len(inf.base_act) == 6 + len(KIN)
    T, rate = 101, 100.0
    t = np.arange(T) / rate
    q = np.zeros((T, 7))
    q[:, 0] = 0.4 + 0.3 * np.sin(2 * np.pi * t)          # elv_angle swings
    q[:, 2] = 0.2 - 0.4 * t                               # shoulder_rot ramps
    q[:, 4] = 0.3
    q[:, 6] = np.nan                                       # deviation undefined: held by interpolation
    q[:50, 6], q[60:, 6] = 0.1, 0.2
    traj = Tg.prescribed(at_rest(T, rate), q, KIN, cutoff_hz=None)
    assert traj.qpos.shape == (T, 10) and np.all(np.isfinite(traj.qpos))
    u = np.full((T, len(inf.muscles)), 0.05)
    q0 = np.array([0.4, 0.5, 0.2, 1.0, 0.3, 0.0, 0.1])
    res = MS.simulate(kin_model, u, rate, q0, base=traj)
    for j in (0, 2, 4):
        assert np.max(np.abs(res.q[:, j] - traj.qpos[:, 6 + KIN.index(Sp.DOFS[j])])) < 0.01  # rad
    assert np.ptp(res.q[:, 3]) > 0.05  # the elbow is free: it falls under gravity from 1 rad
    with pytest.raises(SynergistError, match="are prescribed"):
        MS.simulate(kin_model, u, rate, q0)
    with pytest.raises(SynergistError, match="10 columns|model prescribes 10"):
        MS.simulate(kin_model, u, rate, q0, base=at_rest(T, rate))


def test_optimise_cli_thesis_protocol_on_the_real_trial(tmp_path, capsys):
    """Issue 12's line: after adaptation and c_i optimisation, r^2 >= 0.9 on shoulder elevation
    and elbow flexion. The CLI's own build (coupled girdle) and weights (1 each; the wrist,
    which no channel of this trial reaches, is found passive and weighs 0.1); one round."""
    out = tmp_path / "r.json"
    rc = main(["optimise", "--model", "myoarm", "--targets", str(DATA), "--emg", str(DATA), "--n", "2",
               "--myoarm", "protocol=thesis", "--rounds", "1", "--out", str(out)])
    assert rc == 0
    rep = json.loads(out.read_text())
    assert rep["model"]["options"]["girdle"] == "coupled"
    assert rep["kinematic_dofs"] == list(KIN)
    assert rep["muscle_driven_dofs"] == ["shoulder_elv", "elbow_flexion", "flexion"]
    assert rep["passive_dofs"] == ["flexion"]  # no forearm channel on this trial: only baselines cross the wrist
    rows = {r["dof"]: r for r in rep["table"]}
    assert set(rows) == set(Sp.DOFS)
    for d in KIN:
        assert rows[d]["drive"] == "kinematic" and rows[d]["weight"] == 0.0
        assert rows[d]["r2_after_optimisation"] > 0.99  # prescribed from the markers
    assert rows["flexion"]["drive"] == "passive" and rows["flexion"]["weight"] == 0.1
    for d in ("shoulder_elv", "elbow_flexion"):
        assert rows[d]["drive"] == "muscles" and rows[d]["weight"] == 1.0
        assert rows[d]["r2_after_optimisation"] > rows[d]["r2_before"] + 0.5
        assert rows[d]["r2_after_optimisation"] >= 0.9  # measured 0.959 / 0.971
    assert rep["best_round"] == 1 and len(rep["rounds"]) == 1
    groups = rep["parameters"]["groups"]
    assert groups and all("F0_N_published" in m and "F0_N_fitted" in m for g in groups for m in g["muscles"])
    assert {r["channel"] for r in rep["muscle_map"]["not_mapped"]} == {"TrapU", "TrapL", "Gd_dent"}
    text = capsys.readouterr().out
    assert "muscle-driven: shoulder_elv, elbow_flexion, flexion" in text and "(kinematic)" in text
    assert "note: flexion is crossed by no muscle a synergy drives" in text
