"""``synergist optimise``: re-optimise one throw's synergy coefficients (headless, bpy-free).

Pipeline of the thesis's Table 4.2 on one throw: the initial synergies on the starting arm,
after muscle-parameter adaptation (``sim.adapt``, Eq 4.8), then after coefficient
optimisation by the keyframe method (``sim.optimise``, default) and/or the thesis's
per-step method with its activation filter (``sim.stepwise``, Eq 4.9-4.13). Reports r^2 per
DoF at each stage, the cross-correlation of each c_i with its new curve against lag (peak and
lag, Fig 4.15) and the wall times, as JSON (``--out``).

Inputs: by default the embedded demo (the planted synergies of one throw, its coefficients
perturbed: 80 ms late, rescaled and noisy, seeded; targets = the planted motion); or
``--truth`` (a demo ground_truth.json or its folder) with ``--synergies`` (synergies JSON:
W, muscles, trials[name, C]) and/or ``--targets`` (JSON: ``frames`` or ``times_s``,
``angles_rad`` M x 3, optional ``weights`` {dof: w}). The work is :func:`optimise_throw`
(arrays in, dict out) so the Blender side can call it with curves read from a .blend.
"""

import json
from pathlib import Path

import numpy as np

from ...errors import SynergistError

HELP = "re-optimise a throw's synergy coefficients (keyframe method or the thesis's per-step one)"

DEMO_TRIAL = "throw_7m_01"
THESIS_HOURS = {2: 8.0, 5: 12.0}  # thesis 4.5: MATLAB wall time for one throw (h)


def add_arguments(parser):
    parser.add_argument("--method", choices=("keyframes", "stepwise", "both"), default="keyframes",
                        help="keyframe method (default), the thesis's per-step method, or both")
    parser.add_argument("--truth", default=None,
                        help="demo ground_truth.json or its folder (default: the embedded demo)")
    parser.add_argument("--synergies", default=None, help="synergies JSON (W, muscles, trials[name, C])")
    from .. import blend_inputs

    blend_inputs.add_argument(parser)  # --blend FILE: rig, synergies and targets from a .blend
    parser.add_argument("--targets", default=None,
                        help="targets JSON: frames or times_s, angles_rad (M x 3), optional weights")
    parser.add_argument("--trial", default=None, help=f"trial name (default {DEMO_TRIAL} or the last)")
    parser.add_argument("--desc", default=None, help="arm description JSON (default: the default arm)")
    parser.add_argument("--start", choices=("perturbed", "given"), default=None,
                        help="start coefficients: perturbed (default for the demo) or as given")
    parser.add_argument("--target-step", type=int, default=1,
                        help="use every n-th frame of the trial's angles as a target (default 1)")
    parser.add_argument("--key-step", type=int, default=10, help="a key every n frames (default 10)")
    parser.add_argument("--perturb", type=float, default=0.3,
                        help="start arm: the description perturbed by this fraction, then adapted "
                             "(default 0.3; 0 = no perturbation)")
    parser.add_argument("--no-adapt", action="store_true", help="skip the parameter adaptation")
    parser.add_argument("--reg-orig", type=float, default=None, help="weight keeping c_i close to the start")
    parser.add_argument("--reg-effort", type=float, default=None, help="weight of the effort term")
    parser.add_argument("--max-iter", type=int, default=30, help="keyframe solver iterations (default 30)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the perturbations (recorded)")
    parser.add_argument("--threads", type=int, default=2, help="rollout threads (default 2)")
    parser.add_argument("--out", default=None, help="write the report JSON here")


def perturb_coefficients(C, seed=0):
    """Start coefficients away from ``C`` (N x T at 100 Hz): 80 ms late, each c_i scaled by a
    seeded factor in [0.75, 1.3], plus 0.03 seeded noise, clipped to [0, 1]."""
    rng = np.random.default_rng([seed, 6])
    scale = rng.uniform(0.75, 1.3, size=(C.shape[0], 1))
    out = np.roll(C, 8, axis=1) * scale + 0.03 * rng.standard_normal(C.shape)
    return np.clip(out, 0.0, 1.0)


def _curves_report(C_start, C_new, rate_hz):
    from ...sim import xcorr

    peaks = xcorr.xcorr_report(C_start, C_new, rate_hz)
    lags_s, _ = xcorr.xcorr(C_start[0], C_new[0], rate_hz)
    return {"xcorr_peak": peaks["peak"], "xcorr_lag": peaks["lag_s"],
            "xcorr_lag_fraction": peaks["lag_fraction"],
            "xcorr": {"lags_s": [round(float(x), 4) for x in lags_s],
                      "r": [[round(float(v), 5) for v in xcorr.xcorr(a, b, rate_hz)[1]]
                            for a, b in zip(C_start, C_new)]}}


