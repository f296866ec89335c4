"""Non-negative matrix factorisation A ~ W C and the model-order sweep (bpy-free).

A is muscles x samples (trials concatenated along time), W muscles x N (columns of unit L2
norm), C N x samples. :func:`factorise` minimises ||A - W C||_F^2 subject to W, C >= 0 (thesis
Eq 3.7) from several seeded random starts and keeps the best; :func:`sweep` does N = 1..N_max
and picks the model order with one of the rules in :data:`RULES`.

Algorithm: extrapolated HALS (hierarchical alternating least squares, Cichocki & Phan 2009;
extrapolation of Ang & Gillis 2019), i.e. exact coordinate descent on one row of C or one
column of W at a time, with all restarts stacked into one batched numpy computation. The W
updates need only the Gram matrices A C^T (m x N) and C C^T (N x N), so each iteration does
three W sweeps for one C sweep (C, N x samples, is the expensive factor). Two exact cases
need no iterations: N = 1 (the leading singular pair of a non-negative A is non-negative:
Perron-Frobenius) and N = muscles (W = I, C = A, zero error). With ``screen=True`` (default)
the restarts are first run on every q-th column of A, q = samples // ``screen_samples``: 10
iterations, drop the worse half, repeat until one restart is left (successive halving). The
survivor is then converged coarse-to-fine on every q/2-th, q/4-th, ... column and finally on
all of A (each level starts from the previous one, its C held between the coarse columns;
the coarse levels stop at 10 x ``tol``, the last at ``tol``). ``screen=False`` runs every
restart on the full A to convergence instead (slower, same answer in practice: see
tests/core/test_nmf.py; bench/nmf.py compares the default with scikit-learn).

Quality (thesis Eq 2.12, ``analysis/metrics.py``): r2 = 1 - SS_err / SS_tot with SS_tot about
the grand mean of A (as in musclesyneRgies), VAF = 1 - SS_err / sum(A^2) (about zero); per
muscle, SS_tot is taken about that muscle's mean (r2) or zero (VAF).
"""

from dataclasses import dataclass, field

import numpy as np

from ..errors import SynergistError
from . import metrics

RULES = ("slope", "vaf", "mse", "fixed")
_EPS = 1e-16  # floor of the factors: exact zeros freeze a HALS coordinate for good


# ----------------------------------------------------------------------------- quality
def quality(A, W, C):
    """Reconstruction quality of W C for A (``analysis.metrics``): dict r2 (about the grand
    mean), vaf, r2_muscle (about each muscle's mean), vaf_muscle (lists), sse."""
    A = np.asarray(A, dtype=float)
    P = W @ C
    R = A - P
    return {
        "r2": metrics.r2(P, A),
        "vaf": metrics.vaf(P, A),
        "r2_muscle": [float(x) for x in metrics.r2(P, A, axis=1)],
        "vaf_muscle": [float(x) for x in metrics.vaf(P, A, axis=1)],
        "sse": float(np.einsum("ij,ij->", R, R)),
    }


# ----------------------------------------------------------------------------- checks
def check_matrix(A, name="A"):
    """A as a float64 muscles x samples array; SynergistError if it cannot be factorised."""
    try:
        A = np.array(A, dtype=np.float64)
    except (TypeError, ValueError):
        raise SynergistError(f"{name}: not a numeric matrix") from None
    if A.ndim != 2 or A.shape[0] < 1 or A.shape[1] < 1:
        raise SynergistError(f"{name}: expected a 2-D muscles x samples matrix, got shape {A.shape}")
    bad = ~np.isfinite(A)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise SynergistError(f"{name}: non-finite value {A[i, j]} at muscle row {i}, sample {j}")
    if (A < 0).any():
        i, j = np.argwhere(A < 0)[0]
        raise SynergistError(f"{name}: negative value {A[i, j]:.3g} at muscle row {i}, sample {j} "
                             "(NMF needs A >= 0: rectify / clip the envelopes first)")
    if not (A > 0).any():
        raise SynergistError(f"{name}: all values are zero")
    return A


def _check_n(A, n, what="n"):
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise SynergistError(f"{what}={n!r}: the number of synergies must be an integer")
    m, T = A.shape
    if n < 1:
        raise SynergistError(f"{what}={n}: the number of synergies must be at least 1")
    if n > m:
        raise SynergistError(f"{what}={n}: more synergies than the {m} muscles of A")
    if n > T:
        raise SynergistError(f"{what}={n}: more synergies than the {T} samples of A")
    return int(n)


