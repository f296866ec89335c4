"""A synthetic multi-subject throwing study with planted structure (bpy-free).

Each subject has its own stature and mass (thesis cohort: 1.769 +/- 0.066 m, 72.4 +/- 9.9 kg),
muscle gains (morphology / electrode placement), noise level, timing and synergies: the
planted W of :mod:`demo_data` (agonist w1, antagonist w2) perturbed per subject. Coefficients
are :func:`demo_data.planted_C` (c1 bell-shaped, c2 the c2 -> c1 -> c2 triad, energy rising
with distance), shifted per subject. The hand marker follows a bell-shaped speed profile that
peaks near the c1 peak with a release speed and height rising with distance (about +1.3 m/s
and +0.05 h/h_s per step, thesis 3.6.2.1).

:func:`make_study` builds the :class:`study.Study` in memory (any number of subjects, trials
and muscles, 6..16); :func:`write_files` writes it as C3D files plus a manifest for the
file route.
"""

import numpy as np

from . import data as demo_data
from ..analysis.study import Study, Trial

# Release speed (m/s) and hand height / stature at each distance (cohort means).
RELEASE_SPEED_MPS = {"2m": 8.0, "4m": 9.3, "7m": 10.6}
RELEASE_HEIGHT_RATIO = {"2m": 1.02, "4m": 1.07, "7m": 1.12}
HAND_DELAY_S = 0.03  # hand-speed peak after the c1 peak


def planted_W(n_muscles=6, seed=0):
    """The planted W (n_muscles x 2, unit columns): demo_data's 6 rows, then seeded mixtures."""
    W = demo_data.planted_W()
    if n_muscles > W.shape[0]:
        rng = np.random.default_rng([seed, 99])
        extra = np.zeros((n_muscles - W.shape[0], 2))
        pick = rng.integers(0, 2, extra.shape[0])  # each extra muscle mostly in one synergy
        extra[np.arange(extra.shape[0]), pick] = rng.uniform(0.4, 0.9, extra.shape[0])
        extra[np.arange(extra.shape[0]), 1 - pick] = rng.uniform(0.0, 0.15, extra.shape[0])
        W = np.vstack([W, extra])
    W = W[:n_muscles]
    return W / np.linalg.norm(W, axis=0, keepdims=True)


def muscle_names(n_muscles=6):
    return list(demo_data.MUSCLES[:n_muscles]) + [f"M{i + 1:02d}" for i in range(6, n_muscles)]


def _hand_path(t, t_rel, v_rel, h_rel_m, rng):
    """Hand positions (T x 3, m): bell-shaped speed peaking at t_rel, rising then levelling."""
    speed = v_rel * np.exp(-0.5 * ((t - t_rel) / 0.12) ** 2)
    angle = 0.6 * np.tanh((t - t_rel) / 0.25)  # direction in the x-z plane, rad
    vel = np.stack([speed * np.cos(angle), np.zeros_like(t), speed * np.sin(angle)], axis=1)
    dt = t[1] - t[0]
    pos = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (vel[1:] + vel[:-1]) * dt, axis=0)])
    k = int(np.argmin(np.abs(t - t_rel)))
    pos[:, 2] += h_rel_m - pos[k, 2]
    pos[:, 1] -= 0.25
    return pos + 0.0003 * rng.standard_normal(pos.shape)  # 0.3 mm marker noise


