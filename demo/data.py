"""The embedded demo data: a synthetic overhead-throw study shaped like the thesis's (bpy-free).

Deterministic from a seed. Throws to 2, 4 and 7 m (conditions ``2m``, ``4m``, ``7m``),
6 trials each, 6 muscles driven by 2 planted synergies:

- w1, the agonist (DeltA, TrpLg, WrstF high), with a bell-shaped c1 peaking near release;
- w2, the antagonist (Bic, WrstE high, some DeltP), with the c2 -> c1 -> c2 "triad":
  a burst before c1 (co-activation in the cocking phase) and one after it (braking).

Coefficient energy rises with distance. The envelopes A = W C (100 Hz) modulate a
band-limited noise carrier into raw EMG at 1 kHz (plus additive noise), written with the
markers RSHO, RELB, RWRI, RHAND (100 Hz, mm) as real C3D files through the ``c3d`` package.
The joint angles (shoulder, elbow, wrist flexion, rad) come from simulating the planted
synergies through the default muscle model (``sim.demo_targets``), so they are exactly
reachable by the simulation; markers follow from planar forward kinematics (below).
``ground_truth.json`` holds the planted W, every trial's C and angles, and the seed.

Kinematic convention (sagittal plane, x forward, z up; the right arm):
angle 0 for every joint is the arm hanging straight down; positive = flexion, rotating the
distal segment forward/up about the lateral (-y) axis. Upper-arm direction
(sin q_s, 0, -cos q_s); forearm at q_s + q_e; hand at q_s + q_e + q_w.
"""

import json
from pathlib import Path

import numpy as np
from scipy import signal

from ..errors import SynergistError

MUSCLES = ["DeltA", "DeltP", "Bic", "TrpLg", "WrstF", "WrstE"]
CONDITIONS = ["2m", "4m", "7m"]
TRIALS_PER_CONDITION = 6
MOCAP_RATE_HZ = 100.0
EMG_RATE_HZ = 1000.0
DURATION_S = 2.0
MARKERS = ["RSHO", "RELB", "RWRI", "RHAND"]
SUBJECT_HEIGHT_M = 1.769  # thesis cohort mean
SUBJECT_MASS_KG = 72.4
SHOULDER_HEIGHT_FRACTION = 0.818  # acromion height / stature (anthropometric tables)
# Segment lengths as fractions of stature: de Leva (1996), male, 1.741 m reference stature.
SEGMENT_FRACTIONS = {"upper_arm": 0.2817 / 1.741, "forearm": 0.2689 / 1.741, "hand": 0.0862 / 1.741}
# Amplitude of the coefficients per condition: energy rises with throwing distance.
CONDITION_GAIN = {"2m": 0.62, "4m": 0.78, "7m": 0.95}
EMG_NOISE_RATIO = 0.05  # additive white noise RMS / peak EMG carrier RMS
EMG_GAIN_V = 1e-3  # 1 mV at full activation


def planted_W():
    """The planted synergy weights, muscles x 2, columns of unit L2 norm."""
    w1 = np.array([0.90, 0.10, 0.15, 0.80, 0.70, 0.10])  # agonist
    w2 = np.array([0.15, 0.55, 0.85, 0.15, 0.10, 0.75])  # antagonist
    W = np.stack([w1, w2], axis=1)
    return W / np.linalg.norm(W, axis=0, keepdims=True)


def _bump(t, centre_s, width_s):
    return np.exp(-0.5 * ((t - centre_s) / width_s) ** 2)


def planted_C(condition, rng, t=None):
    """Coefficients (2 x T) of one throw at 100 Hz, with seeded trial-to-trial jitter."""
    if t is None:
        t = np.arange(int(round(DURATION_S * MOCAP_RATE_HZ))) / MOCAP_RATE_HZ
    gain = CONDITION_GAIN[condition] * (1.0 + 0.04 * rng.standard_normal())
    shift = 0.02 * rng.standard_normal()  # s
    t_rel = 1.15 + shift  # release, s
    c1 = gain * _bump(t, t_rel, 0.14)
    c2 = 0.75 * gain * (0.85 * _bump(t, t_rel - 0.33, 0.10) + 0.65 * _bump(t, t_rel + 0.30, 0.09))
    c2 += 0.04  # low tonic co-activation
    return np.clip(np.stack([c1, c2]), 0.0, 1.0)


def _carrier(n, rng, rate_hz=EMG_RATE_HZ):
    """Band-limited (20-150 Hz) Gaussian noise with unit RMS: the surface-EMG carrier."""
    sos = signal.butter(4, [20.0, 150.0], btype="bandpass", fs=rate_hz, output="sos")
    x = signal.sosfilt(sos, rng.standard_normal(n + 500))[500:]
    return x / np.sqrt(np.mean(x ** 2))


def raw_emg(A, rng, mocap_rate_hz=MOCAP_RATE_HZ, emg_rate_hz=EMG_RATE_HZ):
    """Raw EMG (muscles x samples at emg_rate_hz, V) amplitude-modulated by envelopes A."""
    n_in = A.shape[1]
    n_out = int(round(n_in * emg_rate_hz / mocap_rate_hz))
    t_in = np.arange(n_in) / mocap_rate_hz
    t_out = np.arange(n_out) / emg_rate_hz
    out = np.empty((A.shape[0], n_out))
    for j in range(A.shape[0]):
        env = np.interp(t_out, t_in, A[j])
        out[j] = EMG_GAIN_V * (env * _carrier(n_out, rng) + EMG_NOISE_RATIO * rng.standard_normal(n_out))
    return out


