"""Common strategy: silhouette (Eq 3.9), k-means++ sweep, hierarchical clustering, matching."""

import numpy as np
import pytest
from scipy.cluster import hierarchy, vq

from synergist.analysis import strategy
from synergist.errors import SynergistError


def _blobs(seed=0, k=3, per=8, dim=4, spread=0.05):
    rng = np.random.default_rng(seed)
    centres = rng.random((k, dim)) * 3
    X = np.concatenate([c + spread * rng.standard_normal((per, dim)) for c in centres])
    return X, np.repeat(np.arange(k), per)


@pytest.mark.parametrize("metric", ["euclidean", "sqeuclidean"])
def test_silhouette_matches_scikit_learn(metric):
    from sklearn.metrics import silhouette_samples as sk_samples

    rng = np.random.default_rng(1)
    X = rng.random((30, 5))
    labels = rng.integers(0, 4, 30)
    labels[0] = 7  # a single-member cluster scores 0 in both
    ours = strategy.silhouette_samples(X, labels, metric=metric)
    assert ours == pytest.approx(sk_samples(X, labels, metric=metric), abs=1e-12)
    assert ours[0] == 0.0


def test_silhouette_by_hand():
    # 1-D points 0, 1 | 10: s(0) = (10 - 1) / 10, s(1) = (9 - 1) / 9, singleton 0
    s = strategy.silhouette_samples(np.array([[0.0], [1.0], [10.0]]), [0, 0, 1])
    assert s == pytest.approx([0.9, 8 / 9, 0.0])


def test_interpretation_bands():
    assert [strategy.interpret_silhouette(v) for v in (0.9, 0.71, 0.6, 0.3, 0.25, -0.2)] == \
        ["strong", "strong", "reasonable", "weak", "none", "none"]


def test_kmeans_is_scipy_kmeans2_best_of_runs():
    X, _ = _blobs(seed=2, k=3, spread=0.6)
    cents, labels, inertia = strategy.kmeans(X, 3, seed=5, restarts=4)
    runs = [vq.kmeans2(X, 3, iter=strategy.KMEANS_ITERATIONS, minit="++", seed=5 + r) for r in range(4)]
    inertias = [np.sum((X - c[lab]) ** 2) for c, lab in runs]
    best = int(np.argmin(inertias))
    assert inertia == pytest.approx(inertias[best])
    assert np.array_equal(labels, runs[best][1])
    assert cents == pytest.approx(runs[best][0])


def test_sweep_finds_the_planted_number_of_clusters():
    X, truth = _blobs(seed=4, k=3)
    res = strategy.kmeans_sweep(X, range(2, 7), seed=0)
    assert res["best_k"] == 3 and res["interpretation"] == "strong"
    assert strategy.label_agreement(res["by_k"][3]["labels"], truth) == 1.0
    assert res["by_k"][3]["silhouette"] == pytest.approx(
        strategy.mean_silhouette(X, res["by_k"][3]["labels"]))


def test_hierarchical_is_scipy_average_linkage():
    X, truth = _blobs(seed=6, k=2)
    res = strategy.hierarchical(X, k=2)
    Z = hierarchy.linkage(X, method="average", metric="euclidean")
    assert res["linkage"] == pytest.approx(Z)
    assert res["dendrogram"]["leaves"] == hierarchy.dendrogram(Z, no_plot=True)["leaves"]
    assert strategy.label_agreement(res["labels"], truth) == 1.0
    assert res["heights"][0] == pytest.approx(Z[-1, 2])


def test_match_recovers_a_permutation():
    rng = np.random.default_rng(0)
    Wa = rng.random((6, 3))
    Wb = Wa[:, [2, 0, 1]] * [2.0, 0.5, 1.0]
    order, scores = strategy.match(Wa, Wb, score="dot")
    assert order == [1, 2, 0] and scores == pytest.approx([1, 1, 1])
    order_p, rho = strategy.match(Wa, Wb, score="pearson")
    assert order_p == [1, 2, 0] and rho == pytest.approx([1, 1, 1])


def test_subset_similarity_uses_the_shared_muscles():
    muscles8 = ["A", "B", "C", "D", "E", "F", "G", "H"]
    W8 = np.random.default_rng(3).random((8, 2))
    muscles6 = ["F", "A", "C", "D", "B", "H"]
    W6 = W8[[5, 0, 2, 3, 1, 7]][:, ::-1] + 0.01
    order, rho = strategy.subset_similarity(W6, muscles6, W8, muscles8)
    assert order == [1, 0]
    # Pearson rho by hand for the first pair
    a, b = W6[:, 0], W8[[5, 0, 2, 3, 1, 7], 1]
    hand = np.sum((a - a.mean()) * (b - b.mean())) / np.sqrt(np.sum((a - a.mean()) ** 2) * np.sum((b - b.mean()) ** 2))
    assert rho[0] == pytest.approx(hand)
    with pytest.raises(SynergistError, match="'Z'"):
        strategy.subset_similarity(W6, ["Z"] + muscles6[1:], W8, muscles8)


def test_normalised_dot_and_standardise():
    assert strategy.normalised_dot([1, 0], [1, 1]) == pytest.approx(1 / np.sqrt(2))
    W = np.array([[3.0, 1.0], [4.0, 2.0], [0.0, 3.0]])
    assert np.linalg.norm(strategy.standardise(W), axis=0) == pytest.approx([1, 1])
    z = strategy.standardise(W, "zscore")
    assert z.mean(axis=0) == pytest.approx([0, 0]) and z.std(axis=0, ddof=1) == pytest.approx([1, 1])
