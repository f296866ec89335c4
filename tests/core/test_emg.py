"""The EMG chain (analysis/emg.py) and the analysis pipeline on real EMG (analysis/pipeline.py)."""

import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import signal

from synergist.analysis import emg, pipeline
from synergist.errors import SynergistError

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real" / "markers_analogs.c3d"


def fake_trial(env, rate=1000.0, seed=0, name="t", subject=None, condition="2m"):
    """Raw EMG: a band-limited (20-150 Hz) noise carrier modulated by env (muscles x samples)."""
    rng = np.random.default_rng(seed)
    sos = signal.butter(4, [20, 150], btype="bandpass", fs=rate, output="sos")
    carrier = signal.sosfilt(sos, rng.standard_normal(env.shape), axis=1)
    carrier /= carrier.std(axis=1, keepdims=True)
    data = env * carrier + 0.01 * rng.standard_normal(env.shape) + 0.3  # + a DC offset
    return SimpleNamespace(name=name, condition=condition, subject=subject, data=data, rate=rate,
                           muscles=[f"m{i}" for i in range(env.shape[0])], t0_s=0.0)


def bell(T, rate, centre, width):
    t = np.arange(T) / rate
    return np.exp(-0.5 * ((t - centre) / width) ** 2)


def test_envelope_follows_the_modulation():
    rate = 1000.0
    env = np.stack([bell(3000, rate, 1.0, 0.2), 0.5 * bell(3000, rate, 2.0, 0.15)])
    tr = fake_trial(env)
    x, r, applied = emg.envelope(tr.data, tr.rate)
    assert r == 100.0 and x.shape == (2, 300)
    truth = env[:, ::10]
    for j in range(2):
        assert np.corrcoef(x[j], truth[j])[0, 1] > 0.97
    assert applied["bandpass_hz"] == [10.0, 450.0] and applied["lowpass_hz"] == 6.0
    assert applied["demean"] and applied["rectify"] and (x >= 0).all()


def test_nyquist_cap_warns_and_is_recorded():
    env = np.ones((1, 2000))
    tr = fake_trial(env, rate=800.0)
    with pytest.warns(emg.EMGWarning, match="450 Hz is at or above Nyquist"):
        _, _, applied = emg.envelope(tr.data, 800.0)
    assert applied["bandpass_hz"] == [10.0, 380.0]


def test_steps_switch_off():
    tr = fake_trial(np.ones((1, 2000)))
    s = emg.Settings(demean=False, bandpass_hz=None, rectify=False, lowpass_hz=None, rate_hz=None)
    x, r, applied = emg.envelope(tr.data, tr.rate, s)
    assert r == 1000.0 and np.allclose(x, np.maximum(tr.data, 0))
    assert applied["bandpass_hz"] is None and not applied["rectify"]


def test_too_short_for_the_filters():
    with pytest.raises(SynergistError, match="trial x: 12 samples, shorter than the 16"):
        emg.envelope(np.random.default_rng(0).standard_normal((2, 12)), 1000.0, what="trial x")


def test_peak_normalisation_is_per_subject_across_trials():
    rate = 1000.0
    trials = [fake_trial(g * np.stack([bell(2000, rate, 1.0, 0.2)] * 2), seed=k, name=f"t{k}", subject=s)
              for k, (g, s) in enumerate([(1.0, "A"), (0.5, "A"), (2.0, "B")])]
    envs, applied = emg.process(trials)
    peaks = [e.data.max(axis=1) for e in envs]
    assert np.allclose(np.maximum(peaks[0], peaks[1]), 1.0) and np.allclose(peaks[2], 1.0)
    assert np.all(peaks[1] < 0.8)  # not per trial: trial t1 is half as strong as t0
    assert set(applied["peaks"]) == {"A", "B"}


def test_mvc_and_time_normalisation():
    tr = fake_trial(np.stack([bell(2500, 1000.0, 1.2, 0.2)] * 2))
    s = emg.Settings(normalise="mvc", mvc={"m0": 2.0, "m1": 4.0}, time_samples=101)
    envs, applied = emg.process([tr], s)
    e = envs[0]
    assert e.data.shape == (2, 101) and e.rate is None and e.scale == [2.0, 4.0]
    raw, _ = emg.process([tr], emg.Settings(normalise=None, time_samples=101))
    assert np.allclose(e.data, raw[0].data / np.array([[2.0], [4.0]]))
    with pytest.raises(SynergistError, match="no MVC value for muscle m1"):
        emg.process([tr], emg.Settings(normalise="mvc", mvc={"m0": 1.0}))


def test_processed_inputs_skip_the_filters():
    env = np.stack([bell(400, 200.0, 1.0, 0.2), bell(400, 200.0, 0.8, 0.1)])
    tr = SimpleNamespace(name="p", condition="", subject=None, data=env, rate=200.0,
                         muscles=["a", "b"], t0_s=0.0)
    envs, applied = emg.process([tr], emg.Settings(processed=True, normalise=None))
    assert applied["steps"]["bandpass_hz"] is None and applied["steps"]["lowpass_hz"] is None
    assert envs[0].data.shape == (2, 200)
    assert np.allclose(envs[0].data, env[:, ::2], atol=0.02)


def test_real_emg_end_to_end():
    """The 13 EMG channels of a real Vicon trial: envelopes and a synergy model."""
    trials, excluded = pipeline.load_trials([REAL], channels=r"^(?!Sensor|Voltage)", condition="box")
    assert not excluded and len(trials[0].muscles) == 13
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 450 Hz < Nyquist at 2 kHz: no cap
        res = pipeline.extract(trials, restarts=5, n_max=6)
    assert res.trials[0].C.shape[1] == 580  # 5.8 s at 100 Hz
    assert res.settings["steps"]["input_rate_hz"] == 2000.0
    assert 2 <= res.n <= 5 and res.W.shape == (13, res.n)
    assert 0.3 < res.r2[res.n - 1] < 1.0 and np.all(np.diff(res.r2) > -1e-9)
