"""The EMG chain: raw EMG -> activation envelopes (bpy-free).

Thesis defaults (3.2.3), each step switchable and recorded in the settings as applied:
demean; band-pass 10-450 Hz (zero-phase Butterworth; an upper edge at or above Nyquist is
capped at 0.95 x Nyquist with a warning); full-wave rectify; low-pass 6 Hz (zero-phase
Butterworth); resample to the mocap rate (default 100 Hz, scipy.signal.resample_poly); clip
small negative filter ripple to 0; normalise each muscle by its peak across all trials of a
subject (not per trial) or by given MVC values; optionally time-normalise each trial to K
samples. ``processed=True`` marks inputs that are already envelopes: the filters are skipped.

Butterworth orders are scipy's N (the band-pass has 2N poles); filtfilt doubles the
effective order and gives zero phase.
"""

import warnings
from dataclasses import asdict, dataclass, field
from fractions import Fraction

import numpy as np
from scipy import signal

from ..errors import SynergistError


class EMGWarning(UserWarning):
    """A setting was adjusted or a channel dropped (message names it)."""


@dataclass
class Settings:
    """EMG chain settings; frequencies in Hz. ``None`` / False switches a step off."""

    demean: bool = True
    bandpass_hz: tuple = (10.0, 450.0)
    bandpass_order: int = 2
    rectify: bool = True
    lowpass_hz: float = 6.0
    lowpass_order: int = 4
    rate_hz: float = 100.0  # resample to this rate; None keeps the input rate
    normalise: str = "peak"  # "peak" (per muscle, per subject, across trials), "mvc" or None
    mvc: dict = None  # muscle -> MVC envelope value (same units as the envelope) for "mvc"
    time_samples: int = None  # K: time-normalise each trial to K samples
    processed: bool = False  # inputs are envelopes already: skip demean / filters / rectify

    def as_dict(self):
        d = asdict(self)
        d["bandpass_hz"] = list(self.bandpass_hz) if self.bandpass_hz else None
        return d


@dataclass
class Envelope:
    """One trial's envelopes: data is muscles x samples at ``rate`` Hz (None if time-normalised)."""

    name: str
    condition: str
    subject: str
    muscles: list
    data: np.ndarray
    rate: float
    t0_s: float = 0.0
    duration_s: float = 0.0
    scale: list = field(default_factory=list)  # divisor applied per muscle (normalisation)


def _check_rate(rate, what):
    if not (np.isfinite(rate) and rate > 0):
        raise SynergistError(f"{what}: invalid sampling rate {rate} Hz")


def _filter(x, sos, what, order_note):
    need = 3 * (2 * len(sos) + 1)  # scipy.signal.sosfiltfilt's default pad length
    if x.shape[-1] <= need:
        raise SynergistError(f"{what}: {x.shape[-1]} samples, shorter than the {need + 1} the "
                             f"{order_note} needs")
    return signal.sosfiltfilt(sos, x, axis=-1)


def envelope(data, rate, settings=None, what="trial"):
    """Envelopes (muscles x samples) of one trial's raw EMG at ``rate`` Hz.

    Returns (envelopes, rate_out_hz, applied) where applied records each step as done.
    Normalisation and time-normalisation are not applied here (see :func:`process`).
    """
    s = settings or Settings()
    x = np.array(data, dtype=np.float64, ndmin=2)
    _check_rate(rate, what)
    if not np.isfinite(x).all():
        raise SynergistError(f"{what}: non-finite EMG samples")
    applied = {"input_rate_hz": float(rate)}
    nyq = rate / 2.0
    if s.processed:
        applied.update(demean=False, bandpass_hz=None, rectify=False, lowpass_hz=None)
    else:
        if s.demean:
            x = x - x.mean(axis=1, keepdims=True)
        applied["demean"] = bool(s.demean)
        if s.bandpass_hz:
            lo, hi = (float(f) for f in s.bandpass_hz)
            if hi >= nyq:
                capped = 0.95 * nyq
                warnings.warn(f"{what}: band-pass upper edge {hi:g} Hz is at or above Nyquist "
                              f"({nyq:g} Hz at {rate:g} Hz): capped at {capped:g} Hz", EMGWarning,
                              stacklevel=2)
                hi = capped
            if not 0 < lo < hi:
                raise SynergistError(f"{what}: band-pass {lo:g}-{hi:g} Hz is empty at {rate:g} Hz")
            sos = signal.butter(s.bandpass_order, [lo, hi], btype="bandpass", fs=rate, output="sos")
            x = _filter(x, sos, what, f"{lo:g}-{hi:g} Hz band-pass")
            applied["bandpass_hz"] = [lo, hi]
            applied["bandpass_order"] = int(s.bandpass_order)
        else:
            applied["bandpass_hz"] = None
        if s.rectify:
            x = np.abs(x)
        applied["rectify"] = bool(s.rectify)
        if s.lowpass_hz:
            fc = float(s.lowpass_hz)
            if not 0 < fc < nyq:
                raise SynergistError(f"{what}: low-pass {fc:g} Hz is not below Nyquist ({nyq:g} Hz)")
            sos = signal.butter(s.lowpass_order, fc, btype="lowpass", fs=rate, output="sos")
            x = _filter(x, sos, what, f"{fc:g} Hz low-pass")
            applied["lowpass_hz"] = fc
            applied["lowpass_order"] = int(s.lowpass_order)
        else:
            applied["lowpass_hz"] = None
    rate_out = float(rate)
    if s.rate_hz and abs(float(s.rate_hz) - rate) > 1e-9 * rate:
        _check_rate(s.rate_hz, what)
        frac = Fraction(float(s.rate_hz) / rate).limit_denominator(1000)
        if x.shape[1] * frac.numerator < frac.denominator:
            raise SynergistError(f"{what}: {x.shape[1]} samples at {rate:g} Hz give no sample at "
                                 f"{s.rate_hz:g} Hz")
        x = signal.resample_poly(x, frac.numerator, frac.denominator, axis=1, padtype="line")
        rate_out = rate * frac.numerator / frac.denominator
    applied["rate_hz"] = rate_out
    neg = float(-x.min()) if x.size else 0.0
    x = np.maximum(x, 0.0)  # filter ripple below zero: activations are non-negative
    applied["clipped_below_zero"] = max(neg, 0.0)
    return x, rate_out, applied


