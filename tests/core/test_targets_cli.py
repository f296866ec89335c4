"""``simulate`` / ``adapt`` / ``optimise --targets FILE`` with ``--synergies`` or ``--emg``
(issue 11 items 5 and 6): real-target inputs, one-line errors, honest reports, no demo defaults.

The targets here are an angles.csv written from the demo's planted motion (the simulator's own
output, so the planted synergies must reproduce it: r^2 ~ 1); the thesis experiment on the
real upper-limb trial is tests/core/test_thesis_experiment.py.
"""

import csv
import json

import numpy as np
import pytest

from synergist import cli, defaults
from synergist.demo import data as demo_data
from synergist.demo import targets as demo_targets
from synergist.errors import SynergistError
from synergist.sim.thesis import description as D
from synergist.workflows import drive as Dr
from synergist.sim.thesis import optimise
from synergist.sim.thesis import targets as Tg

RATE = demo_data.MOCAP_RATE_HZ


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """An angles.csv of the planted 7 m throw (shoulder elevation, elbow and wrist flexion) and a
    synergies JSON holding the planted W (rows named by EMG muscle) and C."""
    out = tmp_path_factory.mktemp("targets")
    W, trials = demo_data.make_trials(0)
    trial = trials[-1]
    q = demo_targets.target_angles(W, trial["C"])
    t = np.arange(q.shape[0]) / RATE
    angles = out / "angles.csv"
    with open(angles, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_s", "shoulder_elevation_deg", "elbow_flexion_deg", "wrist_flexion_deg"])
        for ti, row in zip(t, np.degrees(q)):
            w.writerow([f"{ti:.4f}"] + [f"{v:.6f}" for v in row])
    syn = out / "synergies.json"
    syn.write_text(json.dumps({"muscles": [D.MUSCLE_EMG[m] for m in D.MUSCLES], "W": W.tolist(),
                               "trials": [{"name": trial["name"], "rate": RATE, "t0_s": 0.0,
                                           "C": trial["C"].tolist()}]}))
    # the same W with only the upper-arm muscles named: the wrist has no EMG
    arm_only = out / "synergies_no_wrist.json"
    arm_only.write_text(json.dumps({"muscles": ["DeltA", "DeltP", "Bic", "TrpLg", "Supra", "Pec"],
                                    "W": W.tolist(), "trials": [{"name": trial["name"], "rate": RATE,
                                                                 "C": trial["C"].tolist()}]}))
    return {"angles": angles, "synergies": syn, "no_wrist": arm_only, "q": q, "W": W, "C": trial["C"], "dir": out}


def test_simulate_targets_reproduces_the_planted_motion_and_reports_trajectories(files, tmp_path):
    out = tmp_path / "sim.json"
    rc = cli.main(["simulate", "--targets", str(files["angles"]), "--synergies", str(files["synergies"]),
                   "--out", str(out)])
    assert rc == 0
    rep = json.loads(out.read_text())
    assert min(rep["r2"].values()) > 0.999, rep["r2"]
    assert "SS_tot about the target mean" in rep["r2_definition"]
    traj = rep["trajectories"]
    T = files["q"].shape[0]
    assert traj["frame"][0] == 1 and traj["frame"][-1] == T and len(traj["time_s"]) == T
    assert np.allclose(traj["elbow_target_deg"], np.degrees(files["q"][:, 1]), atol=1e-3)
    assert rep["drive"]["scaling"]["C"].startswith("each c_i multiplied")
    assert rep["targets"]["convention"]["shoulder"].startswith("shoulder_elevation")
    csv_path = out.with_name(rep["trajectories_csv"])
    rows = list(csv.DictReader(open(csv_path)))
    assert len(rows) == T and float(rows[-1]["time_s"]) == pytest.approx((T - 1) / RATE)
    assert float(rows[10]["elbow_sim_deg"]) == pytest.approx(traj["elbow_sim_deg"][10])


def test_targets_need_a_drive_and_refuse_demo_inputs(files, capsys):
    assert cli.main(["simulate", "--targets", str(files["angles"])]) == 1
    assert "--synergies FILE or --emg FILE" in capsys.readouterr().err
    assert cli.main(["adapt", "--targets", str(files["angles"]), "--synergies", str(files["synergies"]),
                     "--perturb", "0.3"]) == 1
    err = capsys.readouterr().err
    assert "demo setting" in err and len(err.strip().splitlines()) == 1
    assert cli.main(["optimise", "--targets", str(files["angles"]), "--synergies", str(files["synergies"]),
                     "--perturb", "0.3"]) == 1
    assert "demo setting" in capsys.readouterr().err


def test_missing_emg_for_a_model_muscle_is_one_line_and_muscle_map_fixes_it(files, capsys, tmp_path):
    rc = cli.main(["simulate", "--targets", str(files["angles"]), "--synergies", str(files["no_wrist"])])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert "m5 (WrstF)" in err and "m6 (WrstE)" in err and "--muscle-map" in err
    out = tmp_path / "sim.json"
    assert cli.main(["simulate", "--targets", str(files["angles"]), "--synergies", str(files["no_wrist"]),
                     "--muscle-map", "m5=Supra,m6=none", "--out", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["drive"]["muscles"]["m5"] == "Supra" and rep["drive"]["muscles"]["m6"] is None
    assert any("m6 has no EMG" in n for n in rep["drive"]["notes"])
    with pytest.raises(SynergistError, match="m7=Bic"):
        Dr.parse_muscle_map("m7=Bic")


def test_windows_and_spans_out_of_range_are_one_line_errors(files, capsys, tmp_path):
    T = files["q"].shape[0]
    end = (T - 1) / RATE
    assert cli.main(["simulate", "--targets", str(files["angles"]), "--synergies", str(files["synergies"]),
                     "--window", f"0.5:{end + 1:g}"]) == 1
    err = capsys.readouterr().err
    assert "window" in err and f"{end:g} s" in err and len(err.strip().splitlines()) == 1
    assert cli.main(["simulate", "--targets", str(files["angles"]), "--synergies", str(files["synergies"]),
                     "--window", "abc"]) == 1
    assert "START:STOP in seconds" in capsys.readouterr().err
    out = tmp_path / "w.json"
    assert cli.main(["simulate", "--targets", str(files["angles"]), "--synergies", str(files["synergies"]),
                     "--window", "0.5:1.5", "--out", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["span_s"] == pytest.approx([0.5, 1.5]) and rep["n_samples"] == 101
    # targets shorter than the drive
    short = tmp_path / "short.csv"
    lines = open(files["angles"]).read().splitlines()
    short.write_text("\n".join(lines[:50]) + "\n")
    assert cli.main(["simulate", "--targets", str(short), "--synergies", str(files["synergies"])]) == 1
    err = capsys.readouterr().err
    assert "the targets span 0-0.48 s" in err and "--window" in err


def test_keyed_targets_json_frames_are_one_based(files, capsys, tmp_path):
    """The demo's keyed-targets JSON: frame T is the last frame, frame 0 and T + 1 are errors."""
    T = files["q"].shape[0]
    good = tmp_path / "keys.json"
    good.write_text(json.dumps({"frames": [1, 100, T], "angles_rad": files["q"][[0, 99, T - 1]].tolist()}))
    assert cli.main(["optimise", "--no-adapt", "--max-iter", "1", "--allow-no-progress",
                     "--targets", str(good), "--out", str(tmp_path / "o.json")]) == 0
    for bad in (0, T + 1):
        path = tmp_path / f"bad{bad}.json"
        path.write_text(json.dumps({"frames": [1, bad], "angles_rad": files["q"][[0, 1]].tolist()}))
        assert cli.main(["optimise", "--no-adapt", "--targets", str(path)]) == 1
        err = capsys.readouterr().err
        assert f"frame {bad} is outside 1-{T} (frames are 1-based)" in err
        assert "internal error" not in err
    with pytest.raises(SynergistError, match="whole numbers"):
        Tg.frames_to_index([1.5], 10)
    # a stop after 0 iterations is a warning and exit 4 on the demo path too
    assert cli.main(["optimise", "--no-adapt", "--max-iter", "0", "--targets", str(good)]) == 4
    assert "stopped after 0 iterations" in capsys.readouterr().err


def test_optimise_targets_reports_stop_and_a_stop_at_zero_iterations_fails(files, capsys, tmp_path):
    out = tmp_path / "opt.json"
    args = ["optimise", "--targets", str(files["angles"]), "--synergies", str(files["synergies"]),
            "--no-adapt", "--out", str(out)]
    assert cli.main(args + ["--max-iter", "0"]) == 4
    err = capsys.readouterr().err
    assert "0 iterations" in err and "--allow-no-progress" in err
    rep = json.loads(out.read_text())
    assert rep["stop"]["no_progress"] and rep["stop"]["iterations"] == 0
    assert cli.main(args + ["--max-iter", "0", "--allow-no-progress"]) == 0
    assert cli.main(args + ["--max-iter", "3"]) == 0
    rep = json.loads(out.read_text())
    assert rep["stop"]["iterations"] >= 1 and rep["stop"]["reason"] and not rep["stop"]["no_progress"]
    assert [r["stage"] for r in rep["table_4_2"]] == ["given arm (no adaptation)", "after c_i optimisation (keyframes)"]
    assert rep["settings"]["perturb"] == 0.0 and rep["settings"]["key_step"] == defaults.OPTIMISE["key_step"]
    assert rep["settings"]["defaults"]["reg_orig"] == defaults.OPTIMISE["reg_orig"]
    traj = rep["trajectories"]
    assert {"shoulder_sim_deg", "shoulder_target_deg", "shoulder_adapted_deg", "c1", "c1_start"} <= set(traj)
    assert out.with_name(rep["trajectories_csv"]).is_file()


def test_given_coefficients_above_one_are_never_clipped():
    """Unit-norm W spreads a synergy over several muscles, so c_i > 1 is legitimate: the key
    bounds reach 1 / max_j W_ji (and at least the given keys), and the start is kept as given."""
    model = __import__("synergist.sim.thesis.model", fromlist=["build_model"]).build_model(D.default_description())
    W = np.full((6, 1), 1 / np.sqrt(6))                  # unit column: 0.408 per muscle
    values = np.array([[0.2, 1.6, 2.1, 0.4]])
    prob = optimise.KeyProblem(model, W, [0, 10, 20, 29], values, np.arange(30),
                               np.zeros((30, 3)), n_frames=30)
    assert np.array_equal(prob.values0, values)
    assert prob.c_max[0] == pytest.approx(np.sqrt(6))   # 1 / 0.408: where the muscles saturate
    assert prob.upper.max() == pytest.approx(np.sqrt(6)) and prob.curves(prob.frames0, values).max() > 1.6


def test_drive_scales_w_to_unit_columns_and_c_with_them(files):
    W = np.vstack([files["W"], np.ones((2, files["W"].shape[1]))])  # two extra muscles
    names = [D.MUSCLE_EMG[m] for m in D.MUSCLES] + ["Supra", "Pec"]
    W6, used = Dr.model_rows(W, names)
    Wn, Cn, k = Dr.unit_columns(W6, files["C"])
    assert np.allclose(np.linalg.norm(Wn, axis=0), 1.0)
    assert np.allclose(Wn @ Cn, W6 @ files["C"])          # a = W C unchanged
    assert used == D.MUSCLE_EMG


def test_emg_drives_the_muscles_directly(files, tmp_path):
    """--emg: the recording's envelopes (the extract chain's defaults) drive m1..m6 (W = I)."""
    paths = demo_data.write_dataset(tmp_path / "demo", seed=0)
    truth = demo_data.load_truth(paths)
    trial = truth["trials"][-1]
    c3d = paths.parent / trial["file"]
    drv = Dr.from_emg(c3d)
    assert drv.kind == "emg" and np.array_equal(drv.W, np.eye(6)) and drv.C.shape[0] == 6
    assert drv.muscles == D.MUSCLE_EMG and drv.rate_hz == pytest.approx(100.0)
    assert 0.99 <= drv.C.max() <= 1.0 + 1e-9           # peak-normalised envelopes
    out = tmp_path / "emg.json"
    assert cli.main(["simulate", "--targets", str(files["angles"]), "--emg", str(c3d), "--out", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["drive"]["kind"] == "emg" and rep["drive"]["n_synergies"] == 6
    assert all(np.isfinite(v) for v in rep["r2"].values())
    assert cli.main(["simulate", "--targets", str(files["angles"]), "--emg", str(c3d),
                     "--synergies", str(files["synergies"])]) == 1
