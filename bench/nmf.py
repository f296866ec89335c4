"""Benchmark: a full NMF sweep N = 1..6 x 20 restarts on a 6 x 18,000 envelope matrix.

The matrix: 10 demo subjects x 18 throws = 180 trials, raw EMG (1 kHz) made by the demo
generator, through the EMG chain (thesis defaults) and time-normalised to 100 samples each.
Peer: scikit-learn NMF(solver="cd", init="random", tol=1e-6, max_iter=1000), the same sweep
(best of 20 random_state per N). Prints both times, the ratio and both best losses per N.
Run: .venv/bin/python bench/nmf.py [--quick]   (--quick: sklearn on N = 2 and 5 only)
"""

import sys
import time
import warnings
from types import SimpleNamespace

import numpy as np

from synergist.demo import data as demo_data
from synergist.analysis import emg, nmf

SEED = 0


def envelope_matrix(subjects=10, seed=SEED):
    trials = []
    for s in range(subjects):
        _, planted = demo_data.make_trials(seed + s)
        rng = np.random.default_rng([seed, s, 1])
        for tr in planted:
            raw = demo_data.raw_emg(tr["A"], rng)
            trials.append(SimpleNamespace(name=tr["name"], condition=tr["condition"], subject=f"S{s:02d}",
                                          data=raw, rate=demo_data.EMG_RATE_HZ,
                                          muscles=demo_data.MUSCLES, t0_s=0.0))
    envs, _ = emg.process(trials, emg.Settings(time_samples=100))
    return np.concatenate([e.data for e in envs], axis=1)


def sklearn_sweep(A, ns, restarts=20):
    from sklearn.decomposition import NMF

    best = {}
    for n in ns:
        losses = []
        for r in range(restarts):
            model = NMF(n, solver="cd", init="random", tol=1e-6, max_iter=1000, random_state=r)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                Wt = model.fit_transform(A.T)
            losses.append(float(np.sum((A.T - Wt @ model.components_) ** 2)))
        best[n] = min(losses)
    return best


def main():
    quick = "--quick" in sys.argv
    A = envelope_matrix()
    print(f"A: {A.shape[0]} x {A.shape[1]} (seed {SEED})")
    ns = list(range(1, 7))
    times, cpu = [], []
    for _ in range(3):
        t, c = time.perf_counter(), time.process_time()
        ours = {n: nmf.factorise(A, n, restarts=20, seed=SEED)[2]["loss"] for n in ns}
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    t_ours = float(np.median(times))
    sk_ns = [2, 5] if quick else ns
    t = time.perf_counter()
    peer = sklearn_sweep(A, sk_ns)
    t_peer = time.perf_counter() - t
    t_ours_same = t_ours if not quick else None
    print(f"{'N':>2} {'synergist loss':>16} {'sklearn loss':>16} {'rel. diff':>10}")
    for n in ns:
        p = peer.get(n)
        diff = f"{(ours[n] - p) / p:+.2e}" if p else ""
        print(f"{n:>2} {ours[n]:16.6f} {p if p is not None else float('nan'):16.6f} {diff:>10}")
    print(f"synergist sweep N=1..6 x 20 restarts: median of 3 runs {t_ours:.3f} s ({', '.join(f'{x:.3f}' for x in times)}; "
          f"CPU time, all threads: median {np.median(cpu):.3f} s)")
    if quick:
        t1 = time.perf_counter()
        for n in sk_ns:
            nmf.factorise(A, n, restarts=20, seed=SEED)
        t_sub = time.perf_counter() - t1
        print(f"sklearn N={sk_ns} x 20 restarts: {t_peer:.2f} s; synergist same N: {t_sub:.3f} s; "
              f"ratio {t_peer / t_sub:.1f}x")
    else:
        print(f"sklearn  sweep N=1..6 x 20 restarts: {t_peer:.2f} s")
        print(f"ratio sklearn / synergist: {t_peer / t_ours_same:.1f}x")
        worse = [n for n in ns if ours[n] > peer[n] * (1 + 1e-9)]
        print("loss: synergist <= sklearn for every N" if not worse else f"loss: synergist higher at N = {worse}")


if __name__ == "__main__":
    main()
