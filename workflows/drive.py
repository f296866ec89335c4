"""What drives the arm's six muscles on a real trial: synergies or EMG envelopes (bpy-free).

- :func:`from_synergies`: a ``synergies.json`` (``synergist extract``): W (muscles x N) and one
  trial's C (N x T at the envelope rate, starting at the trial's ``t0_s``).
- :func:`from_emg`: a C3D or CSV recording whose EMG envelopes (the extract chain with the
  shared defaults) drive the muscles directly: W is the 6 x 6 identity and C the six mapped
  envelopes ("one synergy per muscle").

The arm's muscles m1..m6 take the EMG muscles of ``description.MUSCLE_EMG`` (DeltA, DeltP, Bic,
TrpLg, WrstF, WrstE) unless ``muscle_map`` says otherwise ({"m5": "Bic"}, or "none": no drive,
the muscle stays passive). A model muscle with no EMG and no map entry is a one-line error.

Scaling: the six model rows of W are scaled to unit column norm and C multiplied by the same
factors, so a = W C is unchanged and C keeps its given values otherwise (never clipped);
:attr:`Drive.scaling` says so with the factors.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..analysis.json_file import read_json
from ..errors import SynergistError
from ..sim.thesis.description import MUSCLE_EMG, MUSCLES

NONE = ("none", "passive", "-")


@dataclass
class Drive:
    """W (6 x N, m1..m6 rows, unit column norm) and C (N x T) sampled at ``rate_hz`` (Hz) from
    ``t0_s`` (s); ``muscles`` {m1: EMG muscle or None}; ``scaling`` what was done to W and C."""

    W: np.ndarray
    C: np.ndarray
    rate_hz: float
    t0_s: float
    kind: str                 # "synergies" or "emg"
    source: str
    trial: str
    muscles: dict
    scaling: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    @property
    def times_s(self):
        """(T,) sample times in s."""
        return self.t0_s + np.arange(self.C.shape[1]) / self.rate_hz

    def window(self, start_s=None, stop_s=None):
        """A copy holding the samples with start_s <= t <= stop_s (s); one-line error when
        the window is empty or outside the drive's span."""
        t = self.times_s
        lo = t[0] if start_s is None else float(start_s)
        hi = t[-1] if stop_s is None else float(stop_s)
        half = 0.5 / self.rate_hz
        if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo or lo < t[0] - half or hi > t[-1] + half:
            raise SynergistError(f"{self.source}: window {lo:g}-{hi:g} s is outside the drive's "
                                 f"{t[0]:g}-{t[-1]:g} s (or empty)")
        keep = (t >= lo - 1e-9) & (t <= hi + 1e-9)
        if keep.sum() < 2:
            raise SynergistError(f"{self.source}: window {lo:g}-{hi:g} s holds fewer than 2 samples")
        first = int(np.flatnonzero(keep)[0])
        return Drive(self.W, self.C[:, keep], self.rate_hz, float(t[first]), self.kind, self.source,
                     self.trial, self.muscles, self.scaling, list(self.notes))

    def report(self):
        """JSON-ready description of the drive (for the verbs' reports)."""
        return {"kind": self.kind, "source": self.source, "trial": self.trial, "rate_hz": self.rate_hz,
                "t0_s": self.t0_s, "n_samples": int(self.C.shape[1]), "n_synergies": int(self.W.shape[1]),
                "muscles": self.muscles, "scaling": self.scaling, "notes": self.notes}


def parse_muscle_map(text):
    """``"m5=Bic,m6=none"`` -> {"m5": "Bic", "m6": None}; one-line error on a bad entry."""
    out = {}
    if not text:
        return out
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        key, sep, value = part.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or key not in MUSCLES or not value:
            raise SynergistError(f"--muscle-map {part!r}: expected m1..m6=EMG muscle (or none), "
                                 f"e.g. m5=Bic,m6=none")
        out[key] = None if value.lower() in NONE else value
    return out


def model_rows(W, names, muscle_map=None, source="synergies"):
    """(W6 (6 x N) in m1..m6 order, {m: EMG name or None}): rows of ``W`` named by ``names``
    (EMG muscle names or m1..m6); a muscle mapped to None gets a zero row (no drive)."""
    W = np.asarray(W, dtype=float)
    muscle_map = dict(muscle_map or {})
    rows, used, missing = [], {}, []
    for m in MUSCLES:
        emg = muscle_map.get(m, MUSCLE_EMG[m])
        if emg is None:
            rows.append(np.zeros(W.shape[1]))
            used[m] = None
        elif emg in names:
            rows.append(W[names.index(emg)])
            used[m] = emg
        elif m in names:
            rows.append(W[names.index(m)])
            used[m] = m
        else:
            missing.append(f"{m} ({emg})")
    if missing:
        raise SynergistError(f"{source}: no EMG for the arm's muscle(s) {', '.join(missing)}; it has "
                             f"{', '.join(names)}: map them with --muscle-map, e.g. m5=Bic,m6=none")
    return np.array(rows), used


