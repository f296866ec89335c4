"""``synergist optimise``: re-optimise one throw's synergy coefficients (headless, bpy-free).

Pipeline of the thesis's Table 4.2 on one throw: the initial synergies on the starting arm,
after muscle-parameter adaptation (``sim.thesis.adapt``, Eq 4.8), then after coefficient
optimisation by the keyframe method (``sim.thesis.optimise``, default) and/or the thesis's
per-step method with its activation filter (``sim.thesis.stepwise``, Eq 4.9-4.13). Reports r^2 per
DoF at each stage, the cross-correlation of each c_i with its new curve against lag (peak and
lag, Fig 4.15) and the wall times, as JSON (``--out``).

Inputs: by default the embedded demo (the planted synergies of one throw, its coefficients
perturbed: 80 ms late, rescaled and noisy, seeded; targets = the planted motion); or
``--truth`` (a demo ground_truth.json or its folder) with ``--synergies`` (synergies JSON:
W, muscles, trials[name, C]) and/or ``--targets`` (JSON: ``frames`` or ``times_s``,
``angles_rad`` M x 3, optional ``weights`` {dof: w}). The work is
``workflows.reoptimise.optimise_throw`` (arrays in, dict out).

``--blend FILE`` runs exactly what Blender's Optimise button runs on that file, through the one
seam ``addon/blend_inputs.py`` (``gather_blend``: the controls' active Action, or ``--trial``; targets = the
keyed frames of the target Action; the scene's arm, not adapted again; the scene's
Optimisation settings unless an option is given) and ``compute`` (the arm room's, e.g.
``workflows.reoptimise.optimise_coefficients`` for the thesis arm). The .blend is not written. On a scene whose
arm model is MyoArm it runs MyoArm's Optimise the same way (addon/scene/arms/myoarm/optimise.py:
the keyed arm poses as its seven coordinates; the report's ``keyframes`` holds the 7-DoF table
Blender writes on the controls' Action); ``--model`` is then only checked against the scene's arm.
"""

import numpy as np

from ..analysis.json_file import read_json
from ..demo.data import DEMO_TRIAL, demo_throw
from .. import defaults
from ..errors import SynergistError
from ..workflows.reoptimise import optimise_throw, perturb_coefficients
from ..workflows.trials import adapt_trial, read_arm, start_arm
from . import target_options
from .simulate import load_inputs, run_verb

HELP = "re-optimise a throw's synergy coefficients (keyframe method or the thesis's per-step one)"
O = defaults.OPTIMISE
NO_PROGRESS_EXIT = 4



