"""Benchmark: coefficient re-optimisation of one demo throw, both methods, in one run.

Prints the median wall time (s) over repeats and the r^2 per DoF for
- the keyframe method (keys every 10 frames, tangent-linear Jacobian) with dense targets
  (every frame) and with sparse targets (every 10 frames), 2 planted synergies;
- its peer: the same problem with mujoco.minimize's own finite-difference Jacobian
  (one batched multithreaded rollout of n + 1 throws per Jacobian);
- the keyframe method with 5 synergies from NMF of the demo's noisy EMG envelopes;
- the thesis's per-step method + activation filter (Eq 4.9-4.13), with direct activations as
  in the thesis, and once driving MuJoCo's activation dynamics instead (it diverges);
and the ratios: keyframe vs peer, and vs the thesis's 8 h (2 synergies) / 12 h (5 synergies).
Start: the planted coefficients 80 ms late, rescaled and noisy (seed 0); targets: the
planted motion. Run: ``.venv/bin/python bench/optimise.py [--repeats 3]``.
"""

import argparse
import os
import statistics
import time

import numpy as np

from synergist.demo.data import DEMO_TRIAL
from synergist.workflows.reoptimise import perturb_coefficients
from synergist.demo import data as demo_data
from synergist.analysis import emg, nmf
from synergist.sim import keys as K
from synergist.demo import targets as demo_targets
from synergist.sim.thesis import description, model, optimise, stepwise

SEED = 0


def nmf5(trials, seed=SEED):
    rng = np.random.default_rng([seed, 1])
    env = [emg.envelope(demo_data.raw_emg(t["A"], rng), demo_data.EMG_RATE_HZ)[0][:, :t["A"].shape[1]]
           for t in trials]
    A = np.concatenate(env, axis=1)
    A *= np.concatenate([t["A"] for t in trials], axis=1).max() / A.max()
    W5, C5, _ = nmf.factorise(A, 5, restarts=4, seed=seed)
    return W5, C5


def fmt(r2):
    return " ".join(f"{d} {v:.4f}" for d, v in r2.items())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    W, trials = demo_data.make_trials(SEED)
    k = next(i for i, t in enumerate(trials) if t["name"] == DEMO_TRIAL)
    C = trials[k]["C"]
    T = C.shape[1]
    q_t = demo_targets.target_angles(W, C)
    arm = model.build_model(description.default_description())
    C0 = perturb_coefficients(C, SEED)
    kf = K.key_grid(T, 10)
    dense, sparse = np.arange(T), np.arange(0, T, 10)
    W5, C5 = nmf5(trials)
    C5_start = np.clip(C5[:, k * T:(k + 1) * T], 0.0, 1.0)
    print(f"demo throw {DEMO_TRIAL}: {T} frames at 100 Hz, {len(kf)} keys per curve, seed {SEED}, "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")

    cases = [
        ("keyframes, 2 syn, dense targets", lambda: optimise.optimise_keys(
            arm, W, kf, C0[:, kf], dense, q_t, q_reference=q_t), args.repeats),
        ("keyframes, 2 syn, targets every 10 frames", lambda: optimise.optimise_keys(
            arm, W, kf, C0[:, kf], sparse, q_t[sparse], q_reference=q_t), args.repeats),
        ("peer: keyframes with FD Jacobian, 2 syn, dense", lambda: optimise.optimise_keys(
            arm, W, kf, C0[:, kf], dense, q_t, optimise.OptimiseSettings(jacobian="fd"), q_reference=q_t), 1),
        ("keyframes, 5 syn (NMF), dense targets", lambda: optimise.optimise_keys(
            arm, W5, kf, C5_start[:, kf], dense, q_t, q_reference=q_t), args.repeats),
        ("stepwise (thesis Eq 4.9-4.13), 2 syn", lambda: stepwise.optimise_stepwise(
            arm, W, C0, dense, q_t), args.repeats),
        ("stepwise through MuJoCo act. dynamics, 2 syn", lambda: stepwise.optimise_stepwise(
            arm, W, C0, dense, q_t, direct=False), 1),
    ]
    medians = {}
    for name, fn, reps in cases:
        times, res = [], None
        for _ in range(reps):
            t0 = time.perf_counter()
            res = fn()
            times.append(time.perf_counter() - t0)
        med = statistics.median(times)
        medians[name] = med
        before = getattr(res, "r2_dense_before", None) or res.r2_before
        after = getattr(res, "r2_dense_after", None) or res.r2_after
        extra = (f"{res.iterations} iterations, {res.rollouts:.0f} throw-equivalents"
                 if hasattr(res, "iterations") else f"{res.evaluations} one-interval simulations")
        print(f"{name:<48} median {med:6.2f} s over {reps}  r2 before: {fmt(before)}")
        print(f"{'':<48} r2 after (every frame): {fmt(after)}  ({extra})")
        if hasattr(res, "r2_raw"):
            print(f"{'':<48} r2 before the filter: {fmt(res.r2_raw)}; filtered C through MuJoCo's "
                  f"activation dynamics: {fmt(res.r2_after_mujoco)}")
    kd = medians["keyframes, 2 syn, dense targets"]
    print(f"ratio peer FD / keyframes (2 syn, dense): "
          f"{medians['peer: keyframes with FD Jacobian, 2 syn, dense'] / kd:.1f}x")
    print(f"ratio thesis 8 h / keyframes (2 syn, dense): {8 * 3600 / kd:,.0f}x; "
          f"thesis 12 h / keyframes (5 syn): "
          f"{12 * 3600 / medians['keyframes, 5 syn (NMF), dense targets']:,.0f}x; "
          f"thesis 8 h / stepwise: {8 * 3600 / medians['stepwise (thesis Eq 4.9-4.13), 2 syn']:,.0f}x")


if __name__ == "__main__":
    main()