# ----------------------------------------------------------------------------- HALS
def _hals(A, W, C, max_iter, tol, nA2, window=10, w_sweeps=3):
    """Extrapolated HALS on A (m x T) from W (R x m x n), C (R x n x T) stacked restarts.

    Each iteration: one HALS sweep over the rows of C, then ``w_sweeps`` sweeps over the
    columns of W (cheap: they need only the m x n and n x n Gram matrices), both from
    extrapolated points W + beta (W - W_prev), C + beta (C - C_prev), with beta adapted per
    restart as in Ang & Gillis (2019, "Accelerating nonnegative matrix factorization
    algorithms using extrapolation"): grown by 5 % while the error falls, cut by 1.5 and the
    step taken without extrapolation when it rises. Stops when every restart's best
    ||A - W C||^2 fell by less than ``tol`` (relative) over ``window`` iterations.
    Returns (best loss (R,), W (R x m x n), C (R x n x T), iterations).
    """
    R, m, n = W.shape
    T = A.shape[1]
    diag = np.eye(n, dtype=bool)

    def stacked(X):
        # [A; X] per restart: one GEMM X [A; X]^T then gives both A X^T and X X^T.
        S = np.empty((R, m + n, T))
        S[:, :m] = A
        S[:, m:] = X
        return S

    Sh, Sp = stacked(C), stacked(C)  # extrapolated point the C sweep starts from; previous C
    Ch, Cp = Sh[:, m:], Sp[:, m:]
    Wh, Wp = W.copy(), W.copy()
    Wb, Cb = W.copy(), C.copy()
    WtA = np.empty((R, n, T))
    row = np.empty((R, 1, T))
    beta = np.full(R, 0.5)
    beta_max = np.ones(R)
    prev = np.full(R, np.inf)
    best = np.full(R, np.inf)
    history = []
    it = 0
    for it in range(1, max_iter + 1):
        # C sweep, each row in closed form: c_k = max(eps, (w_k^T A - sum_{j != k}
        # (w_k^T w_j) c_j) / w_k^T w_k); the 1 / w_k^T w_k scaling is folded into one GEMM.
        WtW = np.matmul(Wh.transpose(0, 2, 1), Wh)
        d = np.maximum(np.diagonal(WtW, axis1=1, axis2=2), _EPS)  # R x n
        G = WtW / d[:, :, None]
        G[:, diag] = 0.0
        np.matmul((Wh / d[:, None, :]).transpose(0, 2, 1).reshape(-1, m), A,
                  out=WtA.reshape(R * n, T))
        for k in range(n):
            ck = Ch[:, k:k + 1, :]
            np.matmul(G[:, k:k + 1, :], Ch, out=row)
            np.subtract(WtA[:, k:k + 1, :], row, out=ck)
            np.maximum(ck, _EPS, out=ck)
        Cn, Sn = Ch, Sh
        # W sweeps need only C [A; C]^T = [C A^T, C C^T].
        P = np.matmul(Cn, Sn.transpose(0, 2, 1))  # R x n x (m + n)
        ACt = P[:, :, :m].transpose(0, 2, 1)  # R x m x n
        CCt = P[:, :, m:]
        # ||A - Wh Cn||^2 of the feasible pair (Wh, Cn), from the Gram matrices.
        loss = nA2 - 2.0 * np.einsum("rmn,rmn->r", Wh, ACt) + np.einsum("rij,rij->r", WtW, CCt)
        better = loss < best
        if better.all():
            best[:] = loss
            Wb[:] = Wh
            Cb[:] = Cn
        elif better.any():
            best[better] = loss[better]
            Wb[better] = Wh[better]
            Cb[better] = Cn[better]
        e = np.maximum(np.diagonal(CCt, axis1=1, axis2=2), _EPS)
        H = CCt / e[:, None, :]  # column k scaled by 1 / c_k c_k^T
        H[:, diag] = 0.0
        B = ACt / e[:, None, :]
        Wn = Wh
        for _ in range(w_sweeps):
            for k in range(n):
                wk = Wn[:, :, k]
                np.subtract(B[:, :, k], np.matmul(Wn, H[:, :, k:k + 1])[:, :, 0], out=wk)
                np.maximum(wk, _EPS, out=wk)
        rise = loss > prev
        beta = np.where(rise, beta / 1.5, np.minimum(beta_max, 1.05 * beta))
        beta_max = np.where(rise, 1.5 * beta, np.minimum(1.0, 1.01 * beta_max))
        b = np.where(rise, 0.0, beta)[:, None, None]
        # Next extrapolated point, written over the previous iterate (no new arrays).
        for Xn, Xp in ((Wn, Wp), (Cn, Cp)):
            np.subtract(Xn, Xp, out=Xp)
            Xp *= b
            Xp += Xn
            np.maximum(Xp, _EPS, out=Xp)
        Wh, Wp = Wp, Wn
        Sh, Sp = Sp, Sn
        Ch, Cp = Cp, Cn
        prev = loss
        history.append(best.copy())
        if it > window and np.all(history[-window - 1] - best <= tol * np.abs(best)):
            break
    return best, Wb, Cb, it


