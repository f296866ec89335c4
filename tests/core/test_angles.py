"""Joint angles (analysis/angles): ISB frames and sequences on synthetic markers with known
angles, mirroring, side detection, gaps, filtering, marker maps, files and the targets loader."""

import json
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from synergist.analysis import angles as A
from synergist.analysis.angles import markers as mk
from synergist.errors import SynergistError

RATE = 100.0
T = 200
PIG = ["C7", "CLAV", "STRN", "T10"] + [s + m for s in "RL" for m in
                                      ("SHO", "UPA", "ELB", "MELB", "WRA", "WRB", "FIN")]


def _truth(T=T, seed=0):
    """Smooth, well-conditioned angle trajectories (rad) for every ISB DoF."""
    t = np.linspace(0, 1, T)
    return {
        "shoulder_plane": np.radians(20 + 50 * np.sin(2 * np.pi * t)),
        "shoulder_elevation": np.radians(60 + 30 * t),
        "shoulder_rotation": np.radians(-40 + 80 * t ** 2),
        "elbow_flexion": np.radians(30 + 90 * np.sin(np.pi * t)),
        "forearm_pronation": np.radians(40 + 50 * t),
        "wrist_flexion": np.radians(-30 + 50 * t),
        "wrist_deviation": np.radians(10 * np.sin(3 * t)),
    }


def _arm(truth, body_rot, origin, speed_scale=1.0):
    """Right-arm marker positions (lab, m) of the ISB chain for the given angles."""
    n = len(truth["shoulder_plane"])
    R_t = body_rot  # T x 3 x 3, thorax axes in lab
    IJ = origin
    loc = lambda R, v: np.einsum("tij,j->ti", R, np.asarray(v, float))  # noqa: E731
    m = {"CLAV": IJ, "C7": IJ + loc(R_t, [-0.14, 0, 0]), "STRN": IJ + loc(R_t, [0.02, -0.2, 0]),
         "T10": IJ + loc(R_t, [-0.16, -0.2, 0])}
    mid_up = 0.5 * (m["CLAV"] + m["C7"])
    width = 0.36
    GH = mid_up + loc(R_t, [0.0, -0.03, width / 2])
    m["RSHO"] = GH + 0.17 * width * R_t[:, :, 1]
    m["LSHO"] = mid_up + loc(R_t, [0.0, -0.03, -width / 2]) + 0.17 * width * R_t[:, :, 1]
    sh = Rotation.from_euler("YXY", np.stack([truth["shoulder_plane"], -truth["shoulder_elevation"],
                                              truth["shoulder_rotation"]], axis=1)).as_matrix()
    R_h = np.einsum("tij,tjk->tik", R_t, sh)
    E = GH + loc(R_h, [0, -0.30, 0])
    m["RELB"], m["RMELB"] = E + loc(R_h, [0, 0, 0.035]), E + loc(R_h, [0, 0, -0.035])
    m["RUPA"] = GH + loc(R_h, [0.01, -0.15, 0.05])
    el = Rotation.from_euler("ZXY", np.stack([truth["elbow_flexion"], np.zeros(n),
                                              truth["forearm_pronation"]], axis=1)).as_matrix()
    R_f = np.einsum("tij,tjk->tik", R_h, el)
    W = E + loc(R_f, [0, -0.26, 0])
    m["RWRA"], m["RWRB"] = W + loc(R_f, [0, 0, 0.027]), W + loc(R_f, [0, 0, -0.027])
    wr = Rotation.from_euler("ZXY", np.stack([truth["wrist_flexion"], truth["wrist_deviation"],
                                              np.zeros(n)], axis=1)).as_matrix()
    R_hand = np.einsum("tij,tjk->tik", R_f, wr)
    m["RFIN"] = W + loc(R_hand, [0, -0.08 * speed_scale, 0])
    return m


def _body(n=T, seed=0):
    """A thorax that turns and leans in the lab (z up) over the trial."""
    t = np.linspace(0, 1, n)
    base = Rotation.from_matrix([[0, 1, 0], [0, 0, 1], [1, 0, 0]])  # thorax Y -> lab z (up)
    turn = Rotation.from_euler("zyx", np.stack([0.8 * t, 0.3 * np.sin(2 * t), 0.2 * t], axis=1))
    R = (turn * base).as_matrix()
    origin = np.stack([0.5 * t, 0.1 * t, 1.4 + 0.02 * t], axis=1)
    return R, origin


def _reflect(p, R, o):
    """Mirror lab positions through the thorax's mid-sagittal plane (origin o, normal Z)."""
    z = np.einsum("ti,ti->t", p - o, R[:, :, 2])
    return p - 2 * z[:, None] * R[:, :, 2]