def add_arguments(parser):
    parser.add_argument("--method", choices=("keyframes", "stepwise", "both"), default=None,
                        help="keyframe method (default; --blend: the scene's), the thesis's per-step method, or both")
    parser.add_argument("--truth", default=None,
                        help="demo ground_truth.json or its folder (default: the embedded demo)")
    parser.add_argument("--synergies", default=None, help="synergies JSON (W, muscles, trials[name, C])")
    from ..addon import blend_inputs

    blend_inputs.add_argument(parser)  # --blend FILE: rig, synergies and targets from a .blend
    parser.add_argument("--trial", default=None, help=f"trial name (default {DEMO_TRIAL} or the last; --blend: the controls' active Action)")
    parser.add_argument("--desc", default=None, help="arm description JSON (default: the default arm)")
    parser.add_argument("--start", choices=("perturbed", "given"), default=None,
                        help="start coefficients: perturbed (default for the demo) or as given")
    parser.add_argument("--target-step", type=int, default=1,
                        help="use every n-th frame of the trial's angles as a target (default 1)")
    parser.add_argument("--key-step", type=int, default=None,
                        help=f"a key every n frames (default {O['key_step']}; --blend: the scene's Key step, "
                             f"0 = the curves' own keys)")
    parser.add_argument("--perturb", type=float, default=None,
                        help=f"demo only: the start arm perturbed by this fraction, then adapted (default "
                             f"{defaults.DEMO['perturb']} on the demo and --truth; never on --blend or --targets)")
    parser.add_argument("--no-adapt", action="store_true",
                        help="skip the parameter adaptation (an arm written by adapt --desc-out is not adapted again; "
                             "--blend never adapts: the scene's arm, as Blender's Optimise)")
    parser.add_argument("--reg-orig", type=float, default=None,
                        help=f"weight keeping c_i close to the start (default {O['reg_orig']:g}; --blend: the scene's)")
    parser.add_argument("--reg-effort", type=float, default=None,
                        help=f"weight of the effort term (default {O['reg_effort']:g}; --blend: the scene's)")
    parser.add_argument("--max-iter", type=int, default=None,
                        help=f"keyframe solver iterations (default {O['max_iter']}; --blend: the scene's)")
    parser.add_argument("--allow-no-progress", action="store_true",
                        help="accept a keyframe solver that stops after 0 iterations (else: a warning and exit 4)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the perturbations (recorded)")
    parser.add_argument("--threads", type=int, default=2, help="rollout threads (default 2)")
    parser.add_argument("--out", default=None, help="write the report JSON here (and its trajectories CSV beside it)")
    target_options.add_arguments(parser)  # --targets: angles.csv / C3D (or a keyed-targets JSON), --emg, ...
    from . import myoarm  # --model thesis|myoarm

    myoarm.add_arguments(parser)


