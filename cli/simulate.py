"""``synergist simulate``: drive the MuJoCo arm with synergies and compare with target angles.

Inputs: ``--truth`` a demo ``ground_truth.json`` (planted W, per-trial C and angles), or a
dataset folder holding one; optionally ``--synergies`` a JSON with ``W`` (muscles x N, rows
named by ``muscles``: EMG names or m1..m6) and ``trials`` [{name, C (N x T)}] to use instead
of the planted ones; ``--desc`` an arm description JSON (default: the default arm; on real
targets, ``--targets``, the ``arm.json`` that ``motion-synergies`` wrote beside ``--synergies``
when there is one, named in a note).
Writes ``--out`` JSON: r^2 per DoF per trial and their mean, timings, seed; ``--model-out``
the MJCF. The core is ``workflows.trials.simulate_trials`` (arrays in, dict out); inputs come
from :func:`load_inputs` (``--blend``: ``addon.blend_inputs``).
"""

import json
from pathlib import Path

import numpy as np

from ..analysis.json_file import read_json
from ..errors import SynergistError
from ..workflows.trials import read_arm, rows_for_muscles, simulate_trials

HELP = "simulate the MuJoCo arm driven by synergies; r^2 of joint angles per DoF vs the targets"


def add_common_arguments(parser):
    parser.add_argument("--truth", default=None, help="demo ground_truth.json, or the dataset folder holding it")
    from ..addon import blend_inputs

    blend_inputs.add_argument(parser)  # --blend FILE: rig, synergies and targets from a .blend
    parser.add_argument("--synergies", default=None, help="synergies JSON (W, muscles, trials[name, C]); "
                                                           "default: the ground truth's planted W and C")
    parser.add_argument("--trial", default=None, help="comma-separated trial names (default: all)")
    parser.add_argument("--desc", default=None, help="arm description JSON (default: the default arm)")
    parser.add_argument("--out", default=None, help="write the results as JSON here")
    parser.add_argument("--model-out", default=None, help="write the arm's MJCF here")
    parser.add_argument("--seed", type=int, default=0, help="seed (recorded; default 0)")
    parser.add_argument("--threads", type=int, default=2, help="rollout threads (default 2)")
    from . import target_options

    target_options.add_arguments(parser)
    from . import myoarm  # --model thesis|myoarm

    myoarm.add_arguments(parser)


def add_arguments(parser):
    add_common_arguments(parser)


def load_inputs(args):
    """(W (6 x N), trials [{name, C (N x T), q (T x 3) rad}], rate_hz, desc) from the arguments."""
    from ..demo import data as demo_data

    if getattr(args, "blend", None) is not None:
        from ..addon import blend_inputs

        return blend_inputs.load_inputs(args)
    if not args.truth:
        raise SynergistError("give the inputs with --truth (ground_truth.json) or --blend (a .blend)")
    path = Path(args.truth)
    if path.is_dir():
        path = path / "ground_truth.json"
    truth = demo_data.load_truth(path)
    rate = float(truth.get("mocap_rate_hz", 100.0))
    W = rows_for_muscles(np.asarray(truth["W"], dtype=float), truth["muscles"], path)
    trials = [{"name": t["name"], "C": np.asarray(t["C"], dtype=float), "q": np.asarray(t["angles_rad"]).T}
              for t in truth["trials"]]
    if args.synergies:
        syn = read_json(args.synergies, "synergies")
        try:
            W = rows_for_muscles(np.asarray(syn["W"], dtype=float), syn.get("muscles", truth["muscles"]),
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
    return W, trials, rate, read_arm(args.desc)


def run_verb(args, verb, real, demo, real_targets=None):
    """The run of the verb ``verb`` (simulate, adapt, optimise): ``--model myoarm`` -> ``cli.myoarm``;
    real targets (``real_targets``, default: ``--targets`` given) -> ``real(args)``; else ``demo(args)``."""
    from . import myoarm

    own = myoarm.ARM_RUNS.get(getattr(args, "model", None))  # an arm with its own run (MyoArm on a recording)
    if own is not None:
        return own(args, verb)
    real_targets = args.targets is not None if real_targets is None else real_targets
    return real(args) if real_targets else demo(args)


def write_json(path, data):
    """Write ``data`` as indented JSON to ``path`` (its folder made)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(data, indent=2))


def _finish(args, result, desc, notes=(), write=write_json):
    """Print r^2 per DoF (and the notes), write ``--model-out`` and ``--out`` (with ``write``)."""
    from ..sim.thesis import model

    result["seed"] = args.seed
    for dof, value in result["r2"].items():
        print(f"r2 {dof} {value:.6f}")
    for note in notes:
        print(f"note: {note}")
    if "realtime_factor" in result:
        print(f"realtime_factor {result['realtime_factor']:.1f}")
    if args.model_out:
        model.export_mjcf(desc, args.model_out)
    if args.out:
        write(args.out, result)
    return 0


def run_real(args):
    """``simulate --targets FILE --synergies|--emg FILE``: the arm on real targets."""
    from ..workflows import experiment
    from . import target_options

    arm_note = []
    if not args.desc and args.synergies:  # the arm the synergies were made on: motion-synergies' arm.json beside them
        beside = Path(args.synergies).parent / "arm.json"
        if beside.exists():
            args.desc = str(beside)
            arm_note = [f"arm {beside} (written by motion-synergies beside the synergies; --desc to use another)"]
    inp = target_options.load(args, "simulate")
    desc, _ = target_options.load_desc(args)
    result = experiment.simulate_real(desc, inp)
    result["arm"] = str(args.desc or "default")
    return _finish(args, result, desc, arm_note + inp.drive.notes + inp.targets.notes,
                   write=target_options.write_report)


def run_demo(args):
    """``simulate --truth|--blend``: the demo's (or a .blend's) synergies and angles."""
    W, trials, rate, desc = load_inputs(args)
    return _finish(args, simulate_trials(desc, W, trials, rate, threads=args.threads), desc)


def run(args):
    return run_verb(args, "simulate", run_real, run_demo)
