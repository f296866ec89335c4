"""Re-optimise one throw's synergy coefficients, the thesis's Table 4.2 pipeline (bpy-free).

:func:`optimise_throw` scores the start (before and after adaptation) and runs the keyframe
method (``sim.thesis.optimise``) and/or the thesis's per-step method (``sim.thesis.stepwise``); it reports
r^2 per DoF at each stage, the cross-correlation of each c_i with its new curve (Fig 4.15)
and the wall times. :func:`perturb_coefficients` moves a start away from the planted C (the
demo's and ``synergist optimise``'s default start).

:func:`optimise_coefficients` is the one computation behind Blender's Optimise operator
(``addon/scene/optimise.compute``) and ``synergist optimise --blend`` (both gather their inputs
with ``addon/scene/optimise.gather``); :func:`scene_report` turns its result into the verb's
JSON. Every method keeps the c_i close to the given dense start curves ``C`` (``C_orig``).
"""

import numpy as np

from ..errors import SynergistError

THESIS_HOURS = {2: 8.0, 5: 12.0}  # thesis 4.5: MATLAB wall time for one throw (h)


def perturb_coefficients(C, seed=0):
    """Start coefficients away from ``C`` (N x T at 100 Hz): 80 ms late, each c_i scaled by a
    seeded factor in [0.75, 1.3], plus 0.03 seeded noise, clipped to [0, 1]."""
    rng = np.random.default_rng([seed, 6])
    scale = rng.uniform(0.75, 1.3, size=(C.shape[0], 1))
    out = np.roll(C, 8, axis=1) * scale + 0.03 * rng.standard_normal(C.shape)
    return np.clip(out, 0.0, 1.0)


def curves_report(C_start, C_new, rate_hz):
    from ..sim import xcorr

    peaks = xcorr.xcorr_report(C_start, C_new, rate_hz)
    lags_s, _ = xcorr.xcorr(C_start[0], C_new[0], rate_hz)
    return {"xcorr_peak": peaks["peak"], "xcorr_lag": peaks["lag_s"],
            "xcorr_lag_fraction": peaks["lag_fraction"],
            "xcorr": {"lags_s": [round(float(x), 4) for x in lags_s],
                      "r": [[round(float(v), 5) for v in xcorr.xcorr(a, b, rate_hz)[1]]
                            for a, b in zip(C_start, C_new)]}}


