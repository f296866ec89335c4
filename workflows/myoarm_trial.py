"""One trial through MyoArm: synergies + marker targets -> adaptation -> c_i keys (bpy-free).

:func:`run` is what the CLI (``--model myoarm``) and ``bench/myoarm.py`` call:

1. the muscle map of the synergies' channels onto MyoArm (``muscle_map``);
2. r^2 per DoF of the EMG-driven, published model ("before");
3. ``rounds`` rounds of: the bounded group scalings (``adapt``) for the current c_i, then the
   keyframe optimisation of the c_i keys (``optimise``, marching start on the first round)
   with the adapted model (the march screened and repeated, see ``optimise.KeyProblem.march``:
   on the shared upper-limb trial a single unscreened march left the elbow on its extension
   limit in some settings, r^2 0.03); the r^2 after the first adaptation and after the optimisation of
   the best round (lowest objective; each round re-adapts from the published values, so a
   later round can be worse) are reported, with that round's fitted values beside the
   published ones.

Synergies are rescaled first so that every c_i peaks at 1 (W columns times the same factor:
a = W c is unchanged), because the keys are bounded to [0, 1]. A trial without EMG (the
pitches) starts from constant keys ``c_start``.
"""

import time

import numpy as np

from ..errors import SynergistError
from ..sim import keys as K
from ..sim.myoarm import adapt as MA
from ..sim.myoarm.arm import MyoArm
from ..sim.myoarm import moment_arms
from ..sim.myoarm import optimise as MO
from ..sim.myoarm import simulate as MS
from ..sim.myoarm.spec import DOFS

PASSIVE_WEIGHT = 0.1  # default weight of a DoF that no synergy-driven muscle crosses (moment_arms)


def normalise(W, C):
    """(W', C', scale): c_i' = c_i / max c_i and w_i' = w_i max c_i (a = W C unchanged)."""
    W, C = np.asarray(W, dtype=float), np.asarray(C, dtype=float)
    scale = np.maximum(C.max(axis=1), 1e-12)
    return W * scale[None], C / scale[:, None], scale


def synergies_from(path, n=2, seed=0, restarts=20, channels="EMG"):
    """(channel names, W, C at 100 Hz, rate) from the EMG of a recording (analysis.pipeline)."""
    from ..analysis import pipeline

    trials, excluded = pipeline.load_trials([str(path)], channels=channels)
    res = pipeline.extract(trials, n=n, restarts=restarts, seed=seed, excluded=excluded)
    return list(res.muscles), np.asarray(res.W), np.asarray(res.trials[0].C), float(res.trials[0].rate)


