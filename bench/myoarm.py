"""Benchmark of MyoArm (issue 12), side by side in one run; prints medians and ratios.

Clip: a 2 s window (frames 100..299 at 100 Hz) of the shared upper-limb trial
``../shared/data/real/markers_analogs.c3d``: 13 EMG channels -> 2 synergies (analysis.pipeline,
seed 0), targets and trunk from its markers (analysis.angles -> sim.myoarm.targets).

1. one 2 s throw through ``sim.myoarm.simulate.simulate`` vs one bare ``mujoco.rollout``
   call of the same compiled model with prebuilt controls (ratio), for the fast MyoArm
   (locked fingers and girdle, no hand muscles, no contacts, 5 ms) and the fuller one
   (coupled girdle, wrist-crossing finger muscles, 2 ms), and the fast one unpruned (every site and
   geom of myo-sim's model, as before issue 20; ``sim/myoarm/prune.py``);
2. batched rollouts: 32 throws through ``simulate_batch`` on 2 threads vs the same 32 one by one;
3. adaptation (bounded group scalings, 6 iterations) on the clip;
4. keyframe optimisation of the c_i (2 synergies, keys every 10 frames = 20 per curve, all 7
   DoF) on planted targets (a MyoArm throw from known keys, start perturbed) and on the real
   clip (all 7 muscle-driven, and the thesis protocol: 4 DoF prescribed from the markers, 3
   muscle-driven), beside the thesis arm's ``sim.thesis.optimise.optimise_keys`` (3 DoF) on the same clip.
Goal: optimisation <= 10 s on this 2-core machine (the thesis: 8 h); issue 20's goal for the real
clip is 2 s. The real clip also runs with the settings before issue 20 (unpruned build, trial points
one by one: old/new ratio), and is
re-optimised after a small edit (one key +0.05) warm (``optimise_keys(warm=...)``, as Blender's
Optimise does after a nudge) beside cold (march + global) from the same keys.
Run: ``.venv/bin/python bench/myoarm.py [--repeats 3]``.
"""

import argparse
import os
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the folder holding the package
warnings.simplefilter("ignore")

import copy  # noqa: E402

import mujoco  # noqa: E402
import mujoco.rollout  # noqa: E402

from synergist.analysis import angles  # noqa: E402
from synergist.sim import keys as K  # noqa: E402
from synergist.sim.arm import load_arm  # noqa: E402
from synergist.sim.myoarm import adapt as MA  # noqa: E402
from synergist.sim.myoarm import base as Ba  # noqa: E402
from synergist.sim.myoarm import optimise as MO  # noqa: E402
from synergist.workflows import myoarm_trial as P  # noqa: E402
from synergist.sim.myoarm import simulate as MS  # noqa: E402
from synergist.sim.myoarm import spec as Sp  # noqa: E402
from synergist.sim.myoarm import targets as Tg  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real" / "markers_analogs.c3d"
CLIP = slice(100, 300)
SEED = 0
FAST = dict(girdle="locked", hand_muscles="none", timestep_s=0.005)
FULL = dict(girdle="coupled", hand_muscles="wrist", timestep_s=0.002)
KINEMATIC = ("elv_angle", "shoulder_rot", "pro_sup", "deviation")