def optimise_throw(desc, W, C_start, target_idx, target_q, rate_hz=100.0, methods=("keyframes",),
                   key_step=10, weights=None, reg_orig=None, reg_effort=None, max_iter=30,
                   desc_initial=None, seed=0, threads=2, progress=None, cancel=None):
    """Optimise one throw's coefficients on the arm ``desc``; returns a JSON-ready dict.

    ``W`` (6 x N), ``C_start`` (N x T) at ``rate_hz`` (Hz); ``target_idx`` (M,) frames and
    ``target_q`` (M x 3) rad; ``methods`` a subset of ("keyframes", "stepwise");
    ``desc_initial`` the arm before adaptation (for the first row of Table 4.2; default
    ``desc``). Keys: every ``key_step`` frames (and the last frame).
    """
    from ...sim import model as Mo
    from ...sim import optimise, simulate, stepwise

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
    kw = {k: v for k, v in (("reg_orig", reg_orig), ("reg_effort", reg_effort)) if v is not None}
    hours = THESIS_HOURS.get(W.shape[1])
    if "keyframes" in methods:
        kf = np.arange(0, T, key_step)
        kf = kf if kf[-1] == T - 1 else np.append(kf, T - 1)
        res = optimise.optimise_keys(arm, W, kf, C_start[:, kf], idx, tq, rate_hz, n_frames=T,
                                     weights=weights, max_iter=max_iter, q0=q0, threads=threads,
                                     progress=progress, cancel=cancel, seed=seed, **kw)
        if res.cancelled:
            raise SynergistError("optimise: cancelled")
        table.append({"stage": "after c_i optimisation (keyframes)", **res.r2_after})
        out["keyframes"] = {
            "r2_before": res.r2_before, "r2_after": res.r2_after, "seconds": res.seconds,
            "iterations": res.iterations, "rollouts": res.rollouts, "message": res.message,
            "objective_before": res.objective_before, "objective_after": res.objective_after,
            "key_frames": kf.tolist(), "key_values": np.round(res.key_values, 6).tolist(),
            "speedup_vs_thesis": hours * 3600.0 / res.seconds if hours else None,
            **_curves_report(C_start, res.C, rate_hz)}
    if "stepwise" in methods:
        res = stepwise.optimise_stepwise(arm, W, C_start, idx, tq, rate_hz, weights=weights,
                                         q0=q0, progress=progress, cancel=cancel, seed=seed)
        if res.cancelled:
            raise SynergistError("optimise: cancelled")
        table.append({"stage": "after c_i optimisation + filter (stepwise, Eq 4.9-4.13)", **res.r2_after})
        out["stepwise"] = {
            "r2_before": res.r2_before, "r2_after": res.r2_after, "r2_before_filter": res.r2_raw,
            "r2_after_mujoco_activation": res.r2_after_mujoco, "direct_activation": res.direct,
            "seconds": res.seconds, "evaluations": res.evaluations,
            "speedup_vs_thesis": hours * 3600.0 / res.seconds if hours else None,
            **_curves_report(C_start, res.C, rate_hz)}
    return out


def _read_json(path, what):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise SynergistError(f"{path}: cannot read the {what} ({' '.join(str(exc).split())})") from None


def _demo_trials(seed):
    """The embedded demo in memory: (W, [{name, C, q}], rate_hz), as in ground_truth.json."""
    from ...analysis import demo_data
    from ...sim import demo_targets

    W, trials = demo_data.make_trials(seed)
    trial = next((t for t in trials if t["name"] == DEMO_TRIAL), trials[-1])
    q = demo_targets.target_angles(W, trial["C"], demo_data.MOCAP_RATE_HZ)
    return W, [{"name": trial["name"], "C": trial["C"], "q": q}], demo_data.MOCAP_RATE_HZ


