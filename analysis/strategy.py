"""The common strategy across subjects (thesis 3.5.2) (bpy-free).

- Clustering of a pool of feature vectors (rows of X): k-means++ over k
  (``scipy.cluster.vq.kmeans2(minit="++")``, squared Euclidean, best of several seeded runs)
  scored by the mean silhouette (Eq 3.9, :func:`silhouette_samples`) and read with Table 3.3
  (:func:`interpret_silhouette`); hierarchical clustering with Euclidean distance and average
  linkage (``scipy.cluster.hierarchy``), with the dendrogram's drawing coordinates.
- Matching of synergy sets: optimal assignment (``scipy.optimize.linear_sum_assignment``) of
  columns by normalised dot product or Pearson correlation (Tables 3.4-3.5), also between a
  muscle subset and a larger set (e.g. Set6 within Set8).
"""

import warnings

import numpy as np
from scipy.cluster import hierarchy, vq
from scipy.optimize import linear_sum_assignment
from scipy.spatial import distance

from ..errors import SynergistError

KMEANS_ITERATIONS = 30  # kmeans2 runs a fixed number of Lloyd iterations (no early stop)

# Table 3.3 (Kaufman & Rousseeuw): lower bound of each band -> interpretation.
SILHOUETTE_BANDS = ((0.71, "strong"), (0.51, "reasonable"), (0.25, "weak"), (-np.inf, "none"))


def interpret_silhouette(value):
    """Table 3.3: 'strong' (>= 0.71), 'reasonable' (0.51-0.70), 'weak' (0.25-0.50), 'none'."""
    if value <= 0.25:
        return "none"
    for low, name in SILHOUETTE_BANDS:
        if value >= low:
            return name
    return "none"