REST = {"shoulder_plane": 0.3, "shoulder_elevation": 0.3, "shoulder_rotation": 0.0, "elbow_flexion": 0.5,
        "forearm_pronation": 1.0, "wrist_flexion": 0.0, "wrist_deviation": 0.0}


def _trial(truth=None, side="R", units_scale=1.0):
    """PIG-labelled markers (T x M x 3) of a subject whose ``side`` arm follows ``truth`` and
    whose other arm rests; a left arm is the mirror image of a right arm."""
    R, o = _body()
    moving = _arm(truth or _truth(), R, o)
    resting = _arm({k: np.full(T, v) for k, v in REST.items()}, R, o)
    right, left = (moving, resting) if side == "R" else (resting, moving)
    pts = {k: v for k, v in right.items() if k[0] == "R"}
    pts.update({"L" + k[1:]: _reflect(v, R, o) for k, v in left.items() if k[0] == "R"})
    pts.update({k: v for k, v in right.items() if k in ("C7", "CLAV", "STRN", "T10")})
    return np.stack([pts[lab] for lab in PIG], axis=1) * units_scale


def _close(a, b, tol_deg):
    d = np.degrees(np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))))
    return float(np.nanmax(d)) <= tol_deg


@pytest.mark.parametrize("side", ["R", "L"])
def test_isb_angles_recovered_for_either_side(side):
    truth = _truth()
    pts = _trial(truth, side=side)
    ja = A.compute(pts, PIG, RATE, units="m", side=side, cutoff_hz=None, gh="offset")
    assert ja.side == side and ja.marker_set == "plug-in-gait"
    for dof, want in truth.items():
        assert _close(ja.angles[dof], want, 0.01), dof
    # throwing conventions: same decomposition, signs as the pitching literature
    assert np.allclose(ja.angles["shoulder_abduction"], truth["shoulder_elevation"], atol=1e-6)
    assert _close(ja.angles["shoulder_horizontal_abduction"], -truth["shoulder_plane"], 0.01)
    assert _close(ja.angles["shoulder_external_rotation"], -truth["shoulder_rotation"], 0.01)
    # the thorax is given back in the real lab (unmirrored), right-handed, Z to the subject's right
    R, o = _body()
    assert np.allclose(ja.thorax_axes, R, atol=1e-9) and np.allclose(ja.thorax_origin_m, o, atol=1e-12)


def test_side_auto_picks_the_faster_hand_and_release_is_its_speed_peak():
    pts = _trial(side="L")
    ja = A.compute(pts, PIG, RATE, cutoff_hz=None)
    assert ja.side == "L" and ja.peak_hand_speed_mps["L"] > ja.peak_hand_speed_mps["R"]
    fin = pts[:, PIG.index("LFIN")]
    speed = np.linalg.norm(np.gradient(fin, 1 / RATE, axis=0), axis=1)
    assert ja.events["release_s"] == pytest.approx(np.argmax(speed) / RATE)


def test_units_and_time_origin():
    pts = _trial()
    a = A.compute(pts, PIG, RATE, units="m", side="R", cutoff_hz=None)
    b = A.compute(pts * 1000.0, PIG, RATE, units="mm\x00\x00", side="R", cutoff_hz=None, t0_s=0.5)
    assert np.allclose(a.q(), b.q(), atol=1e-9)
    assert b.time_s[0] == 0.5 and b.time_s[1] == pytest.approx(0.51)
    with pytest.raises(SynergistError, match="unknown marker unit 'in'"):
        A.compute(pts, PIG, RATE, units="in")


def test_lowpass_keeps_a_slow_motion_and_caps_the_cutoff():
    pts = _trial()
    raw = A.compute(pts, PIG, RATE, side="R", cutoff_hz=None)
    noisy = pts + np.random.default_rng(0).normal(0, 0.002, pts.shape)
    filt = A.compute(noisy, PIG, RATE, side="R", cutoff_hz=5.0)
    unfilt = A.compute(noisy, PIG, RATE, side="R", cutoff_hz=None)
    err = lambda x: np.nanmean(np.abs(x.angles["elbow_flexion"] - raw.angles["elbow_flexion"])[20:-20])  # noqa: E731
    assert err(filt) < 0.5 * err(unfilt)
    with pytest.warns(mk.AngleWarning, match="lowered to 40 Hz"):
        ja = A.compute(pts, PIG, RATE, side="R", cutoff_hz=60.0)
    assert ja.cutoff_hz == 40.0