def process(trials, settings=None):
    """Run the chain on trials (:class:`recordings.Trial` or objects with the same fields).

    All trials must share the same muscles (in the same order). Returns (envelopes, applied):
    a list of :class:`Envelope` and the settings as applied (a dict) with per-subject peaks.
    """
    s = settings or Settings()
    if not trials:
        raise SynergistError("no trials to process")
    muscles = list(trials[0].muscles)
    for tr in trials[1:]:
        if list(tr.muscles) != muscles:
            raise SynergistError(f"trial {tr.name}: muscles {tr.muscles} differ from "
                                 f"{trials[0].name}'s {muscles}")
    if s.time_samples is not None and (int(s.time_samples) < 2):
        raise SynergistError(f"time_samples={s.time_samples}: need at least 2 samples")
    envs = []
    steps = None
    for tr in trials:
        x, rate, applied = envelope(tr.data, tr.rate, s, what=f"trial {tr.name}")
        steps = steps or applied
        if applied.get("bandpass_hz") != steps.get("bandpass_hz"):
            steps["bandpass_hz_per_trial"] = True
        envs.append(Envelope(name=tr.name, condition=tr.condition, subject=tr.subject,
                             muscles=muscles, data=x, rate=rate, t0_s=getattr(tr, "t0_s", 0.0),
                             duration_s=tr.data.shape[1] / tr.rate))
    rates = sorted({round(e.rate, 9) for e in envs})
    out = {"settings": s.as_dict(), "steps": steps, "rates_hz": rates}
    # Amplitude normalisation.
    if s.normalise == "peak":
        peaks = {}
        for e in envs:
            key = e.subject or ""
            peaks[key] = np.maximum(peaks.get(key, 0.0), e.data.max(axis=1))
        for key, p in peaks.items():
            for j, v in enumerate(p):
                if not v > 0:
                    raise SynergistError(f"subject {key or '(none)'}: muscle {muscles[j]} has a zero "
                                         "envelope in every trial")
        for e in envs:
            p = peaks[e.subject or ""]
            e.data = e.data / p[:, None]
            e.scale = [float(v) for v in p]
        out["peaks"] = {k: dict(zip(muscles, (float(v) for v in p))) for k, p in peaks.items()}
    elif s.normalise == "mvc":
        if not s.mvc:
            raise SynergistError("normalise='mvc' needs MVC values per muscle")
        missing = [m for m in muscles if m not in s.mvc]
        if missing:
            raise SynergistError(f"no MVC value for muscle {missing[0]}")
        v = np.array([float(s.mvc[m]) for m in muscles])
        if not (np.isfinite(v).all() and (v > 0).all()):
            bad = muscles[int(np.argmax(~(np.isfinite(v) & (v > 0))))]
            raise SynergistError(f"MVC value of muscle {bad} must be positive, got {s.mvc[bad]}")
        for e in envs:
            e.data = e.data / v[:, None]
            e.scale = [float(x) for x in v]
    elif s.normalise not in (None, "none", False):
        raise SynergistError(f"normalise={s.normalise!r}: choose 'peak', 'mvc' or None")
    if s.time_samples:
        K = int(s.time_samples)
        for e in envs:
            n = e.data.shape[1]
            src = np.linspace(0.0, 1.0, n)
            dst = np.linspace(0.0, 1.0, K)
            e.data = np.stack([np.interp(dst, src, row) for row in e.data])
            e.rate = None
    return envs, out
