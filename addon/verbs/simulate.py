"""``synergist simulate``: drive the MuJoCo arm with synergies and compare with target angles.

Inputs: ``--truth`` a demo ``ground_truth.json`` (planted W, per-trial C and angles), or a
dataset folder holding one; optionally ``--synergies`` a JSON with ``W`` (muscles x N, rows
named by ``muscles``: EMG names or m1..m6) and ``trials`` [{name, C (N x T)}] to use instead
of the planted ones; ``--desc`` an arm description JSON (default: the default arm).
Writes ``--out`` JSON: r^2 per DoF per trial and their mean, timings, seed; ``--model-out``
the MJCF. The core is :func:`simulate_trials` (arrays in, dict out); inputs come from
:func:`load_inputs`, the hook where a .blend source can be added (bpy stays out of here).
"""

import json
import time
from pathlib import Path

import numpy as np

from ...errors import SynergistError

HELP = "simulate the MuJoCo arm driven by synergies; r^2 of joint angles per DoF vs the targets"


def add_common_arguments(parser):
    parser.add_argument("--truth", default=None, help="demo ground_truth.json, or the dataset folder holding it")
    from .. import blend_inputs

    blend_inputs.add_argument(parser)  # --blend FILE: rig, synergies and targets from a .blend
    parser.add_argument("--synergies", default=None, help="synergies JSON (W, muscles, trials[name, C]); "
                                                           "default: the ground truth's planted W and C")
    parser.add_argument("--trial", default=None, help="comma-separated trial names (default: all)")
    parser.add_argument("--desc", default=None, help="arm description JSON (default: the default arm)")
    parser.add_argument("--out", default=None, help="write the results as JSON here")
    parser.add_argument("--model-out", default=None, help="write the arm's MJCF here")
    parser.add_argument("--seed", type=int, default=0, help="seed (recorded; default 0)")
    parser.add_argument("--threads", type=int, default=2, help="rollout threads (default 2)")


def add_arguments(parser):
    add_common_arguments(parser)


def _read_json(path, what):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise SynergistError(f"{path}: cannot read the {what} ({' '.join(str(exc).split())})") from None


def _rows_for_muscles(W, names, path):
    """Reorder W's rows (named by EMG names or m1..m6) into m1..m6 order."""
    from ...sim.description import MUSCLE_EMG, MUSCLES

    by_emg = {v: k for k, v in MUSCLE_EMG.items()}
    keys = [by_emg.get(n, n) for n in names]
    missing = [m for m in MUSCLES if m not in keys]
    if missing:
        raise SynergistError(f"{path}: synergy rows {names} lack muscle(s) "
                             f"{', '.join(f'{m} ({MUSCLE_EMG[m]})' for m in missing)}")
    return W[[keys.index(m) for m in MUSCLES]]


def load_inputs(args):
    """(W (6 x N), trials [{name, C (N x T), q (T x 3) rad}], rate_hz, desc) from the arguments."""
    from ...analysis import demo_data
    from ...sim import description

    if getattr(args, "blend", None) is not None:
        from .. import blend_inputs

        return blend_inputs.load_inputs(args)
    if not args.truth:
        raise SynergistError("give the inputs with --truth (ground_truth.json) or --blend (a .blend)")
    path = Path(args.truth)
    if path.is_dir():
        path = path / "ground_truth.json"
    truth = demo_data.load_truth(path)
    rate = float(truth.get("mocap_rate_hz", 100.0))
    W = _rows_for_muscles(np.asarray(truth["W"], dtype=float), truth["muscles"], path)
    trials = [{"name": t["name"], "C": np.asarray(t["C"], dtype=float), "q": np.asarray(t["angles_rad"]).T}
              for t in truth["trials"]]
    if args.synergies:
        syn = _read_json(args.synergies, "synergies")
        try:
            W = _rows_for_muscles(np.asarray(syn["W"], dtype=float), syn.get("muscles", truth["muscles"]),
                                  args.synergies)
            C_by_name = {t["name"]: np.asarray(t["C"], dtype=float) for t in syn["trials"]}
        except (KeyError, TypeError, ValueError) as exc:
            raise SynergistError(f"{args.synergies}: not a synergies JSON with W and trials[name, C] ({exc})") from None
        trials = [dict(t, C=C_by_name[t["name"]]) for t in trials if t["name"] in C_by_name]
        if not trials:
            raise SynergistError(f"{args.synergies}: no trial name matches the ground truth's")
    if args.trial:
        wanted = args.trial.split(",")
        unknown = [n for n in wanted if n not in {t["name"] for t in trials}]
        if unknown:
            raise SynergistError(f"{path}: no trial named {', '.join(unknown)}")
        trials = [t for t in trials if t["name"] in wanted]
    desc = description.validate(_read_json(args.desc, "arm description")) if args.desc \
        else description.default_description()
    return W, trials, rate, desc