def _final_loss(A, W, C):
    R = A - W @ C
    return float(np.einsum("ij,ij->", R, R))


def _normalise(W, C):
    """Unit-L2 columns of W (C scaled inversely), ordered by decreasing energy sum(c_i^2)."""
    norms = np.linalg.norm(W, axis=0)
    norms[norms == 0] = 1.0
    W = W / norms
    C = C * norms[:, None]
    order = np.argsort(-np.einsum("ij,ij->i", C, C), kind="stable")
    return np.ascontiguousarray(W[:, order]), np.ascontiguousarray(C[order])


def _random_starts(A, n, restarts, seed):
    """Seeded uniform starts scaled like scikit-learn's init='random': sqrt(mean(A) / n)."""
    m, T = A.shape
    scale = np.sqrt(A.mean() / n)
    W = np.empty((restarts, m, n))
    C = np.empty((restarts, n, T))
    for r, ss in enumerate(np.random.SeedSequence([int(seed), int(n)]).spawn(restarts)):
        g = np.random.default_rng(ss)
        W[r] = g.random((m, n)) * scale
        C[r] = g.random((n, T)) * scale
    return W, C


def factorise(A, n, restarts=20, seed=0, *, tol=1e-7, max_iter=1000, screen=True,
              screen_samples=2000):
    """Best of ``restarts`` seeded NMF runs of A (muscles x samples) with n synergies.

    Returns (W muscles x n, unit-L2 columns; C n x samples; info) with the synergies ordered
    by decreasing energy of their coefficients. info: loss (||A - W C||^2), r2, vaf,
    r2_muscle, vaf_muscle, iterations (of the kept run), restarts, seed, method, converged.
    Deterministic for a given seed.
    """
    A = check_matrix(A)
    n = _check_n(A, n)
    if isinstance(restarts, bool) or not isinstance(restarts, (int, np.integer)) or restarts < 1:
        raise SynergistError(f"restarts={restarts!r}: must be a positive integer")
    m, T = A.shape
    nA2 = float(np.einsum("ij,ij->", A, A))
    info = {"restarts": int(restarts), "seed": int(seed), "tol": tol, "max_iter": int(max_iter)}
    if n == m:
        W, C = np.eye(m), A.copy()
        info.update(method="exact (N = muscles: W = I, C = A)", iterations=0, converged=True)
    elif n == 1:
        vals, vecs = np.linalg.eigh(A @ A.T)
        w = np.abs(vecs[:, -1])  # Perron vector of A A^T >= 0
        W, C = w[:, None], (w @ A)[None, :]
        info.update(method="exact (N = 1: leading singular pair)", iterations=0, converged=True)
    else:
        W, C, fit = _fit_hals(A, n, restarts, seed, tol, max_iter, screen, screen_samples, nA2)
        info.update(fit)
    W, C = _normalise(W, C)
    q = quality(A, W, C)
    info["loss"] = q.pop("sse")
    info.update(q)
    return W, C, info