def run(arm, channels, W, C, targets, *, key_step=10, weights=None, rounds=2, adapt_iter=6, opt_iter=10,
        march=True, lookahead=20, threads=2, seed=0, c_start=0.2, map_settings=None, adapt_first=True,
        remarch=False, progress=None, c_max="saturate", march_iter=6, window=4, screen=24, march_passes=2):
    """Adapt and optimise MyoArm (``arm``: a ``sim.myoarm.arm.MyoArm``, ``sim.arm.load_arm("myoarm")``) on one trial.

    ``channels`` / ``W`` (channels x N) / ``C`` (N x T at targets.rate_hz, or None for
    constant starting keys ``c_start``); ``targets``: :class:`targets.Targets`;
    ``weights`` per DoF; ``adapt_first`` False: the first round optimises the keys on the
    published model before any adaptation (the EMG-driven start can be too far off for the
    scalings to mean much); ``c_max``: the keys' upper bounds, "saturate" (default:
    1 / max_j W'_ji, so each synergy can drive its strongest channel's muscles to full
    excitation), None (1: the recorded peak) or (N,) values >= 1; ``remarch``: march again on every round's adapted model (else the
    first round only); ``screen`` candidate starting levels per marching window and
    ``march_passes`` passes of the march (``optimise.optimise_keys``). ``weights`` default 1
    per DoF, ``PASSIVE_WEIGHT`` for a DoF no synergy-driven muscle crosses
    (``moment_arms.passive_dofs``: the report's ``passive_dofs``), 0 for a prescribed one.
    Returns a JSON-ready report dict."""
    if not isinstance(arm, MyoArm):
        raise SynergistError(f"myoarm pipeline: the arm must be MyoArm (sim.arm.load_arm('myoarm')), "
                             f"not {type(arm).__name__}")
    t_all = time.perf_counter()
    W = np.asarray(W, dtype=float)
    T = targets.q.shape[0]
    if C is None:
        C = np.full((W.shape[1], T), float(c_start))
        W_n, C_n, scale = W, C, np.ones(W.shape[1])
    else:
        C = np.asarray(C, dtype=float)
        if C.shape[0] != W.shape[1]:
            raise SynergistError(f"myoarm pipeline: C has {C.shape[0]} synergies, W {W.shape[1]}")
        T = min(T, C.shape[1])
        W_n, C_n, scale = normalise(W, C[:, :T])
    kin = MS.info(arm.model).kinematic
    mmap = arm.muscle_map(channels, map_settings)
    # prescribed DoF follow the markers: nothing to fit there; passive ones (no synergy-driven
    # muscle crosses them) get PASSIVE_WEIGHT unless the caller weighs them
    passive = moment_arms.passive_dofs(arm.model, mmap, W_n, kin)
    given = dict(weights or {})
    weights = {**{d: 1.0 for d in DOFS}, **{d: PASSIVE_WEIGHT for d in passive if d not in given}, **given,
               **{d: 0.0 for d in kin}}
    frames = targets.frames[targets.frames < T]
    if frames.size < 2:
        raise SynergistError("myoarm pipeline: fewer than 2 frames with all seven target angles")
    base = targets.base
    if base is not None and base.n_frames != T:
        base = base.head(T)
    q0 = targets.q[frames[0]]
    qt = targets.q[:T]
    u0 = mmap.excitations(W_n, C_n)
    q_pub = MS.simulate(arm.model, u0, targets.rate_hz, q0, base=base).q
    r2_before = MO.r2_at(q_pub, frames, qt[frames])
    if isinstance(c_max, str) and c_max == "saturate":
        c_max = np.maximum(1.0, 1.0 / np.maximum(W_n.max(axis=0), 1e-6))
    kf = K.key_grid(T, key_step)
    values = C_n[:, kf].copy()
    model = arm.model
    history, ad_first, opt, best = [], None, None, None
    t_adapt = t_opt = 0.0
    for r in range(int(rounds)):
        C_cur = C_n if opt is None else opt.C
        t0 = time.perf_counter()
        if r > 0 or adapt_first:
            ad = MA.adapt(arm.model, mmap.excitations(W_n, C_cur), qt, targets.rate_hz, q0=q0, base=base,
                          weights=weights, max_iter=adapt_iter, threads=threads, seed=seed, frames=frames)
            ad_first = ad_first or ad
            model = ad.model
        else:
            ad = MA.adapt(arm.model, u0, qt, targets.rate_hz, q0=q0, base=base, weights=weights, max_iter=0,
                          threads=threads, seed=seed, frames=frames)  # the published values, reported
        t_adapt += time.perf_counter() - t0
        t0 = time.perf_counter()
        opt = MO.optimise_keys(model, mmap, W_n, kf, values, frames, qt[frames], targets.rate_hz, T, weights,
                               C_orig=C_n, q0=q0, base=base, max_iter=opt_iter, threads=threads, seed=seed,
                               march=march and (r == 0 or remarch), lookahead=lookahead, c_max=c_max,
                               march_iter=march_iter, window=window, screen=screen, march_passes=march_passes,
                               progress=None if progress is None else
                               (lambda f, m, r=r: progress((r + f) / rounds, f"round {r + 1}: {m}")))
        t_opt += time.perf_counter() - t0
        values = opt.key_values
        if best is None or opt.objective_after < best[0].objective_after:
            best = (opt, ad, model, r + 1)
        history.append({"round": r + 1, "scalings": ad.scalings, "r2_after_adaptation": ad.r2_after,
                        "r2_after_optimisation": opt.r2_after, "objective": opt.objective_after, "adapt_s": ad.seconds,
                        "optimise_s": opt.seconds})
    ad_first = ad_first or ad
    # the round with the lowest objective (same targets, weights and regularisation in every round)
    opt, ad, model, best_round = best
    w = opt.weights
    rows = [{"dof": d, "drive": "kinematic" if d in kin else "passive" if d in passive else "muscles", "weight": w[d], "r2_before": r2_before[d], "r2_after_adaptation": ad_first.r2_after[d],
             "r2_after_optimisation": opt.r2_after[d]} for d in DOFS]
    return {
        "model": arm.summary(), "muscle_map": mmap.report(), "synergy_scale": scale.tolist(),
        "frames": int(T), "target_frames": int(frames.size), "rate_hz": targets.rate_hz,
        "keys_per_curve": int(len(kf)), "table": rows, "kinematic_dofs": list(kin),
        "muscle_driven_dofs": [d for d in DOFS if d not in kin], "passive_dofs": list(passive),
        "r2_before": r2_before,
        "r2_after_adaptation": ad_first.r2_after, "r2_after_optimisation": opt.r2_after,
        "parameters": ad.report, "rounds": history, "best_round": best_round, "target_notes": list(targets.notes),
        "seconds": {"adapt": t_adapt, "optimise": t_opt, "total": time.perf_counter() - t_all},
        "c_max": None if c_max is None else np.asarray(c_max, dtype=float).tolist(),
        "seed": int(seed), "key_frames": kf.tolist(), "key_values": opt.key_values.tolist(),
        "q": opt.q, "C": opt.C, "W": W_n, "adapted_model": model,
    }