def simulate_trials(desc, W, trials, rate_hz=100.0, threads=2):
    """Simulate every trial {name, C (N x T), q (T x 3) rad} from rest at its first target pose.

    Returns a JSON-ready dict: per-trial r^2 per DoF, the mean r^2 per DoF, the single-throw
    wall time (s, median over the trials) and realtime factor, and the batched throughput
    (physics steps/s) of all trials in one ``simulate_batch``.
    """
    from ...sim import model, simulate
    from ...sim.description import DOFS

    m = model.build_model(desc)
    per_trial, seconds = {}, []
    for t in trials:
        a = simulate.activations_from_synergies(W, t["C"])
        if t["q"].shape != (a.shape[0], 3):
            raise SynergistError(f"trial {t['name']}: target angles {t['q'].shape} do not match {a.shape[0]} samples x 3")
        res = simulate.simulate(m, a, rate_hz=rate_hz, q0=t["q"][0])
        seconds.append(res.seconds)
        per_trial[t["name"]] = simulate.r2(res.q, t["q"])
    T = trials[0]["C"].shape[1]
    same_length = all(t["C"].shape[1] == T for t in trials)
    batch = {}
    if same_length and len(trials) > 1:
        ctrl = np.stack([simulate.activations_from_synergies(W, t["C"]) for t in trials])
        q0 = np.stack([t["q"][0] for t in trials])
        t0 = time.perf_counter()
        simulate.simulate_batch(m, ctrl, rate_hz=rate_hz, q0=q0, threads=threads)
        wall = time.perf_counter() - t0
        steps = len(trials) * (T - 1) * round(1.0 / (rate_hz * m.opt.timestep))
        batch = {"batch_trials": len(trials), "batch_seconds": wall, "batch_steps_per_s": steps / wall,
                 "threads": threads}
    throw_s = (T - 1) / rate_hz
    median_s = float(np.median(seconds))
    return {"r2": {d: float(np.mean([r[d] for r in per_trial.values()])) for d in DOFS},
            "r2_min": {d: float(np.min([r[d] for r in per_trial.values()])) for d in DOFS},
            "trials": per_trial, "throw_seconds": throw_s, "sim_seconds_median": median_s,
            "realtime_factor": throw_s / median_s, **batch}


def run(args):
    from ...sim import model

    W, trials, rate, desc = load_inputs(args)
    result = simulate_trials(desc, W, trials, rate, threads=args.threads)
    result["seed"] = args.seed
    if args.model_out:
        model.export_mjcf(desc, args.model_out)
    for dof, value in result["r2"].items():
        print(f"r2 {dof} {value:.6f}")
    print(f"realtime_factor {result['realtime_factor']:.1f}")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(result, indent=2))
    return 0


def demo_stage_simulate(ctx):
    """Demo: write ctx.out/arm.xml and drive it with the planted synergies of every trial."""
    from ...sim import description, model

    truth = ctx.data["truth"]
    desc = description.default_description()
    model.export_mjcf(desc, ctx.out / "arm.xml")
    W = _rows_for_muscles(np.asarray(truth["W"], dtype=float), truth["muscles"], "ground truth")
    trials = [{"name": t["name"], "C": np.asarray(t["C"]), "q": np.asarray(t["angles_rad"]).T} for t in truth["trials"]]
    result = simulate_trials(desc, W, trials, float(truth.get("mocap_rate_hz", 100.0)))
    ctx.data["arm_desc"] = desc
    ctx.data["arm_model_path"] = ctx.out / "arm.xml"
    ctx.report["simulate"] = {"model": "arm.xml", "seed": ctx.seed, "r2": result["r2"], "r2_min": result["r2_min"],
                              "realtime_factor": result["realtime_factor"],
                              "sim_seconds_median": result["sim_seconds_median"],
                              "batch_steps_per_s": result.get("batch_steps_per_s")}
    ctx.log(f"simulate: r2 {', '.join(f'{k} {v:.4f}' for k, v in result['r2'].items())}, "
            f"realtime x{result['realtime_factor']:.0f}")