def optimise_throw(desc, W, C_start, target_idx, target_q, rate_hz=100.0, methods=("keyframes",),
                   key_step=10, weights=None, reg_orig=None, reg_effort=None, max_iter=None,
                   desc_initial=None, seed=0, threads=2, progress=None, cancel=None):
    """Optimise one throw's coefficients on the arm ``desc``; returns a JSON-ready dict.

    ``W`` (6 x N), ``C_start`` (N x T) at ``rate_hz`` (Hz); ``target_idx`` (M,) frames and
    ``target_q`` (M x 3) rad; ``methods`` a subset of ("keyframes", "stepwise");
    ``desc_initial`` the arm before adaptation (for the first row of Table 4.2; default
    ``desc``). Keys: every ``key_step`` frames (and the last frame); the keyframe method keeps
    the c_i close to the dense ``C_start`` (``C_orig``), as :func:`optimise_coefficients` does.
    """
    from ..sim import keys as K
    from ..sim.thesis import model as Mo
    from ..sim.thesis import optimise, simulate, stepwise

    W, C_start = np.asarray(W, dtype=float), np.asarray(C_start, dtype=float)
    T = C_start.shape[1]
    idx, tq = np.asarray(target_idx, dtype=int), np.asarray(target_q, dtype=float)
    bad = [m for m in methods if m not in ("keyframes", "stepwise")]
    if bad or not methods:
        raise SynergistError(f"optimise: unknown method(s) {bad} (choose keyframes, stepwise)")
    if not isinstance(key_step, int) or key_step < 1:
        raise SynergistError(f"optimise: key step {key_step!r} must be a positive whole number of frames")
    arm = Mo.build_model(desc)
    q0 = tq[int(np.flatnonzero(idx == 0)[0])] if 0 in idx else None

    def r2_of(model, C):
        q = simulate.simulate(model, simulate.activations_from_synergies(W, C), rate_hz, q0=q0).q
        return optimise.r2_at(q, idx, tq)

    table = [{"stage": "initial synergies",
              **r2_of(Mo.build_model(desc_initial) if desc_initial is not None else arm, C_start)},
             {"stage": "after parameter adaptation" if desc_initial is not None
              else "initial synergies (no adaptation)", **r2_of(arm, C_start)}]
    out = {"seed": int(seed), "rate_hz": float(rate_hz), "n_synergies": int(W.shape[1]),
           "n_frames": int(T), "n_targets": int(idx.size), "table_4_2": table}
    kw = {k: v for k, v in (("reg_orig", reg_orig), ("reg_effort", reg_effort), ("max_iter", max_iter))
          if v is not None}
    settings = optimise.OptimiseSettings(weights=weights, threads=threads, seed=seed, **kw)
    if "keyframes" in methods:
        kf = K.key_grid(T, key_step)
        res = optimise.optimise_keys(arm, W, kf, C_start[:, kf], idx, tq, settings, rate_hz=rate_hz,
                                     n_frames=T, C_orig=C_start, q0=q0, progress=progress, cancel=cancel)
        table.append({"stage": STAGES["keyframes"], **res.r2_after})
        _keyframes_extras(out, res, idx, tq, rate_hz)
        out["keyframes"] = method_report(res, C_start, rate_hz)
    if "stepwise" in methods:
        res = stepwise.optimise_stepwise(arm, W, C_start, idx, tq, rate_hz, weights=weights,
                                         q0=q0, progress=progress, cancel=cancel, seed=seed)
        table.append({"stage": STAGES["stepwise"], **res.r2_after})
        out["stepwise"] = method_report(res, C_start, rate_hz)
    return out


STAGES = {"keyframes": "after c_i optimisation (keyframes)",
          "stepwise": "after c_i optimisation + filter (stepwise, Eq 4.9-4.13)"}


def _keyframes_extras(out, res, idx, tq, rate_hz):
    from . import report as Rp

    out["r2_definition"] = Rp.R2_DEFINITION
    out["stop"] = Rp.stop(res.iterations, res.message)
    out["trajectories"] = Rp.trajectories(np.arange(res.C.shape[1]) / rate_hz, res.q, tq, res.C, target_idx=idx)


def method_report(res, C_start, rate_hz):
    """JSON-ready summary of one method's result (``sim.thesis.optimise.OptResult`` or
    ``sim.thesis.stepwise.StepResult``): r^2 before/after, solver figures, the keys (keyframe method,
    0-based sample frames), the speed-up against the thesis's hours and the c_i cross-correlation."""
    hours = THESIS_HOURS.get(int(np.shape(C_start)[0]))
    common = {"r2_before": res.r2_before, "r2_after": res.r2_after, "seconds": res.seconds,
              "speedup_vs_thesis": hours * 3600.0 / res.seconds if hours else None}
    if hasattr(res, "key_values"):
        kf = np.asarray(res.key_frames)
        kf = kf[0] if kf.ndim == 2 and np.all(kf == kf[:1]) else kf
        extra = {"iterations": res.iterations, "rollouts": res.rollouts, "message": res.message,
                 "notes": list(getattr(res, "notes", [])),
                 "objective_before": res.objective_before, "objective_after": res.objective_after,
                 "key_frames": kf.tolist(), "key_values": np.round(res.key_values, 6).tolist()}
    else:
        extra = {"r2_before_filter": res.r2_raw, "r2_after_mujoco_activation": res.r2_after_mujoco,
                 "direct_activation": res.direct, "evaluations": res.evaluations}
    return {**common, **extra, **curves_report(np.asarray(C_start, dtype=float), res.C, rate_hz)}


