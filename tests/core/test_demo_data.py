"""The demo data generator: deterministic, real C3D files, planted structure as documented."""

import json

import numpy as np
import pytest

from synergist.demo import data as demo_data


def _angles(W, C, rate_hz):
    # Any smooth motion works for testing the writer; the demo itself simulates the synergies.
    t = np.arange(C.shape[1]) / rate_hz
    return np.stack([1.2 * np.sin(2 * t), 0.4 + 0.3 * t, 0.1 * np.cos(t)], axis=1)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    return demo_data.write_dataset(out, seed=3, angles_fn=_angles)


def test_planted_structure():
    W = demo_data.planted_W()
    assert W.shape == (6, 2)
    np.testing.assert_allclose(np.linalg.norm(W, axis=0), 1.0)
    m = {name: i for i, name in enumerate(demo_data.MUSCLES)}
    # agonist w1: DeltA, TrpLg, WrstF above the rest; antagonist w2: Bic, WrstE
    assert min(W[m[k], 0] for k in ("DeltA", "TrpLg", "WrstF")) > max(W[m[k], 0] for k in ("Bic", "WrstE", "DeltP"))
    assert min(W[m[k], 1] for k in ("Bic", "WrstE")) > max(W[m[k], 1] for k in ("DeltA", "TrpLg", "WrstF"))
    _, trials = demo_data.make_trials(seed=0)
    assert len(trials) == 18
    energy = {c: np.mean([np.sum(t["C"] ** 2) for t in trials if t["condition"] == c])
              for c in demo_data.CONDITIONS}
    assert energy["2m"] < energy["4m"] < energy["7m"]
    c1, c2 = trials[0]["C"]
    peak = int(np.argmax(c1))
    # triad: c2 bursts before and after the c1 peak, and is low at it
    assert c2[:peak].max() > 2 * c2[peak] and c2[peak:].max() > 2 * c2[peak]
    assert all(t["A"].max() <= 1.0 and t["C"].min() >= 0.0 for t in trials)


def test_same_seed_same_files(tmp_path, dataset):
    again = demo_data.write_dataset(tmp_path, seed=3, angles_fn=_angles)
    assert again.read_bytes() == dataset.read_bytes()
    a = (dataset.parent / "throw_7m_06.c3d").read_bytes()
    assert (tmp_path / "throw_7m_06.c3d").read_bytes() == a
    other = demo_data.write_dataset(tmp_path / "other", seed=4, angles_fn=_angles)
    assert other.read_bytes() != dataset.read_bytes()


def test_c3d_holds_markers_and_emg(dataset):
    import c3d

    truth = demo_data.load_truth(dataset)
    trial = truth["trials"][0]
    with open(dataset.parent / trial["file"], "rb") as handle:
        reader = c3d.Reader(handle)
        assert reader.point_rate == 100.0 and reader.analog_rate == 1000.0
        assert [l.strip() for l in reader.analog_labels] == demo_data.MUSCLES
        assert [l.strip() for l in reader.point_labels] == demo_data.MARKERS
        frames = list(reader.read_frames())
    assert len(frames) == trial["C"].shape[1]
    pts = np.stack([f[1][:, :3] for f in frames]) / 1000.0  # m
    expected = demo_data.markers_from_angles(trial["angles_rad"].T)
    np.testing.assert_allclose(pts, expected, atol=1e-4)
    # rigid segments: marker distances are the de Leva lengths
    L = demo_data.segment_lengths()
    np.testing.assert_allclose(np.linalg.norm(pts[:, 1] - pts[:, 0], axis=1), L["upper_arm"], atol=1e-4)
    emg = np.concatenate([f[2] for f in frames], axis=1)  # channels x samples
    assert emg.shape == (6, 10 * len(frames))
    # the rectified, smoothed EMG follows the planted envelope of each muscle
    from scipy import signal

    sos = signal.butter(4, 6.0, fs=1000.0, output="sos")
    env = signal.sosfiltfilt(sos, np.abs(emg), axis=1)[:, ::10]
    A = truth["W"] @ trial["C"]
    for j in range(6):
        assert np.corrcoef(env[j], A[j])[0, 1] > 0.95, demo_data.MUSCLES[j]