def _upsample(C, stride_from, stride_to, T):
    """C on columns 0, s, 2s, ... of A (s = stride_from) moved to stride_to: hold each value."""
    cols = len(range(0, T, stride_to))
    idx = np.minimum(np.arange(cols) * stride_to // stride_from, C.shape[2] - 1)
    return np.ascontiguousarray(C[:, :, idx])


def _fit_hals(A, n, restarts, seed, tol, max_iter, screen, screen_samples, nA2):
    m, T = A.shape
    W, C = _random_starts(A, n, restarts, seed)
    iters = 0
    k = 0
    if not screen:
        loss, W, C, k = _hals(A, W, C, max_iter, tol, nA2)
        iters = k
        method = "extrapolated HALS, every restart to convergence"
    else:
        # Successive halving on every q-th column.
        q = max(1, T // screen_samples)
        As = np.ascontiguousarray(A[:, ::q])
        C = np.ascontiguousarray(C[:, :, ::q])
        nAs2 = float(np.einsum("ij,ij->", As, As))
        while len(W) > 1:
            loss, W, C, k = _hals(As, W, C, 10, 0.0, nAs2)
            iters += k
            keep = np.argsort(loss, kind="stable")[: len(W) // 2]
            W, C = W[keep], C[keep]
        # Converge the survivor coarse-to-fine: strides q // 2, q // 4, ..., 1 (just 1 if q = 1).
        s = q
        while True:
            s_next = s // 2 if s > 1 else 1
            As = np.ascontiguousarray(A[:, ::s_next])
            C = _upsample(C, s, s_next, T)
            nAs2 = float(np.einsum("ij,ij->", As, As))
            loss, W, C, k = _hals(As, W, C, max_iter, tol * (10 if s_next > 1 else 1), nAs2)
            iters += k
            s = s_next
            if s == 1:
                break
        method = ("extrapolated HALS, restarts screened by successive halving"
                  + (f" on every {q}th sample, then refined coarse-to-fine" if q > 1 else ""))
    losses = [_final_loss(A, W[r], C[r]) for r in range(len(W))]
    b = int(np.argmin(losses))
    return W[b], C[b], {"method": method, "iterations": int(iters),
                        "converged": bool(k < max_iter)}


# ----------------------------------------------------------------------------- model order
@dataclass
class SweepResult:
    """Outcome of :func:`sweep`. Lists are over N = 1..n_max (index N - 1)."""

    n: int
    W: np.ndarray
    C: np.ndarray
    rule: str
    r2: list
    vaf: list
    r2_muscle: list
    vaf_muscle: list
    loss: list
    models: list = field(repr=False)  # (W, C, info) per N
    threshold: float = None
    seconds: float = 0.0

    def model(self, n):
        """(W, C, info) of the n-synergy model."""
        return self.models[n - 1]


def choose_order(r2, vaf, rule="slope", threshold=None, n=None):
    """The model order from r2 / vaf curves over N = 1..len(r2) under ``rule``.

    - slope: N with the sharpest change in slope of the r2 curve: the most negative second
      difference r2[N+1] - 2 r2[N] + r2[N-1], N = 2..N_max-1 (thesis 3.4.2).
    - vaf: smallest N with VAF >= threshold (default 0.9); N_max if none.
    - mse: smallest N whose least-squares line through (N..N_max, r2) has a mean squared
      error below threshold (default 1e-4), as musclesyneRgies.
    - fixed: n.
    """
    r2 = np.asarray(r2, dtype=float)
    nmax = len(r2)
    if rule == "fixed":
        if n is None:
            raise SynergistError("rule 'fixed' needs the number of synergies n")
        if not 1 <= int(n) <= nmax:
            raise SynergistError(f"n={n}: outside 1..{nmax}")
        return int(n)
    if rule == "slope":
        if nmax < 3:
            raise SynergistError(f"rule 'slope' needs r2 for at least 3 orders, got {nmax}")
        d2 = r2[2:] - 2 * r2[1:-1] + r2[:-2]  # at N = 2..nmax-1
        return int(np.argmin(d2)) + 2
    if rule == "vaf":
        thr = 0.9 if threshold is None else float(threshold)
        ok = np.nonzero(np.asarray(vaf, dtype=float) >= thr)[0]
        return int(ok[0]) + 1 if len(ok) else nmax
    if rule == "mse":
        thr = 1e-4 if threshold is None else float(threshold)
        for k in range(1, nmax + 1):
            x = np.arange(k, nmax + 1, dtype=float)
            y = r2[k - 1:]
            if len(x) < 2:
                return k
            coef = np.polyfit(x, y, 1)
            if np.mean((np.polyval(coef, x) - y) ** 2) < thr:
                return k
        return nmax
    raise SynergistError(f"rule {rule!r}: unknown model-order rule (choose from {', '.join(RULES)})")


def sweep(A, n_max, rule="slope", restarts=20, seed=0, *, threshold=None, n=None, progress=None,
          **kw):
    """Factorise A for N = 1..n_max and choose N by ``rule`` (see :func:`choose_order`).

    ``threshold``: VAF threshold (rule vaf) or MSE threshold (rule mse); ``n``: rule fixed.
    Other keywords go to :func:`factorise`. Returns a :class:`SweepResult`.
    """
    import time

    t0 = time.perf_counter()
    A = check_matrix(A)
    n_max = _check_n(A, n_max, "n_max")
    if rule not in RULES:
        raise SynergistError(f"rule {rule!r}: unknown model-order rule (choose from {', '.join(RULES)})")
    if rule == "fixed" and (n is None or not 1 <= int(n) <= n_max):
        raise SynergistError(f"n={n}: rule 'fixed' needs 1 <= n <= n_max={n_max}")
    models = []
    for k in range(1, n_max + 1):
        models.append(factorise(A, k, restarts=restarts, seed=seed, **kw))
        if progress is not None:  # progress(done, total) after each order; it may raise to cancel
            progress(k, n_max)
    infos = [mod[2] for mod in models]
    r2 = [i["r2"] for i in infos]
    vaf = [i["vaf"] for i in infos]
    chosen = choose_order(r2, vaf, rule, threshold, n)
    W, C, _ = models[chosen - 1]
    return SweepResult(n=chosen, W=W, C=C, rule=rule, r2=r2, vaf=vaf,
                       r2_muscle=[i["r2_muscle"] for i in infos],
                       vaf_muscle=[i["vaf_muscle"] for i in infos],
                       loss=[i["loss"] for i in infos], models=models, threshold=threshold,
                       seconds=time.perf_counter() - t0)
