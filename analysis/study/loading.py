"""Loading a study trial's raw file (C3D / CSV) into envelopes and a hand-marker trajectory (bpy-free)."""

import numpy as np

from ...errors import SynergistError

def load_trial(trial, subject, study):
    """Fill trial.A (envelopes, muscles x T at the marker rate) and trial.hand_m from its file.

    Uses :mod:`recordings` (C3D / CSV; channels picked by label: ``subject.channels`` muscle ->
    label, default the muscle name) and the envelope chain of :mod:`emg`. Marker units of the
    file (mm, cm, m) are converted to m.
    """
    from .. import recordings

    where = f"{trial.file}" + (f" (manifest line {trial.line})" if trial.line else "")
    channels = subject.channels or {m: m for m in study.muscles}
    missing = [m for m in study.muscles if m not in channels]
    if missing:
        raise SynergistError(f"{where}: no channel mapping for muscle {missing[0]!r}")
    try:
        rec = recordings.load(trial.file)
        labels, _, raw, _ = recordings.select(rec, channels=[channels[m] for m in study.muscles])
    except SynergistError as exc:
        raise SynergistError(f"{where}: {exc}") from None
    if len(labels) < len(study.muscles):
        raise SynergistError(f"{where}: an EMG channel of {study.muscles} is all zero")
    if rec.points is None or subject.hand_marker not in rec.point_labels:
        raise SynergistError(f"{where}: no hand marker {subject.hand_marker!r} "
                             f"(markers: {', '.join(rec.point_labels)[:200]})")
    scale = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}.get(rec.point_units.strip().lower(), 1e-3)
    trial.hand_m = rec.points[:, rec.point_labels.index(subject.hand_marker)] * scale
    trial.marker_rate_hz = float(rec.point_rate)
    trial.A = _envelopes(raw, float(rec.analog_rate), trial.marker_rate_hz, trial.hand_m.shape[0],
                         study.lowpass_hz, where)
    trial.rate_hz = trial.marker_rate_hz
    return trial


def _envelopes(raw, rate_hz, out_rate_hz, frames, lowpass_hz, where):
    """Raw EMG (channels x samples) -> envelopes at the marker rate, ``frames`` samples long."""
    from .. import emg

    settings = emg.Settings(lowpass_hz=lowpass_hz, rate_hz=out_rate_hz, normalise=None)
    try:
        env, rate_out, _ = emg.envelope(raw, rate_hz, settings, what=where)
    except SynergistError as exc:
        raise SynergistError(f"{where}: {exc}") from None
    if env.shape[1] >= frames:
        return env[:, :frames]
    return np.pad(env, ((0, 0), (0, frames - env.shape[1])), mode="edge")