def _targets(args, trial, rate_hz):
    from ...sim import optimise

    if not args.targets:
        T = trial["q"].shape[0]
        step = args.target_step
        if not isinstance(step, int) or step < 1:
            raise SynergistError(f"optimise: --target-step {step!r} must be a positive integer")
        idx = np.arange(0, T, step)
        return idx, trial["q"][idx], None
    tj = _read_json(args.targets, "targets")
    try:
        frames = (np.asarray(tj["frames"], dtype=int) if "frames" in tj
                  else optimise.frames_from_times(tj["times_s"], tj.get("rate_hz", rate_hz)))
        angles = np.asarray(tj["angles_rad"], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise SynergistError(f"{args.targets}: not a targets JSON with frames or times_s and "
                             f"angles_rad ({exc})") from None
    return frames, angles, tj.get("weights")


def run(args):
    from ...sim import description

    if args.truth or args.blend is not None:
        from .simulate import load_inputs

        args.trial = args.trial or None
        W, trials, rate, desc = load_inputs(args)
        if not args.trial:
            trials = [next((t for t in trials if t["name"] == DEMO_TRIAL), trials[-1])]
    else:
        if args.synergies:
            raise SynergistError("optimise: --synergies needs --truth (the trials' names and angles)")
        W, trials, rate = _demo_trials(args.seed)
        desc = description.validate(_read_json(args.desc, "arm description")) if args.desc \
            else description.default_description()
    if len(trials) != 1:
        raise SynergistError("optimise: give exactly one trial with --trial")
    trial = trials[0]
    start = args.start or ("given" if args.synergies or args.blend is not None else "perturbed")
    C_start = perturb_coefficients(trial["C"], args.seed) if start == "perturbed" else np.clip(trial["C"], 0, 1)
    idx, tq, weights = _targets(args, trial, rate)
    desc_initial = None
    adapt_info = None
    if not args.no_adapt:
        from ...sim import adapt

        start_desc = adapt.perturb(desc, args.perturb, seed=args.seed) if args.perturb else desc
        q_dense = trial["q"]
        res = adapt.adapt(start_desc, W, C_start, q_dense, rate_hz=rate, seed=args.seed,
                          threads=args.threads)
        desc_initial, desc = start_desc, res.desc
        adapt_info = {"perturb": args.perturb, "seconds": res.seconds,
                      "r2_before": res.r2_before, "r2_after": res.r2_after}
    methods = ("keyframes", "stepwise") if args.method == "both" else (args.method,)
    out = optimise_throw(desc, W, C_start, idx, tq, rate, methods, key_step=args.key_step,
                         weights=weights, reg_orig=args.reg_orig, reg_effort=args.reg_effort,
                         max_iter=args.max_iter, desc_initial=desc_initial, seed=args.seed,
                         threads=args.threads)
    out.update(trial=trial["name"], start=start, adapt=adapt_info)
    for row in out["table_4_2"]:
        print(f"{row['stage']:<55} " + "  ".join(f"{d} {row[d]:.4f}" for d in ("shoulder", "elbow", "wrist")))
    for m in methods:
        r = out[m]
        print(f"{m}: {r['seconds']:.2f} s, xcorr peak {', '.join(f'{p:.3f}' for p in r['xcorr_peak'])} "
              f"at lag {', '.join(f'{x:+.2f}' for x in r['xcorr_lag'])} s")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(out, indent=1))
    return 0


def demo_stage(ctx):
    """Demo: both methods side by side on one throw (the adapt stage's arm when it ran).

    Start: the planted synergies with perturbed coefficients (seeded by ctx.seed); targets:
    the trial's joint angles at every frame.
    """
    from ...sim import adapt, description

    truth = ctx.data["truth"]
    trials = {t["name"]: t for t in truth["trials"]}
    trial = trials.get(DEMO_TRIAL) or truth["trials"][-1]
    from .simulate import _rows_for_muscles

    W = _rows_for_muscles(np.asarray(truth["W"], dtype=float), truth["muscles"], "ground truth")
    rate = float(truth.get("mocap_rate_hz", 100.0))
    q = np.asarray(trial["angles_rad"], dtype=float).T
    C_start = perturb_coefficients(np.asarray(trial["C"], dtype=float), ctx.seed)
    desc = ctx.data.get("arm_desc_adapted")
    desc_initial = adapt.perturb(description.default_description(), 0.3, seed=ctx.seed) if desc else None
    desc = desc or description.default_description()
    idx = np.arange(q.shape[0])
    out = optimise_throw(desc, W, C_start, idx, q, rate, ("keyframes", "stepwise"),
                         desc_initial=desc_initial, seed=ctx.seed)
    section = {"trial": trial["name"], "seed": ctx.seed, "table_4_2": out["table_4_2"],
               "start": "planted W, perturbed C (80 ms late, rescaled, noisy)"}
    for m in ("keyframes", "stepwise"):
        r = out[m]
        section[m] = {k: r[k] for k in ("r2_before", "r2_after", "seconds", "xcorr_peak", "xcorr_lag",
                                        "speedup_vs_thesis")}
    (ctx.out / "optimise.json").write_text(json.dumps(out, indent=1))
    section["details"] = "optimise.json"
    ctx.report["optimise"] = section
    ctx.log("optimise: keyframes r2 " + ", ".join(f"{k} {v:.4f}" for k, v in out["keyframes"]["r2_after"].items())
            + f" in {out['keyframes']['seconds']:.2f} s; stepwise r2 "
            + ", ".join(f"{k} {v:.3f}" for k, v in out["stepwise"]["r2_after"].items())
            + f" in {out['stepwise']['seconds']:.2f} s")