def optimise_coefficients(model, W, C, key_frames, key_values, target_idx, target_q, settings=None, *,
                          method="keyframes", rate_hz=100.0, q0=None, qd0=None, progress=None, cancel=None):
    """Optimise the c_i so the arm ``model`` hits the target angles: the computation shared by
    Blender's Optimise and ``synergist optimise --blend`` (bpy-free).

    ``W`` (6 x N or T x 6 x N), ``C`` (N x T) the given dense start curves at ``rate_hz`` (Hz):
    the regularisation reference of the keyframe method (``C_orig``) and the stepwise start;
    ``key_frames`` / ``key_values`` (N x K, sample indices / values) the start keys;
    ``target_idx`` (M,) samples and ``target_q`` (M x 3) rad; ``settings`` a
    ``sim.thesis.optimise.OptimiseSettings``; ``method`` "keyframes" or "stepwise" (any case);
    ``q0`` (3,) rad / ``qd0`` (3,) rad/s the start state. Returns ``sim.thesis.optimise.OptResult`` or
    ``sim.thesis.stepwise.StepResult``; raises ``errors.Cancelled`` when cancelled."""
    from ..sim.thesis import optimise, stepwise

    settings = optimise.OptimiseSettings() if settings is None else settings
    W, C = np.asarray(W, dtype=float), np.asarray(C, dtype=float)
    m = str(method).lower()
    if m == "stepwise":
        if W.ndim == 3 and not np.allclose(W, W[:1]):
            raise SynergistError("optimise: the stepwise method needs time-invariant weights (W is keyed over time)")
        return stepwise.optimise_stepwise(model, W[0] if W.ndim == 3 else W, np.clip(C, 0, 1), target_idx,
                                          target_q, rate_hz=rate_hz, weights=settings.weights, dofs=settings.dofs,
                                          q0=q0, qd0=qd0, threads=settings.threads, progress=progress,
                                          cancel=cancel, seed=settings.seed)
    if m != "keyframes":
        raise SynergistError(f"optimise: unknown method {method!r} (keyframes or stepwise)")
    return optimise.optimise_keys(model, W, key_frames, key_values, target_idx, target_q, settings,
                                  rate_hz=rate_hz, n_frames=C.shape[1], C_orig=C, q0=q0, qd0=qd0,
                                  progress=progress, cancel=cancel)


def scene_report(results, C_start, target_idx, target_q, rate_hz, settings, **extra):
    """The JSON of ``synergist optimise --blend``: ``results`` {"keyframes"|"stepwise": result of
    :func:`optimise_coefficients`} on the scene's own arm (no adaptation), ``C_start`` (N x T) the
    given curves, the targets (keyed frames, 0-based samples, rad), ``settings`` the
    ``OptimiseSettings`` used; ``extra`` items are added as they are."""
    C_start = np.asarray(C_start, dtype=float)
    idx, tq = np.asarray(target_idx, dtype=int), np.asarray(target_q, dtype=float)
    first = next(iter(results.values()))
    out = {"seed": int(settings.seed), "rate_hz": float(rate_hz), "n_synergies": int(C_start.shape[0]),
           "n_frames": int(C_start.shape[1]), "n_targets": int(idx.size),
           "table_4_2": [{"stage": "initial synergies (the scene's arm, no adaptation)", **first.r2_before}],
           "settings": {"weights": settings.weights, "dofs": list(settings.dofs), "reg_orig": settings.reg_orig,
                        "reg_effort": settings.reg_effort, "max_iter": settings.max_iter,
                        "threads": settings.threads, "perturb": 0.0,
                        "start": "the scene's coefficients (not perturbed, not clipped)"}}
    for m, res in results.items():
        out["table_4_2"].append({"stage": STAGES[m], **res.r2_after})
        if m == "keyframes":
            _keyframes_extras(out, res, idx, tq, rate_hz)
        out[m] = method_report(res, C_start, rate_hz)
    out.update(extra)
    return out