def _targets(args, trial, rate_hz):
    from ..sim.thesis import optimise

    if not args.targets:
        T = trial["q"].shape[0]
        step = args.target_step
        if not isinstance(step, int) or step < 1:
            raise SynergistError(f"optimise: --target-step {step!r} must be a positive integer")
        idx = np.arange(0, T, step)
        return idx, trial["q"][idx], None
    from ..sim.thesis import targets as tg

    tj = read_json(args.targets, "targets")
    T = trial["q"].shape[0]
    try:
        frames = (tg.frames_to_index(tj["frames"], T, f"{args.targets}: frames") if "frames" in tj
                  else optimise.frames_from_times(tj["times_s"], tj.get("rate_hz", rate_hz)))
        angles = np.asarray(tj["angles_rad"], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise SynergistError(f"{args.targets}: not a targets JSON with frames (1-based) or times_s and "
                             f"angles_rad ({exc})") from None
    if frames.size and (frames.min() < 0 or frames.max() >= T):
        bad = frames[(frames < 0) | (frames >= T)][0]
        raise SynergistError(f"{args.targets}: target time {bad / rate_hz:g} s is outside the trial's "
                             f"0-{(T - 1) / rate_hz:g} s")
    return frames, angles, tj.get("weights")


def _no_progress(out, args):
    """Exit code: NO_PROGRESS_EXIT (with a warning) when the keyframe solver made 0 iterations."""
    import sys

    kf = out.get("keyframes")
    if kf is None or kf.get("iterations") != 0:
        return 0
    msg = (f"synergist optimise: warning: the keyframe solver stopped after 0 iterations "
           f"({kf.get('message', '')}): the coefficients are the start's")
    if args.allow_no_progress:
        print(msg + " (allowed by --allow-no-progress)", file=sys.stderr)
        return 0
    print(msg + "; pass --allow-no-progress to accept it", file=sys.stderr)
    return NO_PROGRESS_EXIT


def _thesis_dof_weights(text):
    """``--dof-weights shoulder=1,elbow=2`` for the thesis arm's three hinges (None: 1 each); a
    DoF the arm does not have is refused, never ignored."""
    if not text:
        return None
    from ..sim.thesis.description import DOFS
    from .myoarm import _weights

    w = _weights(text)
    bad = [k for k in w if k not in DOFS]
    if bad:
        raise SynergistError(f"--dof-weights: {', '.join(bad)}: the thesis arm's DoFs are {', '.join(DOFS)}")
    if any(not (v >= 0 and v < 1e6) for v in w.values()):
        raise SynergistError(f"--dof-weights {text!r}: weights must be >= 0 and finite")
    return {d: float(w.get(d, 1.0)) for d in DOFS}


def run_real(args):
    """``optimise --targets FILE --synergies|--emg FILE``: Table 4.2 on a real trial."""
    import sys

    from ..workflows import experiment
    from ..workflows import report as Rp

    if args.perturb:
        raise SynergistError("optimise: --perturb is a demo setting; real --targets start from the given arm")
    if (args.method or "keyframes") != "keyframes":
        raise SynergistError("optimise: --targets runs the keyframe method (--method keyframes)")
    inp = target_options.load(args, "optimise")
    desc, desc_initial = target_options.load_desc(args)
    adapt_info = None
    if desc_initial is None and not args.no_adapt:
        desc_initial = desc
        desc, adapt_info = experiment.adapt_real(desc, inp, seed=args.seed, threads=args.threads)
        desc, _ = experiment.split_adapted(desc)
        adapt_info = {k: adapt_info[k] for k in ("r2_before", "r2_after", "seconds", "seed", "settings",
                                                 "parameters", "on_bounds")}
    out = experiment.optimise_real(desc, inp, desc_initial=desc_initial, key_step=args.key_step,
                                   target_step=args.target_step, reg_orig=args.reg_orig,
                                   reg_effort=args.reg_effort, max_iter=args.max_iter, seed=args.seed,
                                   threads=args.threads, allow_no_progress=args.allow_no_progress,
                                   weights=_thesis_dof_weights(getattr(args, "dof_weights", None)))
    out["adapt"] = adapt_info if adapt_info is not None else (
        "adapted before this run (--desc from adapt --desc-out)" if desc_initial is not None else None)
    for line in Rp.r2_rows(out["table_4_2"] + out["thesis_table_4_2"]):
        print(line)
    kf = out["keyframes"]
    print(f"keyframes: {kf['seconds']:.2f} s, {out['stop']['iterations']} iterations ({out['stop']['reason']})")
    for note in inp.drive.notes + inp.targets.notes + list(kf.get("notes", [])):
        print(f"note: {note}")
    if args.out:
        target_options.write_report(args.out, out)
    if out["stop"]["no_progress"]:
        print(f"synergist optimise: warning: {out['stop']['warning']}", file=sys.stderr)
        return 0 if args.allow_no_progress else NO_PROGRESS_EXIT
    return 0


def run_blend(args):
    """``optimise --blend FILE``: Blender's Optimise (gather -> compute) on the file, reported."""
    from ..addon import blend_inputs as optimise_scene  # the one seam to the Blender layer
    from ..workflows import report as Rp

    for given, what in ((args.synergies, "--synergies"), (args.truth, "--truth"), (args.targets, "--targets")):
        if given:
            raise SynergistError(f"optimise: --blend reads the synergies and targets from the .blend, not {what}")
    if args.perturb or args.start == "perturbed":
        raise SynergistError("optimise: --perturb and --start perturbed are demo settings, not for --blend")
    if args.target_step != 1:
        raise SynergistError("optimise: with --blend the targets are the keyed frames of the target Action "
                             "(no --target-step)")
    methods = {"both": ("KEYFRAMES", "STEPWISE"), None: (None,)}.get(args.method, ((args.method or "").upper(),))
    inp = optimise_scene.gather_blend(args.blend, args.trial, methods[0], key_step=args.key_step,
                                      max_iter=args.max_iter, reg_orig=args.reg_orig, reg_effort=args.reg_effort,
                                      threads=args.threads, seed=args.seed)
    from ..sim.arm import DEFAULT_KIND

    if getattr(args, "model", inp.kind) not in (inp.kind, DEFAULT_KIND):  # --model given: it must be the scene's arm
        raise SynergistError(f"optimise --blend: the scene's arm model is {inp.kind}, not {args.model} "
                             "(--blend optimises the scene's arm: pick it in the Arm model panel)")
    if args.desc:
        try:
            inp = inp._replace(sim=inp.sim._replace(desc=read_arm(args.desc)))
        except ValueError:
            raise SynergistError(f"optimise --blend: --desc is a thesis-arm description; the scene's arm is "
                                 f"{inp.kind}") from None
    methods = methods if methods[0] is not None else (inp.method,)
    results = {m.lower(): optimise_scene.compute(inp._replace(method=m)) for m in methods}
    source = args.blend or "the open .blend"
    out = optimise_scene.report(  # the scene's arm room writes it
        inp, results, blend=source, trial=inp.action_name, target_action=inp.target_name, start="given",
        adapt="not run: --blend optimises the scene's arm as it is (its adapted model when it holds one)",
        targets=f"the {inp.target_idx.size} keyed frames of Action {inp.target_name}")
    out["settings"]["key_step"] = inp.key_step
    out["settings"]["defaults"] = {k: O[k] for k in ("key_step", "reg_orig", "reg_effort", "max_iter", "ftol")}
    for line in Rp.r2_rows(out.get("table_4_2", ())):  # the thesis arm's Table 4.2 rows
        print(line)
    for m in results:
        r = out[m]
        print(f"{m}: {r['seconds']:.2f} s, r2 after " + ", ".join(f"{d} {v:.6f}" for d, v in r["r2_after"].items()))
    if args.out:
        target_options.write_report(args.out, out)
    return _no_progress(out, args)


def run(args):
    if args.blend is not None:  # the scene's arm (its Arm model setting), as Blender's Optimise button
        return _run_given(args)
    return run_verb(args, "optimise", run_real, _run_given, real_targets=target_options.wants_real(args))


def _run_given(args):
    """Not on real targets: ``--blend`` (:func:`run_blend`), else the demo or ``--truth`` (:func:`run_demo`)."""
    if args.emg:
        raise SynergistError("optimise: --emg drives real --targets (an angles.csv or a C3D)")
    return run_blend(args) if args.blend is not None else run_demo(args)


def run_demo(args):
    """``optimise`` on the embedded demo or ``--truth``: Table 4.2 on one throw (perturbed start)."""
    args.method = args.method or "keyframes"
    args.key_step = O["key_step"] if args.key_step is None else args.key_step
    args.max_iter = O["max_iter"] if args.max_iter is None else args.max_iter
    if args.truth:
        args.trial = args.trial or None
        W, trials, rate, desc = load_inputs(args)
        if not args.trial:
            trials = [next((t for t in trials if t["name"] == DEMO_TRIAL), trials[-1])]
    else:
        if args.synergies:
            raise SynergistError("optimise: --synergies needs --truth (the trials' names and angles)")
        W, trials, rate = demo_throw(args.seed)
        desc = read_arm(args.desc)
    if len(trials) != 1:
        raise SynergistError("optimise: give exactly one trial with --trial")
    trial = trials[0]
    start = args.start or ("given" if args.synergies else "perturbed")
    C_start = perturb_coefficients(trial["C"], args.seed) if start == "perturbed" else np.asarray(trial["C"], float)
    idx, tq, weights = _targets(args, trial, rate)
    desc_initial = None
    adapt_info = None
    if args.perturb is None:  # the demo default only on the demo (--truth is demo data); --blend: run_blend
        args.perturb = defaults.DEMO["perturb"]
    if not args.no_adapt:
        desc_initial = start_arm(desc, args.perturb, args.seed)
        desc, res = adapt_trial(desc_initial, W, C_start, trial["q"], rate, seed=args.seed, threads=args.threads)
        adapt_info = {"perturb": args.perturb, **{k: res[k] for k in ("seconds", "r2_before", "r2_after")}}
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
        target_options.write_report(args.out, out)
    return _no_progress(out, args)