def _as_pool(X):
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[0] < 2:
        raise SynergistError(f"clustering: need a 2-D pool of at least 2 vectors, got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise SynergistError("clustering: the pool holds NaN or infinite values")
    return X


def silhouette_samples(X, labels, metric="euclidean"):
    """Eq 3.9 per feature: (eta - o) / max(eta, o), vectorised over a distance matrix.

    o: mean distance to the other members of its cluster; eta: the smallest mean distance to
    the members of another cluster. Members of single-member clusters score 0 (Rousseeuw).
    ``metric`` is any scipy.spatial.distance metric ("euclidean", "sqeuclidean", ...).
    """
    X = _as_pool(X)
    labels = np.asarray(labels)
    uniq, idx = np.unique(labels, return_inverse=True)
    if not 2 <= uniq.size <= X.shape[0] - 1:
        raise SynergistError(f"silhouette: needs 2..{X.shape[0] - 1} clusters, got {uniq.size}")
    D = distance.squareform(distance.pdist(X, metric=metric))
    onehot = np.zeros((X.shape[0], uniq.size))
    onehot[np.arange(X.shape[0]), idx] = 1.0
    counts = onehot.sum(axis=0)
    sums = D @ onehot  # n x k: summed distance to each cluster
    own = sums[np.arange(X.shape[0]), idx]
    own_n = counts[idx] - 1.0
    o = np.divide(own, own_n, out=np.zeros_like(own), where=own_n > 0)
    mean_other = sums / counts
    mean_other[np.arange(X.shape[0]), idx] = np.inf
    eta = mean_other.min(axis=1)
    denom = np.maximum(o, eta)
    s = np.divide(eta - o, denom, out=np.zeros_like(o), where=denom > 0)
    s[own_n == 0] = 0.0
    return s


def mean_silhouette(X, labels, metric="euclidean"):
    """The average silhouette over all features (Sil bar)."""
    return float(np.mean(silhouette_samples(X, labels, metric=metric)))


def kmeans(X, k, seed=0, restarts=10, iterations=KMEANS_ITERATIONS):
    """k-means++ (squared Euclidean): the best of ``restarts`` kmeans2 runs by inertia.

    Run r uses ``kmeans2(X, k, iter=iterations, minit="++", seed=seed + r)``; runs that leave a
    cluster empty are skipped. Returns (centroids k x dim, labels, inertia).
    """
    X = _as_pool(X)
    if not 1 <= k <= X.shape[0]:
        raise SynergistError(f"k-means: k = {k} is not between 1 and the pool size {X.shape[0]}")
    best = None
    for r in range(max(1, int(restarts))):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # empty-cluster warnings; such runs are skipped
            cents, labels = vq.kmeans2(X, k, iter=iterations, minit="++", seed=seed + r)
        if np.unique(labels).size < k:
            continue
        inertia = float(np.sum((X - cents[labels]) ** 2))
        if best is None or inertia < best[2] - 1e-12:
            best = (cents, labels, inertia)
    if best is None:
        raise SynergistError(f"k-means: every run left a cluster empty at k = {k}")
    return best


def kmeans_sweep(X, ks, seed=0, restarts=10, metric="euclidean"):
    """k-means over ``ks`` with the mean silhouette of each; the best k maximises it.

    Returns {"by_k": {k: {"silhouette", "per_cluster", "labels", "centroids", "inertia",
    "sizes"}}, "best_k", "best_silhouette", "interpretation"}.
    """
    X = _as_pool(X)
    by_k = {}
    for k in ks:
        k = int(k)
        if not 2 <= k <= X.shape[0] - 1:
            continue
        cents, labels, inertia = kmeans(X, k, seed=seed, restarts=restarts)
        s = silhouette_samples(X, labels, metric=metric)
        by_k[k] = {"silhouette": float(s.mean()),
                   "per_cluster": [float(s[labels == c].mean()) for c in range(k)],
                   "labels": labels.tolist(), "centroids": cents, "inertia": inertia,
                   "sizes": np.bincount(labels, minlength=k).tolist()}
    if not by_k:
        raise SynergistError(f"k-means sweep: no k in {list(ks)} fits a pool of {X.shape[0]} vectors")
    best_k = max(by_k, key=lambda k: (by_k[k]["silhouette"], -k))
    best = by_k[best_k]["silhouette"]
    return {"by_k": by_k, "best_k": best_k, "best_silhouette": best,
            "interpretation": interpret_silhouette(best)}


def hierarchical(X, k=None):
    """Agglomerative clustering, Euclidean distance, average linkage (UPGMA).

    Returns {"linkage": Z ((n-1) x 4), "dendrogram": {"icoord", "dcoord", "leaves"} from
    ``dendrogram(no_plot=True)``, "heights": link heights, top first, "labels": cluster of each
    vector when cut into k clusters (maxclust, 0-based) or None}.
    """
    X = _as_pool(X)
    Z = hierarchy.linkage(X, method="average", metric="euclidean")
    d = hierarchy.dendrogram(Z, no_plot=True)
    labels = None
    if k is not None:
        labels = (hierarchy.fcluster(Z, int(k), criterion="maxclust") - 1).tolist()
    return {"linkage": Z, "dendrogram": {"icoord": d["icoord"], "dcoord": d["dcoord"], "leaves": d["leaves"]},
            "heights": Z[::-1, 2].tolist(), "labels": labels}


def label_agreement(a, b):
    """Fraction of vectors on which two clusterings agree under the best relabelling."""
    a = np.asarray(a)
    b = np.asarray(b)
    ua, ia = np.unique(a, return_inverse=True)
    ub, ib = np.unique(b, return_inverse=True)
    table = np.zeros((ua.size, ub.size))
    np.add.at(table, (ia, ib), 1.0)
    rows, cols = linear_sum_assignment(-table)
    return float(table[rows, cols].sum() / a.size)


def standardise(W, how="unit"):
    """Standardise each synergy vector (column of W): "unit" L2 norm or "zscore" (mean 0, SD 1)."""
    W = np.asarray(W, dtype=float)
    if how == "unit":
        n = np.linalg.norm(W, axis=0, keepdims=True)
        return W / np.where(n > 0, n, 1.0)
    if how == "zscore":
        sd = W.std(axis=0, ddof=1, keepdims=True)
        return (W - W.mean(axis=0, keepdims=True)) / np.where(sd > 0, sd, 1.0)
    raise SynergistError(f"standardise: unknown method {how!r} (use 'unit' or 'zscore')")


def normalised_dot(a, b):
    """a . b / (|a| |b|) of two vectors."""
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    n = np.linalg.norm(a) * np.linalg.norm(b)
    if n == 0:
        raise SynergistError("normalised dot product: a vector is all zero")
    return float(a @ b / n)


def similarity_matrix(Wa, Wb, score="dot"):
    """Similarity of every column of Wa with every column of Wb: "dot" or "pearson"."""
    Wa = np.asarray(Wa, dtype=float)
    Wb = np.asarray(Wb, dtype=float)
    if Wa.shape[0] != Wb.shape[0]:
        raise SynergistError(f"synergy matching: {Wa.shape[0]} muscles against {Wb.shape[0]}")
    if score == "dot":
        na = np.linalg.norm(Wa, axis=0)
        nb = np.linalg.norm(Wb, axis=0)
        return (Wa.T @ Wb) / np.outer(np.where(na > 0, na, 1), np.where(nb > 0, nb, 1))
    if score == "pearson":
        n = Wa.shape[1]
        return np.corrcoef(Wa.T, Wb.T)[:n, n:]
    raise SynergistError(f"synergy matching: unknown score {score!r} (use 'dot' or 'pearson')")


def match(Wa, Wb, score="dot"):
    """Best-matching pairs between synergy sets by optimal assignment.

    Returns (order, scores): column order[i] of Wb matches column i of Wa with similarity
    scores[i]. Wb needs at least as many columns as Wa.
    """
    S = similarity_matrix(Wa, Wb, score=score)
    if S.shape[1] < S.shape[0]:
        raise SynergistError(f"synergy matching: {S.shape[1]} synergies cannot cover {S.shape[0]}")
    rows, cols = linear_sum_assignment(-S)
    return cols.tolist(), S[rows, cols].tolist()


def subset_similarity(W_small, muscles_small, W_large, muscles_large, score="pearson"):
    """Tables 3.4-3.5: compare a set's synergies with a larger set's on the shared muscles.

    W_large's rows are restricted to ``muscles_small`` (in that order), then the best-matching
    pairs are scored (Pearson rho by default). Returns (order, scores) as :func:`match`.
    """
    index = {m: i for i, m in enumerate(muscles_large)}
    missing = [m for m in muscles_small if m not in index]
    if missing:
        raise SynergistError(f"subset similarity: muscle {missing[0]!r} is not in the larger set")
    rows = [index[m] for m in muscles_small]
    return match(W_small, np.asarray(W_large, dtype=float)[rows], score=score)