def test_short_gaps_filled_long_gaps_flagged():
    truth = _truth()
    pts = _trial(truth)
    i = PIG.index("RWRA")
    short = pts.copy()
    short[50:55, i] = np.nan  # 0.05 s
    ja = A.compute(short, PIG, RATE, side="R", cutoff_hz=None)
    assert np.all(np.isfinite(ja.angles["elbow_flexion"])) and not ja.gaps
    assert _close(ja.angles["elbow_flexion"][50:55], truth["elbow_flexion"][50:55], 0.5)
    long = pts.copy()
    long[100:150, i] = np.nan  # 0.5 s
    with pytest.warns(mk.AngleWarning, match=r"RWRA missing 1\.000-1\.500 s"):
        ja = A.compute(long, PIG, RATE, side="R", cutoff_hz=None)
    assert np.all(np.isnan(ja.angles["elbow_flexion"][100:150]))
    assert np.all(np.isfinite(ja.angles["elbow_flexion"][:100]))
    assert np.all(np.isfinite(ja.angles["shoulder_elevation"]))  # the humerus does not use RWRA
    assert ja.gaps == [("RWRA", 1.0, 1.5)]


def test_user_marker_map_json_and_toml(tmp_path):
    pts = _trial()
    labels = [f"Skeleton_001_{lab.lower()}x" for lab in PIG]
    with pytest.raises(SynergistError, match="no known marker set"):
        A.compute(pts, labels, RATE)
    arm = {"SHO": "rshox", "EL": "relbx", "EM": "rmelbx", "RS": "rwrax", "US": "rwrbx", "HAND": "rfinx"}
    doc = {"thorax": {"C7": "c7x", "IJ": "clavx", "PX": "strnx", "T8": "t10x"}, "R": arm}
    (tmp_path / "m.json").write_text(json.dumps(doc))
    (tmp_path / "m.toml").write_text('[thorax]\nC7 = "c7x"\nIJ = "clavx"\nPX = "strnx"\nT8 = "t10x"\n[R]\n'
                                     + "".join(f'{k} = "{v}"\n' for k, v in arm.items()))
    ref = A.compute(pts, PIG, RATE, side="R", cutoff_hz=None)
    for f in ("m.json", "m.toml"):
        ja = A.compute(pts, labels, RATE, markers=str(tmp_path / f), cutoff_hz=None)
        assert ja.side == "R" and ja.marker_map["thorax"]["C7"] == "Skeleton_001_c7x"
        assert np.allclose(ja.q(), ref.q(), atol=1e-9)
    bad = dict(doc, R=dict(arm, HAND="nosuch"))
    with pytest.raises(SynergistError, match="R.HAND = 'nosuch': no such marker"):
        A.compute(pts, labels, RATE, markers=bad)
    with pytest.raises(SynergistError, match="unknown R role 'WRIST'"):
        A.compute(pts, labels, RATE, markers=dict(doc, R=dict(arm, WRIST="rfinx")))
    with pytest.raises(SynergistError, match="no complete L arm"):
        A.compute(pts, labels, RATE, markers=doc, side="L")
    (tmp_path / "m.yaml").write_text("x")
    with pytest.raises(SynergistError, match="must be .json or .toml"):
        A.compute(pts, labels, RATE, markers=str(tmp_path / "m.yaml"))


