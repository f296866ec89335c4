"""Joint angles on the shared real recordings (issue 11's acceptance test for the angles).

The reference values are the OpenBiomechanics dataset's own (its "points of interest",
computed with Visual3D), as listed in ../shared/data/real-throws/README.md.
"""

import warnings
from pathlib import Path

import numpy as np
import pytest

from synergist.analysis import angles as A
from synergist.errors import SynergistError

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
THROWS = DATA / "real-throws"
UPPER = DATA / "real" / "markers_analogs.c3d"

# file, throwing side, peak elbow flexion (deg), peak shoulder external rotation (deg), README
PITCHES = [("000870_003252_74_195_002_FF_808.c3d", "R", 123.54, 166.29),
           ("001002_003132_72_216_001_FF_924.c3d", "L", 120.63, 173.34)]
# at foot plant (README): elbow flexion, shoulder abduction
AT_FOOT_PLANT = {"000870": (120.14, 84.66), "001002": (107.25, 84.24)}


def _need(path):
    if not path.is_file():
        pytest.fail(f"shared test data missing: {path}")  # never skipped silently


@pytest.mark.parametrize("name,side,elbow_ref,er_ref", PITCHES)
def test_pitch_side_and_peaks_match_the_dataset(name, side, elbow_ref, er_ref):
    path = THROWS / name
    _need(path)
    ja = A.from_c3d(path)  # side auto
    assert ja.side == side
    assert ja.marker_set == "plug-in-gait" and ja.cutoff_hz == 20.0 and ja.rate_hz == 360.0
    elbow = np.nanmax(ja.deg("elbow_flexion"))
    er = np.nanmax(ja.deg("shoulder_external_rotation"))
    assert abs(elbow - elbow_ref) <= 5.0, (elbow, elbow_ref)
    assert abs(er - er_ref) <= 10.0, (er, er_ref)
    # release (hand-speed peak) comes after the layback, as in every pitch
    t_mer = ja.time_s[np.nanargmax(ja.deg("shoulder_external_rotation"))]
    assert 0.0 < ja.events["release_s"] - t_mer < 0.1
    assert ja.peak_hand_speed_mps[side] > 2 * ja.peak_hand_speed_mps["L" if side == "R" else "R"]
    # foot plant from the force plates (lead plate reaches body weight), 0.1-0.2 s before release
    fp = ja.events["foot_plant_s"]
    assert 0.1 < ja.events["release_s"] - fp < 0.2
    k = int(round((fp - ja.time_s[0]) * ja.rate_hz))
    elbow_fp, abd_fp = AT_FOOT_PLANT[name[:6]]
    assert abs(ja.deg("elbow_flexion")[k] - elbow_fp) <= 5.0
    assert abs(ja.deg("shoulder_abduction")[k] - abd_fp) <= 6.0


def test_pitch_through_the_targets_loader_and_files(tmp_path):
    path = THROWS / PITCHES[1][0]
    _need(path)
    tg = A.load_targets(path)
    assert tg.kind == "c3d" and tg.side == "L" and tg.q().shape == (7, 607)
    ja = A.from_c3d(path)
    A.write_all(ja, tmp_path)
    back = A.load_targets(tmp_path / "angles.csv")
    assert np.allclose(back.q(A.DOFS), tg.q(A.DOFS), atol=np.radians(1e-3), equal_nan=True)
    q, info = A.thesis_targets(back)
    assert info["shoulder"] == "shoulder_elevation"
    assert np.degrees(q[1]).max() == pytest.approx(np.nanmax(ja.deg("elbow_flexion")), abs=1e-3)
    with pytest.raises(SynergistError, match="no complete R arm|these are L arm"):
        A.load_targets(tmp_path / "angles.csv", side="R")