def make_study(n_subjects=10, trials_per_condition=6, n_muscles=6, seed=0, noise=0.03,
               w_spread=0.06, conditions=None):
    """(Study, truth): synthetic subjects in memory; truth holds the planted values.

    ``noise``: envelope noise RMS relative to peak activation (each subject 0.5-1.5 x);
    ``w_spread``: SD of the per-subject perturbation of W. Deterministic from ``seed``.
    """
    conditions = list(conditions or demo_data.CONDITIONS)
    rng = np.random.default_rng([seed, 7])
    W0 = planted_W(n_muscles, seed)
    muscles = muscle_names(n_muscles)
    study = Study(muscles=muscles, conditions=list(conditions), name="demo-study")
    if n_muscles >= 6:
        study.subsets["Set4"] = ["DeltA", "Bic", "TrpLg", "WrstE"]
    rate = demo_data.MOCAP_RATE_HZ
    t = np.arange(int(round(demo_data.DURATION_S * rate))) / rate
    truth = {"seed": seed, "W": W0, "muscles": muscles, "conditions": conditions, "subjects": []}
    for s in range(n_subjects):
        name = f"S{s + 1:02d}"
        height = float(np.clip(1.769 + 0.066 * rng.standard_normal(), 1.6, 1.95))
        mass = float(np.clip(72.4 + 9.9 * rng.standard_normal(), 50, 100))
        W = np.clip(W0 + w_spread * rng.standard_normal(W0.shape) * W0.max(axis=0), 0.0, None)
        W /= np.linalg.norm(W, axis=0, keepdims=True)
        gain = np.exp(0.15 * rng.standard_normal(n_muscles))  # per-muscle recording gain
        sigma = noise * rng.uniform(0.5, 1.5)
        shift_s = 0.05 * rng.standard_normal()
        v_off, h_off = 0.6 * rng.standard_normal(), 0.02 * rng.standard_normal()
        study.add_subject(name, height, mass)
        truth["subjects"].append({"name": name, "W": W, "height_m": height, "noise": sigma})
        for cond in conditions:
            key = cond if cond in demo_data.CONDITION_GAIN else demo_data.CONDITIONS[-1]
            for k in range(trials_per_condition):
                C = demo_data.planted_C(key, rng, t=t - shift_s)
                A = gain[:, None] * (W @ C) + sigma * np.abs(rng.standard_normal((n_muscles, t.size)))
                t_rel = float(t[np.argmax(C[0])]) + HAND_DELAY_S
                v = RELEASE_SPEED_MPS[key] + v_off + 0.3 * rng.standard_normal()
                h = RELEASE_HEIGHT_RATIO[key] + h_off + 0.01 * rng.standard_normal()
                hand = _hand_path(t, t_rel, v, h * height, rng)
                study.add_trial(name, Trial(name=f"{name}_{cond}_{k + 1:02d}", condition=cond, A=A,
                                            rate_hz=rate, hand_m=hand, marker_rate_hz=rate))
    return study, truth


def write_files(out_dir, study, fmt="toml"):
    """Write an in-memory study as C3D files (raw EMG at 1 kHz, markers in mm) and a manifest.

    The raw EMG is :func:`demo_data.raw_emg` of each trial's envelopes. Returns the manifest
    path (``manifest.toml`` or ``manifest.csv``).
    """
    from pathlib import Path

    out = Path(out_dir)
    rng = np.random.default_rng(1)
    rows = []
    for s in study.subjects:
        (out / s.name).mkdir(parents=True, exist_ok=True)
        # One scale per subject (not per trial), so the files keep the rise of energy with distance.
        peak = max(float(np.max(tr.A)) for tr in s.trials)
        for tr in s.trials:
            A = np.asarray(tr.A) / peak
            emg = demo_data.raw_emg(A, rng, mocap_rate_hz=tr.rate_hz)
            hand = np.asarray(tr.hand_m)
            markers = np.stack([hand + off for off in ([0, 0, -0.6], [0, 0, -0.3], [0, 0, -0.08])] + [hand], axis=1)
            rel = f"{s.name}/{tr.name}.c3d"
            demo_data.write_c3d(out / rel, markers, emg, muscles=study.muscles, point_rate_hz=tr.marker_rate_hz)
            rows.append((rel, s, tr))
    if fmt == "csv":
        path = out / "manifest.csv"
        lines = ["# Synergist study manifest", "file,subject,condition,height_m,mass_kg,hand_marker"]
        lines += [f"{rel},{s.name},{tr.condition},{s.height_m:.4f},{s.mass_kg:.2f},RHAND" for rel, s, tr in rows]
    else:
        path = out / "manifest.toml"
        lines = ["# Synergist study manifest", "[study]", f'name = "{study.name}"',
                 "conditions = [" + ", ".join(f'"{c}"' for c in study.conditions) + "]",
                 "muscles = [" + ", ".join(f'"{m}"' for m in study.muscles) + "]", 'hand_marker = "RHAND"', ""]
        for s in study.subjects:
            lines += ["[[subject]]", f'name = "{s.name}"', f"height_m = {s.height_m:.4f}", f"mass_kg = {s.mass_kg:.2f}", ""]
        for rel, s, tr in rows:
            lines += ["[[trial]]", f'file = "{rel}"', f'subject = "{s.name}"', f'condition = "{tr.condition}"', ""]
    path.write_text("\n".join(lines) + "\n")
    return path