def unit_columns(W6, C):
    """(W / k, C * k, k): columns of W scaled to unit L2 norm, C scaled back (W C unchanged);
    an all-zero column keeps k = 1."""
    k = np.linalg.norm(W6, axis=0)
    k = np.where(k > 0, k, 1.0)
    return W6 / k, C * k[:, None], k


def _finish(W6, C, used, rate, t0, kind, source, trial, extra_note=None):
    W6n, Cn, k = unit_columns(W6, np.asarray(C, dtype=float))
    if not np.all(np.isfinite(Cn)) or Cn.shape[1] < 2:
        raise SynergistError(f"{source}: coefficients of trial {trial} are not finite or shorter than 2 samples")
    scaling = {"W": "the six model-muscle rows of W scaled to unit column norm",
               "C": "each c_i multiplied by its column's norm (a = W C unchanged); never clipped",
               "factors": [float(x) for x in k], "C_max": [float(x) for x in Cn.max(axis=1)]}
    notes = [f"{m} has no EMG: no drive (passive)" for m, e in used.items() if e is None]
    if extra_note:
        notes.append(extra_note)
    return Drive(W6n, Cn, float(rate), float(t0), kind, str(source), trial, used, scaling, notes)


def from_synergies(path, trial=None, muscle_map=None):
    """The drive of one trial of a synergies JSON (``trial`` name, default: the only or first)."""
    syn = read_json(path, "synergies JSON")
    try:
        names = list(syn["muscles"])
        W = np.asarray(syn["W"], dtype=float)
        trials = syn["trials"]
        by_name = {t["name"]: t for t in trials}
    except (KeyError, TypeError, ValueError) as exc:
        raise SynergistError(f"{path}: not a synergies JSON with muscles, W and trials ({exc})") from None
    if W.ndim != 2 or W.shape[0] != len(names):
        raise SynergistError(f"{path}: W of shape {W.shape} does not match {len(names)} muscles")
    if trial is None:
        t = trials[0] if trials else None
    elif trial in by_name:
        t = by_name[trial]
    else:
        raise SynergistError(f"{path}: no trial named {trial!r} (it has {', '.join(by_name)})")
    if t is None:
        raise SynergistError(f"{path}: no trials")
    rate = t.get("rate")
    if rate is None:
        raise SynergistError(f"{path}: trial {t['name']} has no sample rate (time-normalised C cannot "
                             f"be matched to targets in seconds)")
    from ..analysis import bounded_input as B

    rate = B.number(rate, f"{path}: trial {t['name']} rate", kind="rate_hz")  # 1-100000 Hz, not a string
    B.number(t.get("t0_s", 0.0), f"{path}: trial {t['name']} t0_s", kind="time_s")
    C = np.asarray(t["C"], dtype=float)
    if C.ndim != 2 or C.shape[0] != W.shape[1]:
        raise SynergistError(f"{path}: trial {t['name']}: C of shape {C.shape} does not match W's {W.shape[1]} synergies")
    W6, used = model_rows(W, names, muscle_map, str(path))
    note = None if trial is not None or len(trials) == 1 else \
        f"{len(trials)} trials in {Path(path).name}: used the first, {t['name']} (choose with --trial)"
    return _finish(W6, C, used, rate, t.get("t0_s", 0.0), "synergies", path, t["name"], note)


def from_emg(path, muscle_map=None, channels=None):
    """The drive of a recording's EMG envelopes (the extract chain's defaults; peak-normalised):
    W the identity on m1..m6 and C the six mapped envelopes (muscle-driven, no synergies)."""
    import warnings

    from ..analysis import emg, pipeline

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trials, _ = pipeline.load_trials([str(path)], channels=channels)
        envs, _ = emg.process(trials, emg.Settings())
    e = envs[0]
    W6, used = model_rows(np.eye(len(e.muscles)), list(e.muscles), muscle_map, str(path))
    C6 = W6 @ np.asarray(e.data, dtype=float)   # the six model muscles' envelopes (6 x T)
    return _finish(np.eye(len(MUSCLES)), C6, used, e.rate, e.t0_s, "emg", path, e.name)