def test_files_and_targets_round_trip(tmp_path):
    ja = A.compute(_trial(), PIG, RATE, side="R", cutoff_hz=None)
    paths = A.write_all(ja, tmp_path / "out")
    meta = json.loads((tmp_path / "out" / "angles.json").read_text())
    assert meta["side"] == "R" and meta["rate_hz"] == RATE
    assert set(meta["max_deg"]) == {f"{d}_deg" for d in A.DOFS}
    assert meta["max_deg"]["elbow_flexion_deg"] == pytest.approx(np.degrees(ja.angles["elbow_flexion"]).max(), abs=1e-9)
    assert "Y-X-Y" in meta["conventions"]["shoulder_plane_deg"] and "release_s" in meta["events"]
    mot = (tmp_path / "out" / "angles.mot").read_text().splitlines()
    assert mot[:6] == ["angles", "version=1", f"nRows={T}", f"nColumns={len(A.DOFS) + 1}",
                       "inDegrees=yes", "endheader"]
    assert mot[6].split("\t") == ["time"] + list(A.DOFS) and len(mot) == 7 + T
    assert open(paths["png"], "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    tg = A.load_targets(paths["csv"])
    assert tg.kind == "csv" and tg.side == "R" and tg.rate_hz == pytest.approx(RATE)
    assert np.allclose(tg.q(A.DOFS), ja.q(A.DOFS), atol=np.radians(1e-4))
    with pytest.raises(SynergistError, match="these are R arm angles"):
        A.load_targets(paths["csv"], side="L")


def test_targets_file_errors(tmp_path):
    f = tmp_path / "a.csv"
    f.write_text("time_s,elbow_flexion_deg\n0,10\n0.01,400\n")
    with pytest.raises(SynergistError, match=r"line 3, column 'elbow_flexion_deg': 400 deg is outside"):
        A.load_targets(f)
    f.write_text("time_s,elbow_deg\n0,10\n0.01,20\n")
    with pytest.raises(SynergistError, match="'elbow_deg' is not <dof>_deg"):
        A.load_targets(f)
    f.write_text("time_s,elbow_flexion_deg\n0,10\n0,20\n")
    with pytest.raises(SynergistError, match="line 3: time_s does not increase"):
        A.load_targets(f)
    f.write_text("time_s,elbow_flexion_deg\n0,10\n0.01,abc\n")
    with pytest.raises(SynergistError, match="'abc' is not a number"):
        A.load_targets(f)
    with pytest.raises(SynergistError, match="no such targets file"):
        A.load_targets(tmp_path / "none.csv")
    (tmp_path / "a.trc").write_text("x")
    with pytest.raises(SynergistError, match="must be an angles .csv or a .c3d"):
        A.load_targets(tmp_path / "a.trc")


def test_thesis_targets_shoulder_choices():
    truth = _truth()
    truth["shoulder_plane"] = np.full(T, np.pi / 2)  # arm moving in the sagittal plane
    ja = A.compute(_trial(truth), PIG, RATE, side="R", cutoff_hz=None)
    q, info = A.thesis_targets(ja)
    assert q.shape == (3, T) and info["shoulder"] == "shoulder_elevation"
    assert np.allclose(q[0], truth["shoulder_elevation"], atol=1e-6)
    assert np.allclose(q[1], ja.angles["elbow_flexion"]) and np.allclose(q[2], ja.angles["wrist_flexion"])
    qf, info = A.thesis_targets(ja, shoulder="flexion")
    assert np.allclose(qf[0], truth["shoulder_elevation"], atol=1e-4) and info["frames_ill_defined"] == 0
    # an arm abducted in the frontal plane: sagittal flexion is ill-defined and says so
    side_arm = dict(ja.angles, shoulder_plane=np.zeros(T), shoulder_elevation=np.full(T, np.pi / 2))
    with pytest.warns(mk.AngleWarning, match="ill-defined at 200 of 200"):
        A.thesis_targets(A.Targets(np.arange(T) / RATE, side_arm, "x", "csv"), shoulder="flexion")
    with pytest.raises(SynergistError, match="must be 'elevation' or 'flexion'"):
        A.thesis_targets(ja, shoulder="abduction")


def test_sagittal_flexion_formula():
    fl, proj = A.sagittal_flexion(np.radians([90, 90, 0, -90]), np.radians([30, 120, 45, 30]))
    assert np.allclose(np.degrees(fl), [30, 120, 0, -30]) and proj[2] == pytest.approx(np.cos(np.pi / 4))


def test_score_finds_the_rotation_centre():
    # the humerus turns about GH in several planes: SCoRE recovers GH, so the angles match
    truth = _truth()
    pts = _trial(truth)
    ja = A.compute(pts, PIG, RATE, side="R", cutoff_hz=None, gh="score")
    assert ja.gh_method == "score" and "residual 0.0 mm" in ja.gh_note
    for dof in ("shoulder_plane", "shoulder_elevation", "shoulder_rotation"):
        assert _close(ja.angles[dof], truth[dof], 0.01), dof
    # a wrong shoulder marker (3 cm too high) biases the offset method, not SCoRE under auto
    bad = pts.copy()
    bad[:, PIG.index("RSHO"), :] += np.array([0, 0, 0.03])
    auto = A.compute(bad, PIG, RATE, side="R", cutoff_hz=None, gh="auto")
    off = A.compute(bad, PIG, RATE, side="R", cutoff_hz=None, gh="offset")
    assert auto.gh_method == "score" and off.gh_method == "offset"
    assert _close(auto.angles["shoulder_elevation"], truth["shoulder_elevation"], 0.01)
    assert not _close(off.angles["shoulder_elevation"], truth["shoulder_elevation"], 1.0)
    with pytest.raises(SynergistError, match="glenohumeral method 'x'"):
        A.compute(pts, PIG, RATE, gh="x")


def test_side_auto_ignores_an_unusable_hand_marker():
    pts = _trial(side="R")
    pts[:, PIG.index("LFIN")] = np.nan  # the left hand marker never seen
    ja = A.compute(pts, PIG, RATE, cutoff_hz=None)
    assert ja.side == "R" and "L" not in ja.peak_hand_speed_mps
    with pytest.raises(SynergistError, match="marker LFIN: fewer than 4 frames"):
        A.compute(pts, PIG, RATE, side="L", cutoff_hz=None)