def med(fn, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def clip_inputs(arm, ch, W, C, ja):
    tg = Tg.from_angles(ja, arm.model)
    Wn, Cn, _ = P.normalise(W, C)
    Cc = Cn[:, CLIP]
    b = tg.base
    base = Ba.BaseTrajectory(b.rate_hz, b.qpos[CLIP], b.qvel[CLIP], b.qacc[CLIP])
    q = tg.q[CLIP]
    frames = np.flatnonzero(np.all(np.isfinite(q), axis=1))
    return Wn, Cc, base, q, frames


def fmt(r2):
    return " ".join(f"{k} {v:.3f}" for k, v in r2.items())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    R = max(1, args.repeats)
    ch, W, C, _ = P.synergies_from(DATA, n=2, seed=SEED, restarts=5)
    ja = angles.from_c3d(str(DATA))
    print(f"# bench/myoarm.py  mujoco {mujoco.__version__}  cpus {os.cpu_count()}  seed {SEED}  "
          f"clip frames {CLIP.start}..{CLIP.stop - 1} of {DATA.name} (2 s, 100 Hz)  repeats {R}")

    # 1. one throw: simulate() vs a bare rollout of the same compiled model
    arms = {}
    for label, opts in (("fast", FAST), ("full", FULL), ("fast unpruned", FAST)):
        t0 = time.perf_counter()
        arm = load_arm("myoarm", **opts)
        if label.endswith("unpruned"):  # before issue 20: every site and geom of myo-sim's model posed each step
            arm = type(arm)(Sp.build(Sp.Options(**opts), cache=False, prune=False)[0], arm.options, arm.removed)
        build_s = time.perf_counter() - t0
        arms[label] = arm
        Wn, Cc, base, q, frames = clip_inputs(arm, ch, W, C, ja)
        mm = arm.muscle_map(ch)
        u = mm.excitations(Wn, Cc)
        q0 = q[frames[0]]
        m = arm.model
        inf = MS.info(m)
        ctrl = MS.controls(m, u[None], base, 100.0)
        state0 = MS.initial_state(m, q0, None, u[:1], base)
        data = mujoco.MjData(m)
        out = np.empty((1, ctrl.shape[1], inf.nstate))
        pool = mujoco.rollout.Rollout(nthread=0)
        t_sim, _ = med(lambda: MS.simulate(m, u, 100.0, q0, base=base), 5 * R)
        nstep = ctrl.shape[1]
        t_bare, _ = med(lambda: pool.rollout([m], [data], state0, ctrl, nstep=nstep, state=out, skip_checks=True), 5 * R)
        print(f"throw {label} ({m.nq} qpos, {m.nsite} sites, {m.ngeom} geoms, {len(inf.muscles)} muscles, {m.opt.timestep * 1e3:g} ms, {nstep} steps; "
              f"build {build_s:.2f} s): simulate {t_sim * 1e3:.1f} ms  bare rollout {t_bare * 1e3:.1f} ms  "
              f"ratio {t_sim / t_bare:.2f}  ({t_bare / nstep * 1e6:.1f} us/step, {2.0 / t_sim:.0f}x real time)")

    # 2. batched rollouts on 2 threads
    arm = arms["fast"]
    Wn, Cc, base, q, frames = clip_inputs(arm, ch, W, C, ja)
    mm = arm.muscle_map(ch)
    u = mm.excitations(Wn, Cc)
    q0 = q[frames[0]]
    rng = np.random.default_rng(SEED)
    ub = np.clip(u[None] * rng.uniform(0.8, 1.2, (32, 1, 1)), 0, 1)
    t_b, _ = med(lambda: MS.simulate_batch(arm.model, ub, 100.0, q0, base=base, threads=2), R)
    t_s, _ = med(lambda: [MS.simulate(arm.model, x, 100.0, q0, base=base) for x in ub], R)
    steps = 32 * (u.shape[0] - 1) * MS.steps_per_sample(arm.model, 100.0)
    print(f"batch 32 throws: 2 threads {t_b:.3f} s ({steps / t_b / 1e6:.2f} M steps/s)  one by one {t_s:.3f} s  "
          f"ratio {t_s / t_b:.2f}")

    # 3. adaptation on the clip
    t_a, ad = med(lambda: MA.adapt(arm.model, u, q, 100.0, q0=q0, base=base, max_iter=6, frames=frames), R)
    print(f"adaptation ({len(ad.scalings)} groups x 2 scalings, {ad.iterations} iterations, {ad.rollouts} rollouts): "
          f"{t_a:.2f} s  r2 before {fmt(ad.r2_before)}  after {fmt(ad.r2_after)}  bounds hit {len(ad.report['bounds_hit'])}")

    # 4. keyframe optimisation: planted, real clip, thesis arm on the clip
    T = u.shape[0]
    kf = K.key_grid(T, 10)
    t = np.arange(T) / 100.0
    true = np.vstack([0.3 + 0.25 * np.sin(2 * np.pi * t[kf] / 2), 0.25 + 0.2 * np.cos(2 * np.pi * t[kf] / 1.3)])
    Cp = np.vstack([K.curve_from_keys(kf, true[i], np.arange(T)) for i in range(2)])
    qp = MS.simulate(arm.model, mm.excitations(Wn, Cp), 100.0, q0, base=base).q
    start = np.clip(true + np.random.default_rng(SEED).normal(0, 0.05, true.shape), 0, 1)
    t_p, op = med(lambda: MO.optimise_keys(arm.model, mm, Wn, kf, start, np.arange(T), qp, n_frames=T, q0=q0,
                                           base=base, max_iter=15), R)
    print(f"keyframes planted ({len(kf)} keys/curve, 2 synergies, 7 DoF): {t_p:.2f} s  {op.iterations} iterations  "
          f"{op.rollouts:.0f} throw-equivalents  r2 min before {min(op.r2_before.values()):.3f} "
          f"after {min(op.r2_after.values()):.4f}")
    t_r, orl = med(lambda: MO.optimise_keys(ad.model, mm, Wn, kf, Cc[:, kf], frames, q[frames], n_frames=T,
                                            q0=q0, base=base, max_iter=15, C_orig=Cc, march=True, lookahead=20), R)
    print(f"keyframes real clip (adapted MyoArm, march + global): {t_r:.2f} s  {orl.iterations} iterations  "
          f"{orl.rollouts:.0f} throw-equivalents\n  r2 before {fmt(orl.r2_before)}\n  r2 after  {fmt(orl.r2_after)}")
    # the animator's re-optimisation after a small edit (c_1's middle key +0.05): warm from the last
    # solve (sim.myoarm.optimise.WarmStart: its Jacobian and regulariser, no march) vs cold (march + global)
    v = orl.key_values.copy()
    v[0, v.shape[1] // 2] = min(1.0, v[0, v.shape[1] // 2] + 0.05)
    again = dict(n_frames=T, q0=q0, base=base, max_iter=15, C_orig=Cc, march=True, lookahead=20)
    t_w, ow = med(lambda: MO.optimise_keys(ad.model, mm, Wn, kf, v, frames, q[frames], warm=orl.warm, **again), R)
    t_c, oc = med(lambda: MO.optimise_keys(ad.model, mm, Wn, kf, v, frames, q[frames], **again), R)
    print(f"  re-optimise after a small edit (c_1's middle key +0.05): warm {t_w:.2f} s  {ow.rollouts:.0f} "
          f"throw-equivalents  objective {ow.objective_before:.4g} -> {ow.objective_after:.4g}; cold (march + global) "
          f"{t_c:.2f} s  {oc.rollouts:.0f}  -> {oc.objective_after:.4g}; cold/warm {t_c / t_w:.2f}; issue 20's goal 2 s: "
          f"{'met' if t_w <= 2 else 'missed'} ({t_w:.2f} s)")
    # the same before issue 20's changes: mujoco.minimize's Levenberg-Marquardt (regulariser step 10^0.1, the march's
    # windows on its own difference Jacobians, the global solve's trial points one by one), difference columns in 4
    # locality groups, on the unpruned build (the batched PCHIP and the warm-started columns stay: same values)
    full = MA.apply(copy.deepcopy(arms["fast unpruned"].model), ad.scalings, MA.published(arms["fast unpruned"].model))
    t_o, old = med(lambda: MO.optimise_keys(full, mm, Wn, kf, Cc[:, kf], frames, q[frames], n_frames=T,
                                            q0=q0, base=base, max_iter=15, C_orig=Cc, march=True, lookahead=20,
                                            groups=4, march_method="lm", ahead=1), R)
    print(f"  old method (unpruned build, 4 groups, the march by mujoco.minimize LM on its difference Jacobians, "
          f"trial points one by one): {t_o:.2f} s  "
          f"{old.rollouts:.0f} throw-equivalents  objective {old.objective_after:.4g} (new {orl.objective_after:.4g}); "
          f"old/new {t_o / t_r:.2f}; issue 20's goal 2 s: {'met' if t_r <= 2 else 'missed'} ({t_r:.2f} s)")
    # the same clip under the thesis protocol (METHOD.md 6: elv_angle, shoulder_rot, pro_sup, deviation follow
    # the markers; shoulder_elv, elbow_flexion, flexion muscle-driven), published muscles, keys up to 1 / max W
    karm = load_arm("myoarm", kinematic=KINEMATIC, **FAST)
    kWn, kCc, kbase, kq, kframes = clip_inputs(karm, ch, W, C, ja)
    kmm = karm.muscle_map(ch)
    kw = {**{d: 0.0 for d in KINEMATIC}, "elbow_flexion": 2.0, "flexion": 0.1}
    c_max = np.maximum(1.0, 1.0 / kWn.max(axis=0))
    t_k, ok_ = med(lambda: MO.optimise_keys(karm.model, kmm, kWn, kf, kCc[:, kf], kframes, kq[kframes], n_frames=T,
                                            q0=kq[kframes[0]], base=kbase, max_iter=15, C_orig=kCc, march=True,
                                            lookahead=20, weights=kw, c_max=c_max), R)
    print(f"keyframes real clip, thesis protocol (3 DoF muscle-driven, 4 prescribed; published MyoArm, march + "
          f"global): {t_k:.2f} s  {ok_.iterations} iterations  {ok_.rollouts:.0f} throw-equivalents\n"
          f"  r2 before {fmt(ok_.r2_before)}\n  r2 after  {fmt(ok_.r2_after)}")
    from synergist.sim.thesis import optimise as TO

    thesis = load_arm("thesis")
    Wt = thesis.muscle_map(ch).weights(Wn)
    qt3, _ = angles.thesis_targets(ja)
    qt3 = np.asarray(qt3).T[CLIP]
    settings = TO.OptimiseSettings(max_iter=15) if hasattr(TO, "OptimiseSettings") else None
    t_t, ot = med(lambda: TO.optimise_keys(thesis.model, Wt, kf, Cc[:, kf], np.arange(T), qt3, settings,
                                           n_frames=T, C_orig=Cc), R)
    print(f"keyframes thesis arm, same clip (3 DoF, tangent-linear Jacobian): {t_t:.2f} s  {ot.iterations} iterations"
          f"  r2 before {fmt(ot.r2_before)}  after {fmt(ot.r2_after)}")
    print(f"ratios: MyoArm planted / thesis {t_p / t_t:.1f}x; MyoArm real / thesis {t_r / t_t:.1f}x; "
          f"goal 10 s: planted {'met' if t_p <= 10 else 'missed'} ({t_p:.1f} s), real clip "
          f"{'met' if t_r <= 10 else 'missed'} ({t_r:.1f} s), real clip thesis protocol "
          f"{'met' if t_k <= 10 else 'missed'} ({t_k:.1f} s); "
          f"vs the thesis's 8 h: {8 * 3600 / t_p:.0f}x")


if __name__ == "__main__":
    main()
