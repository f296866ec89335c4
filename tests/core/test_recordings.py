"""C3D / CSV loading, channel selection and label mapping (analysis/recordings.py, channels.py)."""

from pathlib import Path

import numpy as np
import pytest

from synergist.analysis import channels, recordings
from synergist.errors import SynergistError

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
REAL = DATA / "real" / "markers_analogs.c3d"
EMG13 = ["Delt_ant.EMG1", "Delt_med.EMG2", "Delt_post.EMG3", "Biceps.EMG4", "Triceps.EMG5",
         "Trap_sup.EMG6", "Trap_inf.EMG7", "Gd_dent.EMG8", "Supra.EMG9", "Infra.EMG10",
         "Subscap.EMG11", "Pec.IM EMG12", "Gd_dors.IM EMG13"]


@pytest.fixture(scope="module")
def real():
    return recordings.load_c3d(REAL)


def test_real_file_metadata(real):
    assert real.analog.shape == (38, 11600) and real.analog_rate == 2000.0
    assert real.points.shape == (580, 51, 3) and real.point_rate == 100.0
    # Markers come in metres whatever the file's unit (this one stores mm).
    assert real.point_units == "m" and real.point_units_file == "mm" and real.analog_units[0] == "V"
    assert real.first_frame == 1 and real.t0_s == 0.0
    assert real.analog_descriptions[6].startswith("Delsys Trigno EMG")
    # The sternum marker sits 0.3..2 m above the floor: metres, not millimetres. Labels keep
    # their subject prefix ("Daphnee:STER") and match without it.
    assert 0.3 < np.nanmean(real.marker("STER")[:, 2]) < 2.0
    assert real.point_labels[14] == "Daphnee:STER" and real.marker_names[14] == "STER"


def test_emg_channels_by_label_not_position(real):
    labels, names, data, excluded = recordings.select(real, channels=EMG13)
    assert labels == EMG13 and not excluded
    assert names[:5] == ["DeltA", "DeltM", "DeltP", "Bic", "TrpLg"]
    # Stored in lexical order (EMG1, EMG10, ...): the data must follow the label, not the index.
    i = real.analog_labels.index("Biceps.EMG4")
    assert i != 3 + real.analog_labels.index("Delt_ant.EMG1")
    assert np.array_equal(data[3], real.analog[i])
    assert all(np.std(x) > 0 for x in data)


def test_muscle_names_pick_channels(real):
    labels, names, data, _ = recordings.select(real, muscles=["Bic", "DeltA", "TrpLg"])
    assert names == ["Bic", "DeltA", "TrpLg"]
    assert labels == ["Biceps.EMG4", "Delt_ant.EMG1", "Triceps.EMG5"]


def test_zero_channels_refused_with_warning(real):
    with pytest.warns(recordings.RecordingWarning, match="19 channel.s. all zero") as caught:
        labels, names, data, excluded = recordings.select(real, channels=r"EMG")
    assert len(excluded) == 19 and all(lab.startswith("Sensor") for lab, _ in excluded)
    assert len([w for w in caught if "all zero" in str(w.message)]) == 1  # one warning, not 19
    assert sorted(labels) == sorted(EMG13)
    with pytest.raises(SynergistError, match=r"every selected channel is all zero \(Sensor 12\.EMG12"):
        recordings.select(real, channels=r"^Sensor")


def test_missing_channel_and_muscle(real):
    with pytest.raises(SynergistError, match="no channel 'Nope'"):
        recordings.select(real, channels=["Biceps.EMG4", "Nope"])
    with pytest.raises(SynergistError, match="no channel for muscle WrstF"):
        recordings.select(real, muscles=["Bic", "WrstF"])
    with pytest.raises(SynergistError, match="no channel label matches"):
        recordings.select(real, channels=r"^Foo\d")


def _read_all(path):
    rec = recordings.load_c3d(path)
    return rec


@pytest.mark.parametrize("group, files", [
    ("sample01", ["Eb015pi", "Eb015pr", "Eb015si", "Eb015sr", "Eb015vi", "Eb015vr"]),
    ("sample08", ["TESTAPI", "TESTBPI", "TESTCPI", "TESTDPI"]),
])
def test_format_variants_agree(group, files):
    ref = recordings.load_c3d(DATA / "c3d-samples" / "sample01" / "Eb015pr.c3d")
    assert ref.analog.shape == (16, 1800) and ref.points.shape == (450, 26, 3)
    for name in files:
        rec = recordings.load_c3d(DATA / "c3d-samples" / group / f"{name}.c3d")
        assert rec.analog_labels == ref.analog_labels and rec.point_labels == ref.point_labels
        assert (rec.analog_rate, rec.point_rate) == (200.0, 50.0)
        assert np.allclose(rec.analog, ref.analog, rtol=1e-5, atol=1e-3), name
        ok = np.isfinite(ref.points)
        assert np.array_equal(np.isfinite(rec.points), ok), name
        # integer files hold points on a 1/12 mm grid (POINT:SCALE 0.0833); points are in m
        assert rec.point_units == "m" and rec.point_units_file == "mm"
        assert np.allclose(rec.points[ok], ref.points[ok], atol=5e-5), name
        assert [lab for lab, _ in rec.events[:3]] == ["RIC", "RHS", "RTO"]


