"""The thesis experiment on the shared real upper-limb trial, from the command line alone
(issue 11, acceptance): ``extract --n 2`` -> ``adapt --targets`` -> ``optimise --targets`` on the
thesis arm, with the Table 4.2 rows, the trajectories and the stop reason in the report.

Data: ../shared/data/real/markers_analogs.c3d (13 EMG channels, 51 markers, 5.8 s at 100 Hz).
The trial has no forearm EMG, so the arm's wrist muscles m5/m6 get no drive (``--muscle-map
m5=none,m6=none``: the wrist is passive). The adaptation runs with a smaller search than the
CLI defaults (1 start, 16 scatter candidates, 10 iterations) to keep the test short; the r^2
per DoF are printed (``pytest -s``) for comparison with the thesis's 0.886 / 0.949 / 0.675.
"""

import csv
import json
import math
from pathlib import Path

import pytest

from synergist import cli
from synergist.sim.thesis import description as D

TRIAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real" / "markers_analogs.c3d"


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    if not TRIAL.is_file():
        pytest.fail(f"{TRIAL}: the shared upper-limb trial is missing")
    out = tmp_path_factory.mktemp("thesis")
    drive = ["--targets", str(TRIAL), "--synergies", str(out / "synergies.json"), "--muscle-map", "m5=none,m6=none"]
    assert cli.main(["extract", str(TRIAL), "--n", "2", "--out", str(out)]) == 0
    assert cli.main(["adapt", *drive, "--starts", "1", "--scatter", "16", "--max-iter", "10",
                     "--out", str(out / "adapt.json"), "--desc-out", str(out / "arm_adapted.json")]) == 0
    assert cli.main(["optimise", *drive, "--desc", str(out / "arm_adapted.json"), "--out", str(out / "optimise.json")]) == 0
    return out


def test_extract_takes_the_trials_emg_with_two_synergies(experiment):
    syn = json.loads((experiment / "synergies.json").read_text())
    assert syn["n_synergies"] == 2 and len(syn["W"][0]) == 2
    for emg in ("DeltA", "DeltP", "Bic", "TrpLg"):   # the arm's m1..m4
        assert emg in syn["muscles"]
    assert syn["trials"][0]["rate"] == 100.0 and len(syn["trials"][0]["C"][0]) == 580


def test_adaptation_stays_physiological_and_says_so(experiment):
    rep = json.loads((experiment / "adapt.json").read_text())
    assert rep["perturb"] == 0.0
    rows = rep["parameters"]
    assert len(rows) == 21
    for r in rows:
        assert r["lower"] - 1e-9 <= r["fitted"] <= r["upper"] + 1e-9, r
        named = any(n.startswith(f"{r['muscle'] or r['dof']} {r['parameter']} ") for n in rep["on_bounds"])
        assert named == (r["at_bound"] is not None), r
    for r in rows:
        if r["parameter"] == "F0_N":
            assert r["published"] == D.HOLZBAUR_2005[r["muscle"]][1]
            assert 0.5 * r["published"] - 1e-9 <= r["fitted"] <= 2.0 * r["published"] + 1e-9
    flagged = [r for r in rows if r["at_bound"]]
    assert len(rep["on_bounds"]) == len(flagged)
    arm = json.loads((experiment / "arm_adapted.json").read_text())
    assert arm["adapted_from"]["muscles"][0]["F0_N"] == D.HOLZBAUR_2005["m1"][1]


def test_report_holds_table_4_2_trajectories_and_stop(experiment):
    rep = json.loads((experiment / "optimise.json").read_text())
    stages = [r["stage"] for r in rep["table_4_2"]]
    assert stages == ["initial synergies", "after parameter adaptation", "after c_i optimisation (keyframes)"]
    assert [r["stage"] for r in rep["thesis_table_4_2"]] == ["thesis: after parameter adaptation",
                                                              "thesis: after c_i optimisation + filter"]
    for row in rep["table_4_2"]:
        for dof in D.DOFS:
            assert math.isfinite(row[dof]), row
    assert rep["stop"]["iterations"] >= 1 and rep["stop"]["reason"] and not rep["stop"]["no_progress"]
    assert rep["r2_definition"].startswith("r^2 = 1 - sum_k")
    assert rep["drive"]["muscles"]["m5"] is None and rep["drive"]["scaling"]["factors"]
    assert rep["targets"]["convention"]["shoulder"].startswith("shoulder_elevation")
    traj = rep["trajectories"]
    assert len(traj["time_s"]) == 580 and traj["frame"][-1] == 580
    with open(experiment / rep["trajectories_csv"]) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 580 and {"elbow_sim_deg", "elbow_target_deg", "c1", "c2"} <= set(rows[0])
    after_adapt, after_opt = rep["table_4_2"][1], rep["table_4_2"][2]
    # the optimisation improves the fit of the muscle-driven DoFs it can move
    assert after_opt["shoulder"] > after_adapt["shoulder"] and after_opt["elbow"] > after_adapt["elbow"]
    thesis = rep["thesis_table_4_2"][1]
    print("\nr^2 per DoF (shoulder / elbow / wrist) on markers_analogs.c3d, 2 synergies, passive wrist:")
    for row in rep["table_4_2"] + rep["thesis_table_4_2"]:
        print(f"  {row['stage']:<45} " + " / ".join(f"{row[d]:.3f}" if row[d] is not None else "n/a" for d in D.DOFS))
    print(f"  stop: {rep['stop']['iterations']} iterations ({rep['stop']['reason']}); thesis after "
          f"optimisation {thesis['shoulder']:.3f} / {thesis['elbow']:.3f} / {thesis['wrist']:.3f}")


WINDOWS = ("0:1.9", "1.9:3.8", "3.8:5.8")  # three disjoint windows of the 5.8 s trial


@pytest.mark.parametrize("n", [2, 3])
def test_the_experiment_holds_on_three_disjoint_windows(n, tmp_path):
    """Issue 19 item 10: ``extract --n N --window W`` -> ``optimise --targets`` with the CLI's
    defaults (adaptation included) on each window reaches the thesis's r^2 (shoulder 0.886, elbow
    0.949) on every one. The wrist, whose muscles get no drive, is left out of the match (a note says
    so) and reported; matching it took the second window's elbow to 0.918 (N = 2)."""
    r2 = {}
    for w in WINDOWS:
        out = tmp_path / w.replace(":", "-")
        assert cli.main(["extract", str(TRIAL), "--n", str(n), "--window", w, "--out", str(out)]) == 0
        assert cli.main(["optimise", "--targets", str(TRIAL), "--synergies", str(out / "synergies.json"),
                         "--muscle-map", "m5=none,m6=none", "--out", str(out / "optimise.json")]) == 0
        rep = json.loads((out / "optimise.json").read_text())
        kf = rep["keyframes"]
        assert kf["weights"]["wrist"] == 0.0 and any(n_.startswith("wrist: not matched") for n_ in kf["notes"])
        assert kf["weights"]["shoulder"] == kf["weights"]["elbow"] == 1.0
        r2[w] = kf["r2_after"]
    print(f"\nN = {n}: r^2 after (shoulder / elbow / wrist) per window: " +
          "; ".join(f"{w} s {v['shoulder']:.3f} / {v['elbow']:.3f} / {v['wrist']:.3f}" for w, v in r2.items()))
    for w, v in r2.items():
        assert v["shoulder"] >= 0.886 and v["elbow"] >= 0.949, (w, v)