def segment_lengths(height_m=SUBJECT_HEIGHT_M):
    """Upper arm, forearm, hand lengths (m) from de Leva's fractions of stature."""
    return {k: v * height_m for k, v in SEGMENT_FRACTIONS.items()}


def markers_from_angles(q, height_m=SUBJECT_HEIGHT_M):
    """Marker trajectories (T x 4 x 3, m) for angles q (T x 3, rad), planar FK (module doc)."""
    L = segment_lengths(height_m)
    T = q.shape[0]
    sho = np.tile([0.0, -0.18 * height_m / SUBJECT_HEIGHT_M, SHOULDER_HEIGHT_FRACTION * height_m], (T, 1))
    a1 = q[:, 0]
    a2 = a1 + q[:, 1]
    a3 = a2 + q[:, 2]

    def direction(a):
        return np.stack([np.sin(a), np.zeros_like(a), -np.cos(a)], axis=1)

    elb = sho + L["upper_arm"] * direction(a1)
    wri = elb + L["forearm"] * direction(a2)
    hand = wri + L["hand"] * direction(a3)
    return np.stack([sho, elb, wri, hand], axis=1)


def write_c3d(path, markers_m, emg_v, muscles=MUSCLES, marker_labels=MARKERS,
              point_rate_hz=MOCAP_RATE_HZ, analog_rate_hz=EMG_RATE_HZ):
    """Write markers (T x M x 3, m; stored in mm) and analog EMG (channels x T*k, V) as C3D."""
    import c3d

    T = markers_m.shape[0]
    per = int(round(analog_rate_hz / point_rate_hz))
    if emg_v.shape[1] != T * per:
        raise SynergistError(f"{path}: {emg_v.shape[1]} analog samples for {T} frames x {per}")
    writer = c3d.Writer(point_rate=point_rate_hz, analog_rate=analog_rate_hz, point_scale=-1.0)
    writer.set_point_labels(list(marker_labels))
    writer.set_analog_labels(list(muscles))
    frames = []
    for i in range(T):
        pts = np.zeros((len(marker_labels), 5), dtype=np.float32)
        pts[:, :3] = markers_m[i] * 1000.0
        frames.append((pts, emg_v[:, i * per:(i + 1) * per].astype(np.float32)))
    writer.add_frames(frames)
    with open(path, "wb") as handle:
        writer.write(handle)


def _angles(W, C, rate_hz):
    from . import targets as demo_targets

    return demo_targets.target_angles(W, C, rate_hz=rate_hz)


def make_trials(seed=0):
    """The planted trials in memory: list of dicts name, condition, C (2 x T), A (6 x T)."""
    rng = np.random.default_rng(seed)
    W = planted_W()
    trials = []
    for condition in CONDITIONS:
        for k in range(TRIALS_PER_CONDITION):
            C = planted_C(condition, rng)
            trials.append({"name": f"throw_{condition}_{k + 1:02d}", "condition": condition,
                           "C": C, "A": W @ C})
    return W, trials


def write_dataset(out_dir, seed=0, angles_fn=None):
    """Write the demo C3D files and ground_truth.json into out_dir; return the json's Path.

    ``angles_fn(W, C, rate_hz) -> (T x 3) rad`` defaults to simulating the planted synergies
    through the default muscle model.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    angles_fn = angles_fn or _angles
    W, trials = make_trials(seed)
    rng = np.random.default_rng([seed, 1])  # EMG noise stream, independent of the planted shapes
    truth = {"seed": seed, "muscles": MUSCLES, "markers": MARKERS, "dofs": ["shoulder", "elbow", "wrist"],
             "mocap_rate_hz": MOCAP_RATE_HZ, "emg_rate_hz": EMG_RATE_HZ,
             "subject": {"id": "S01", "height_m": SUBJECT_HEIGHT_M, "mass_kg": SUBJECT_MASS_KG},
             "segment_lengths_m": segment_lengths(), "W": W.tolist(), "trials": []}
    for trial in trials:
        q = np.asarray(angles_fn(W, trial["C"], MOCAP_RATE_HZ), dtype=np.float64)
        markers = markers_from_angles(q)
        emg = raw_emg(trial["A"], rng)
        fname = f"{trial['name']}.c3d"
        write_c3d(out / fname, markers, emg)
        truth["trials"].append({"name": trial["name"], "condition": trial["condition"], "file": fname,
                                "C": trial["C"].tolist(), "angles_rad": q.T.tolist()})
    path = out / "ground_truth.json"
    path.write_text(json.dumps(truth))
    return path


def load_truth(path):
    """ground_truth.json with W, C and angles as numpy arrays (angles_rad: 3 x T)."""
    from ..analysis.json_file import read_json

    path = Path(path)
    truth = read_json(path, "demo ground truth")
    truth["W"] = np.asarray(truth["W"])
    for trial in truth["trials"]:
        trial["C"] = np.asarray(trial["C"])
        trial["angles_rad"] = np.asarray(trial["angles_rad"])
    truth["dir"] = str(path.parent)
    return truth


DEMO_TRIAL = "throw_7m_01"  # the demo's one throw for adapt and optimise


def demo_throw(seed=0):
    """The embedded demo's throw in memory: (W, [{name, C, q}], rate_hz), as in ground_truth.json."""
    from . import targets as demo_targets

    W, trials = make_trials(seed)
    trial = next((t for t in trials if t["name"] == DEMO_TRIAL), trials[-1])
    q = demo_targets.target_angles(W, trial["C"], MOCAP_RATE_HZ)
    return W, [{"name": trial["name"], "C": trial["C"], "q": q}], MOCAP_RATE_HZ