def test_upper_limb_trial_set_recognised_and_functional_centre_used():
    _need(UPPER)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ja = A.from_c3d(UPPER)
    assert ja.marker_set == "upper-limb" and ja.side == "R"
    assert ja.marker_map["thorax"]["IJ"] == "Daphnee:STER"
    assert ja.gh_method == "score", ja.gh_note  # enough shoulder motion, small residual
    # the ulnar styloid marker drops out twice for > 0.1 s: flagged, angles NaN there, rest finite
    assert [g[0] for g in ja.gaps] == ["Daphnee:STYLu", "Daphnee:STYLu"]
    assert any("STYLu missing" in str(w.message) for w in caught)
    el = ja.deg("elbow_flexion")
    assert np.isnan(el).sum() == 26 and 0 <= np.nanmin(el) and np.nanmax(el) <= 150
    assert np.all(np.isfinite(ja.deg("shoulder_elevation")))
    assert "foot_plant_s" not in ja.events and "no force-plate" in ja.event_notes["foot_plant_s"]
    with pytest.raises(SynergistError, match="no complete L arm"):
        A.from_c3d(UPPER, side="L")
    with pytest.warns(A.AngleWarning, match="STYLu missing"):
        off = A.from_c3d(UPPER, gh="offset")
    assert off.gh_method == "offset"
    # the two centres move the elevation by a few degrees only
    assert np.nanmedian(np.abs(off.deg("shoulder_elevation") - ja.deg("shoulder_elevation"))) < 10


def test_a_corrupted_shoulder_label_is_no_silent_switch_of_the_throwing_arm():
    """One corrupted label (LSHO) on the left-handed pitch: --side auto cannot pick the left arm
    any more; it says so, naming the file, the missing role and what to do, instead of switching."""
    from synergist.analysis import recordings

    path = THROWS / PITCHES[1][0]
    _need(path)
    rec = recordings.load_c3d(path)
    labels = [("LSHX" if lab == "LSHO" else lab) for lab in rec.point_labels]
    assert labels != list(rec.point_labels)
    with pytest.warns(A.AngleWarning, match=r"924\.c3d: the L arm's markers are incomplete \(SHO missing.*"
                                             r"--side auto took the R arm.*give --side L"):
        ja = A.compute(rec.points, labels, rec.point_rate, units=rec.point_units, source=str(path))
    assert ja.side == "R"
    with warnings.catch_warnings():  # the intact file: the left arm, and no such warning
        warnings.simplefilter("error", A.AngleWarning)
        try:
            ok = A.compute(rec.points, list(rec.point_labels), rec.point_rate, units=rec.point_units,
                           source=str(path))
        except A.AngleWarning as w:
            assert "incomplete" not in str(w), w
        else:
            assert ok.side == "L"


@pytest.mark.parametrize("name,side,elbow_ref,er_ref", PITCHES)
def test_angles_json_points_of_interest_match_the_dataset(tmp_path, name, side, elbow_ref, er_ref):
    """angles.json's ``poi``: the throwing-phase elbow peak within 3 deg of the dataset's value
    (the whole-clip maximum catches the wind-up), layback within 5 deg, the velocities of a pitch."""
    import json

    from synergist.cli import main

    path = THROWS / name
    _need(path)
    assert main(["angles", str(path), "--out", str(tmp_path)]) == 0
    poi = json.loads((tmp_path / "angles.json").read_text())["poi"]
    lo, hi = poi["windows"]["throwing_phase_s"]
    assert hi == pytest.approx(poi["release_s"]) and hi - lo == pytest.approx(0.3)
    assert abs(poi["peak_elbow_flexion_deg"] - elbow_ref) <= 3.0, poi["peak_elbow_flexion_deg"]
    assert abs(poi["peak_shoulder_external_rotation_deg"] - er_ref) <= 5.0, poi["peak_shoulder_external_rotation_deg"]
    assert lo <= poi["mer_s"] <= hi and poi["foot_plant_s"] < poi["mer_s"]
    # adult pitchers: elbow extension 2,000-3,500 deg/s, internal rotation 4,000-8,000 deg/s
    assert 2000 < poi["peak_elbow_extension_velocity_deg_s"] < 3600
    assert 4000 < poi["peak_shoulder_internal_rotation_velocity_deg_s"] < 8000
    assert 500 < poi["peak_torso_rotation_velocity_deg_s"] < 1600
    for block in ("at_foot_plant", "at_release", "at_mer"):
        assert set(poi[block]) == {f"{d}_deg" for d in ("elbow_flexion", "forearm_pronation", "shoulder_abduction",
                                                        "shoulder_horizontal_abduction", "shoulder_external_rotation")}
