"""Finding the EMG (analysis/emg_channels.py): the default channel choice of recordings.select,
pipeline.load_trials and the ``extract`` verb, on real files and on the spellings of major systems."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from synergist import cli
from synergist.analysis import emg_channels, pipeline, recordings
from synergist.errors import SynergistError

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
REAL = DATA / "real" / "markers_analogs.c3d"
EMG13 = ["Delt_ant.EMG1", "Delt_med.EMG2", "Delt_post.EMG3", "Biceps.EMG4", "Triceps.EMG5",
         "Trap_sup.EMG6", "Trap_inf.EMG7", "Gd_dent.EMG8", "Supra.EMG9", "Infra.EMG10",
         "Subscap.EMG11", "Pec.IM EMG12", "Gd_dors.IM EMG13"]
NO_EMG = [DATA / "c3d-samples" / "sample01" / "Eb015pi.c3d"] + sorted((DATA / "c3d-samples" / "sample08").glob("*.c3d"))


@pytest.mark.parametrize("label, muscle", [
    # the shared upper-limb trial (Vicon Nexus + Delsys Trigno)
    ("Delt_ant.EMG1", "deltoid anterior"), ("Delt_med.EMG2", "deltoid middle"),
    ("Delt_post.EMG3", "deltoid posterior"), ("Biceps.EMG4", "biceps brachii"),
    ("Triceps.EMG5", "triceps brachii"), ("Trap_sup.EMG6", "trapezius upper"),
    ("Trap_inf.EMG7", "trapezius lower"), ("Gd_dent.EMG8", "serratus anterior"),
    ("Supra.EMG9", "supraspinatus"), ("Infra.EMG10", "infraspinatus"), ("Subscap.EMG11", "subscapularis"),
    ("Pec.IM EMG12", "pectoralis major"), ("Gd_dors.IM EMG13", "latissimus dorsi"),
    # thesis and other short forms
    ("DeltA", "deltoid anterior"), ("Deltoid anterior", "deltoid anterior"), ("TrapU", "trapezius upper"),
    ("FCR", "flexor carpi radialis"), ("ECU", "extensor carpi ulnaris"), ("R_FCU", "flexor carpi ulnaris"),
    ("Lat Dorsi", "latissimus dorsi"), ("PecMaj", "pectoralis major"), ("Serratus Anterior", "serratus anterior"),
    # Noraxon-style ("RT"/"LT" side, dotted abbreviations)
    ("RT TIB.ANT.", "tibialis anterior"), ("LT GASTROC.MED", "gastrocnemius medialis"),
    ("RT VASTUS LAT.", "vastus lateralis"), ("LT RECTUS FEM.", "rectus femoris"),
    ("RT BICEPS FEM.", "biceps femoris"), ("RT SEMITEND.", "semitendinosus"), ("RT UPPER TRAP.", "trapezius upper"),
    ("LT GLUT.MED.", "gluteus medius"), ("RT DELTOID A.", "deltoid anterior"),
    # Delsys / Qualisys / BTS / Cortex styles
    ("R BICEPS BRACHII: EMG 1", "biceps brachii"), ("EMG 3 - Triceps", "triceps brachii"),
    ("R_BicepsBrachii", "biceps brachii"), ("TA_R", "tibialis anterior"), ("LTA", "tibialis anterior"),
    ("VL", "vastus lateralis"), ("Soleus L", "soleus"), ("Peroneus Longus", "peroneus longus"),
    ("Gluteus Maximus", "gluteus maximus"), ("Rectus Abdominis", "rectus abdominis"),
])
def test_muscle_spellings(label, muscle):
    kind = emg_channels.classify(label, unit="V")
    assert (kind.kind, kind.muscle) == ("emg", muscle), kind


@pytest.mark.parametrize("label, desc, unit, why", [
    ("Fx1", "", "N", "unit"), ("FZ2", "FORCE Z-COMP 2", "nt", "unit"), ("MX1", "X-MOMENT 1", "ntmm", "unit"),
    ("Fx", "", "V", "label"), ("Mz3", "", "", "label"), ("FP1 Fz", "", "", "label"), ("Force.Fz1", "", "", "label"),
    ("Moment.Mx2", "", "", "label"), ("LElbowAngles", "", "deg", "unit"), ("Knee Angle", "", "", "label"),
    ("LHipPower", "", "W", "unit"), ("Trigger", "", "V", "label"), ("Sync", "", "V", "label"),
    ("Sensor 1.ACC X1", "Delsys Trigno IMU", "g", "unit"), ("CH7", "X-ACCELEROMETER", "d.u.", "description"),
    ("CH16", "FORCE TRANSDUCER", "d.u.", "description"), ("Voltage.1", "", "V", "nothing"),
    ("Biceps", "", "N m", "unit"),
])
def test_never_emg(label, desc, unit, why):
    kind = emg_channels.classify(label, desc, unit)
    assert kind.kind == "other", kind
    key = {"unit": "unit", "label": "the label says", "description": "the description says",
           "nothing": "nothing"}[why]
    assert key in kind.reason, kind


def test_description_and_force_plate_rules():
    assert emg_channels.classify("CH17", "TIBIALIS ANTERIOR EMG - ELE#1", "d.u.").muscle == "tibialis anterior"
    assert emg_channels.classify("Voltage.1", "Analog EMG::Voltage [10,1]", "V").kind == "maybe"
    assert emg_channels.classify("Sensor 3.EMG3", "Delsys Trigno EMG 2.0::Sensor 3", "V").kind == "emg"
    assert emg_channels.classify("Pec.IM EMG12", "Delsys Trigno IMU EMG 2.0::Sensor 12", "V").kind == "emg"
    assert emg_channels.classify("Biceps", force_plate=True).kind == "other"
    for unit in ("V", "mV", "uV", "µV", "", "d.u."):
        assert emg_channels.classify("Biceps", unit=unit).kind == "emg", unit


def test_default_choice_on_the_real_trial():
    rec = recordings.load_c3d(REAL)
    with pytest.warns(recordings.RecordingWarning) as caught:
        labels, names, data, excluded = recordings.select(rec)
    assert sorted(labels) == sorted(EMG13)  # exactly the 13 (the file stores them in lexical order)
    assert names[labels.index("Gd_dent.EMG8")] == "Gd_dent" and names[labels.index("Pec.IM EMG12")] == "Pec"
    assert len(excluded) == 19 and all(lab.startswith("Sensor") for lab, _ in excluded)
    msgs = [str(w.message) for w in caught]
    # the six voltages described as "Analog EMG" are EMG-looking channels left out: named in a warning
    left = [m for m in msgs if "might be EMG but were left out" in m]
    assert len(left) == 1 and all(f"Voltage.{k}" in left[0] for k in range(1, 7))
    assert all(np.std(x) > 0 for x in data)


@pytest.mark.parametrize("path", NO_EMG + sorted((DATA / "real-throws").glob("*.c3d")), ids=lambda p: p.name)
def test_files_without_emg_are_refused_in_one_line(path):
    rec = recordings.load_c3d(path)
    with pytest.raises(SynergistError) as err:
        emg_channels.default_choice(rec)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(path)) and "no channel looks like EMG" in msg
    assert all(lab in msg for lab in rec.analog_labels) and "--channels" in msg


def test_cli_extract_takes_exactly_the_13_emg_channels(tmp_path, capsys):
    rc = cli.main(["extract", str(REAL), "--restarts", "3", "--out", str(tmp_path)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    out = json.loads((tmp_path / "synergies.json").read_text())
    assert len(out["muscles"]) == 13
    assert sorted(out["muscles"]) == sorted(["DeltA", "DeltM", "DeltP", "Bic", "TrpLg", "TrapU", "TrapL",
                                             "Gd_dent", "Supra", "Infra", "Subscap", "Pec", "Lasti"])
    assert any("Voltage.1" in w for w in out["warnings"])


@pytest.mark.parametrize("path", NO_EMG, ids=lambda p: p.name)
def test_cli_extract_refuses_files_without_emg(tmp_path, capsys, path):
    rc = cli.main(["extract", str(path), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "Traceback" not in err
    assert "no channel looks like EMG (channels: FX1, FY1, FZ1, MX1, MY1, MZ1, CH7, CH8, FX2" in err
    assert not (tmp_path / "synergies.json").exists()


def test_load_trials_default_matches_select():
    with pytest.warns(recordings.RecordingWarning) as caught:
        trials, excluded = pipeline.load_trials([str(REAL)])
    assert {"all zero", "left out"} <= {k for w in caught for k in ("all zero", "left out") if k in str(w.message)}
    assert sorted(trials[0].labels) == sorted(EMG13) and len(excluded) == 19


def test_explicit_channels_still_win():
    rec = recordings.load_c3d(DATA / "c3d-samples" / "sample01" / "Eb015pi.c3d")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        labels, _, _, _ = recordings.select(rec, channels=["CH7", "CH8"])
    assert labels == ["CH7", "CH8"]
