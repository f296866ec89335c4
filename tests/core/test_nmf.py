"""NMF, quality measures and model-order rules (analysis/nmf.py)."""

import csv
from pathlib import Path

import numpy as np
import pytest

from synergist.analysis import nmf
from synergist.errors import SynergistError

REF = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "synergy-reference"


def planted(seed=0, m=6, n=2, T=1500, noise=0.0):
    rng = np.random.default_rng(seed)
    W = rng.random((m, n)) ** 2
    # Muscle k belongs to synergy k alone and each synergy is alone in part of every cycle
    # (bumps of compact support): then W C is the only exact NMF of A (up to scale and order).
    W[:n] = np.diag(0.5 + rng.random(n))
    W /= np.linalg.norm(W, axis=0)
    t = np.arange(T)
    phase = (t % 100) / 100.0
    hw = 0.7 / n  # half-width of a bump: neighbours overlap, each is alone near its centre
    C = np.stack([np.clip(np.cos(0.5 * np.pi * (phase - (k + 0.5) / n) / hw), 0, None) ** 2
                  for k in range(n)])
    C *= 1.0 + 0.5 * np.sin(2 * np.pi * t / 700.0)
    A = W @ C + noise * rng.random((m, T))
    return A, W, C


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_planted_exact_factors(seed):
    A, W0, _ = planted(T=1200)
    W, C, info = nmf.factorise(A, 2, restarts=5, seed=seed)
    cos = W0.T @ W
    assert min(cos.max(axis=1)) > 0.995
    assert info["r2"] > 0.9999 and info["vaf"] > 0.9999
    assert np.allclose(np.linalg.norm(W, axis=0), 1.0)
    e = (C ** 2).sum(axis=1)
    assert e[0] >= e[1]  # ordered by decreasing coefficient energy
    assert (W >= 0).all() and (C >= 0).all()


def test_deterministic_and_seed_recorded():
    A, _, _ = planted(noise=0.05, T=3000)
    W1, C1, i1 = nmf.factorise(A, 3, restarts=6, seed=4)
    W2, C2, i2 = nmf.factorise(A, 3, restarts=6, seed=4)
    assert np.array_equal(W1, W2) and np.array_equal(C1, C2)
    assert i1["seed"] == 4 and i1["restarts"] == 6


def test_screened_matches_exhaustive_loss():
    A, _, _ = planted(noise=0.1, T=6000)
    _, _, a = nmf.factorise(A, 3, restarts=8, seed=0, screen=True, screen_samples=1000)
    _, _, b = nmf.factorise(A, 3, restarts=8, seed=0, screen=False)
    assert "every 6th sample" in a["method"]
    assert a["loss"] <= b["loss"] * (1 + 1e-3)


def test_quality_definitions():
    A, _, _ = planted(noise=0.2, T=500)
    W, C, info = nmf.factorise(A, 2, restarts=3)
    R = A - W @ C
    sse = (R ** 2).sum()
    assert info["loss"] == pytest.approx(sse, rel=1e-9)
    assert info["r2"] == pytest.approx(1 - sse / ((A - A.mean()) ** 2).sum())
    assert info["vaf"] == pytest.approx(1 - sse / (A ** 2).sum())
    j = 3
    assert info["r2_muscle"][j] == pytest.approx(1 - (R[j] ** 2).sum() / ((A[j] - A[j].mean()) ** 2).sum())
    assert info["vaf_muscle"][j] == pytest.approx(1 - (R[j] ** 2).sum() / (A[j] ** 2).sum())


def test_exact_orders_one_and_all_muscles():
    A, _, _ = planted(noise=0.3, T=400)
    W, C, info = nmf.factorise(A, 1)
    s = np.linalg.svd(A, compute_uv=False)
    assert info["loss"] == pytest.approx((s[1:] ** 2).sum(), rel=1e-9)  # best rank-1 (Eckart-Young)
    W, C, info = nmf.factorise(A, A.shape[0])
    assert info["loss"] == pytest.approx(0.0, abs=1e-12) and info["r2"] == pytest.approx(1.0)


@pytest.mark.parametrize("bad, msg", [
    (np.full((3, 10), np.nan), "non-finite"),
    (-np.ones((3, 10)), "negative"),
    (np.zeros((3, 10)), "all values are zero"),
    (np.ones(10), "2-D"),
])
def test_bad_matrix(bad, msg):
    with pytest.raises(SynergistError, match=msg):
        nmf.factorise(bad, 1)


def test_too_many_synergies():
    A, _, _ = planted()
    with pytest.raises(SynergistError, match="more synergies than the 6 muscles"):
        nmf.factorise(A, 7)
    with pytest.raises(SynergistError, match="n_max=9"):
        nmf.sweep(A, 9)


def test_order_rules():
    r2 = [0.5, 0.9, 0.93, 0.95, 0.96]
    vaf = [0.7, 0.88, 0.91, 0.95, 0.97]
    assert nmf.choose_order(r2, vaf, "slope") == 2
    assert nmf.choose_order(r2, vaf, "vaf") == 3
    assert nmf.choose_order(r2, vaf, "vaf", threshold=0.96) == 5
    assert nmf.choose_order(r2, vaf, "fixed", n=4) == 4
    lin = [0.3, 0.6, 0.8, 0.81, 0.82, 0.83]  # straight from N = 3 on
    assert nmf.choose_order(lin, lin, "mse") == 3
    with pytest.raises(SynergistError, match="unknown model-order rule"):
        nmf.choose_order(r2, vaf, "elbow")


def test_sweep_fields():
    A, _, _ = planted(noise=0.05, T=800)
    res = nmf.sweep(A, 4, rule="slope", restarts=4)
    assert res.n == 2 and len(res.r2) == 4 and len(res.vaf) == 4
    assert np.all(np.diff(res.r2) > -1e-9)  # more synergies never fit worse
    assert res.W.shape == (6, 2) and res.C.shape == (2, 800)


def _read(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0][1:], np.array([[float(x) for x in r[1:]] for r in rows[1:]])


def test_synergy_reference_rank_and_r2():
    """musclesyneRgies' stored results: same rank by the MSE rule, R^2 at least as good."""
    with open(REF / "SYNS_summary.csv") as f:
        summary = list(csv.DictReader(f))
    assert len(summary) == 5
    for row in summary:
        _, V = _read(REF / f"SYNS_{row['trial']}_V.csv")  # 200 x 13
        _, M = _read(REF / f"SYNS_{row['trial']}_M.csv")  # 13 x k
        res = nmf.sweep(V.T, 10, rule="mse", restarts=20, seed=0)
        assert res.n == int(row["syns"]), row["trial"]
        assert res.r2[res.n - 1] >= float(row["R2"]) - 0.005, row["trial"]
        cos = (M / np.linalg.norm(M, axis=0)).T @ res.W
        from scipy.optimize import linear_sum_assignment

        r, c = linear_sum_assignment(-cos)
        assert cos[r, c].mean() > 0.85, row["trial"]