def test_event_window():
    rec = recordings.load_c3d(DATA / "c3d-samples" / "sample01" / "Eb015pi.c3d")
    tr = recordings.make_trial(rec, "walk", channels=["FZ1", "FX1"], events=("RIC", "RHS"))
    assert tr.window_s == pytest.approx((2.72, 5.40))
    assert tr.data.shape == (2, int(round((5.40 - 2.72) * 200)))
    i = int(round(2.72 * 200))
    assert np.array_equal(tr.data[0], rec.analog[rec.analog_labels.index("FZ1"), i:i + tr.data.shape[1]])
    tr = recordings.make_trial(rec, "walk", channels=["FZ1"], window=(1.0, 2.0))
    assert tr.data.shape == (1, 200) and tr.t0_s == pytest.approx(1.0)
    with pytest.raises(SynergistError, match="no event 'XYZ'"):
        recordings.make_trial(rec, "walk", channels=["FZ1"], events=("RIC", "XYZ"))
    with pytest.raises(SynergistError, match="outside the recording"):
        recordings.make_trial(rec, "walk", channels=["FZ1"], window=(8.0, 12.0))


def test_bad_c3d_files(tmp_path):
    empty = tmp_path / "empty.c3d"
    empty.write_bytes(b"")
    with pytest.raises(SynergistError, match=r"empty\.c3d: not a C3D file"):
        recordings.load_c3d(empty)
    raw = REAL.read_bytes()
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(SynergistError, match=r"cut\.c3d: truncated C3D file"):
        recordings.load_c3d(cut)
    junk = tmp_path / "junk.c3d"
    junk.write_bytes(bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8)))
    with pytest.raises(SynergistError, match=r"junk\.c3d"):
        recordings.load_c3d(junk)
    with pytest.raises(SynergistError, match="no such|cannot read"):
        recordings.load_c3d(tmp_path / "missing.c3d")


def _csv(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_csv_loading(tmp_path):
    t = np.arange(50) / 100.0
    rows = "\n".join(f"{x:.2f},{np.sin(x):.6f},{np.cos(x):.6f}" for x in t)
    rec = recordings.load_csv(_csv(tmp_path, "time,Biceps,Triceps\n" + rows + "\n"))
    assert rec.analog_rate == pytest.approx(100.0) and rec.analog.shape == (2, 50)
    _, names, data, _ = recordings.select(rec, muscles=["TrpLg", "Bic"])
    assert names == ["TrpLg", "Bic"] and np.allclose(data[0], np.cos(t), atol=1e-6)


@pytest.mark.parametrize("text, msg", [
    ("time,a\n0,1\n0.01,nan\n0.02,1\n", "line 3, column 'a': non-finite"),
    ("time,a\n0,1\n0.01,inf\n", "non-finite"),
    ("time,a\n0,1\n0.02,1\n0.01,1\n", "time is not increasing at line 4"),
    ("time,a,b\n0,1,2\n0.01,1\n", "line 3 has 2 fields"),
    ("t,a\n0,1\n", "no 'time' column"),
    ("time,a\n0,x\n0.01,1\n", "'x' is not a number"),
    ("", "empty CSV"),
    ("time,a\n0,1\n10,1\n20,1\n", r"sample rate 0\.1 Hz \(time step 10 s\) is outside 1 Hz\.\.100000 Hz"),
    ("time,a\n0,1\n1e-6,1\n2e-6,1\n", "sample rate 1e\\+06 Hz"),
    ("time,a\n0,1\n0.01," + "1" * 100 + "\n", "line 3, column 'a': a field of 100 characters is not a number"),
    ("time,a\n0,1\n0.01,\x001\n", "line 3 holds NUL bytes"),
])
def test_bad_csv(tmp_path, text, msg):
    with pytest.raises(SynergistError, match=msg) as err:
        recordings.load_csv(_csv(tmp_path, text))
    assert "\n" not in str(err.value)


def test_csv_encoding_and_size(tmp_path, monkeypatch):
    from synergist.analysis import csv_reader

    bom = tmp_path / "bom.csv"
    bom.write_bytes("\ufefftime,Biceps\n0,1\n0.01,2\n".encode("utf-8"))
    rec = recordings.load_csv(bom)
    assert rec.analog_labels == ["Biceps"] and rec.analog_rate == pytest.approx(100.0)
    latin = tmp_path / "latin.csv"
    latin.write_bytes(b"time,Biceps\n0,1\n0.01,2\n# \xe9\n")
    with pytest.raises(SynergistError, match=r"latin\.csv: line 4 is not UTF-8"):
        recordings.load_csv(latin)
    monkeypatch.setattr(csv_reader, "MAX_BYTES", 1024)
    big = tmp_path / "big.csv"
    big.write_text("time,a\n" + "".join(f"{k / 100:.2f},1\n" for k in range(200)))
    with pytest.raises(SynergistError, match=r"big\.csv: 0 MiB is more than the 0 MiB"):
        recordings.load_csv(big)


@pytest.mark.parametrize("label, muscle", [
    ("Delt_ant", "DeltA"), ("DeltA", "DeltA"), ("deltoid anterior", "DeltA"),
    ("Delt_ant.EMG1", "DeltA"), ("Biceps", "Bic"), ("Triceps", "TrpLg"), ("R Biceps.EMG4", "Bic"),
    ("Delt_post.EMG3", "DeltP"), ("Trap_sup.EMG6", "TrapU"), ("wrist flexors", "WrstF"),
    ("WrstE", "WrstE"), ("Gd_dors.IM EMG13", "Lasti"), ("Voltage.1", None), ("Supra.EMG9", None),
])
def test_label_heuristics(label, muscle):
    assert channels.muscle_for(label) == muscle


def test_unknown_labels_keep_their_stem():
    assert channels.name_for("Supra.EMG9") == "Supra"
    assert channels.name_for("Pec.IM EMG12") == "Pec"
