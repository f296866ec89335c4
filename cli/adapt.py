"""``synergist adapt``: offline muscle-parameter adaptation (thesis Eq 4.8) on one throw.

Same inputs as ``synergist simulate`` (``--truth``, ``--synergies``, ``--trial``, ``--desc``);
adapts [F0, l_mr, r, q_r] per DoF so the synergies reproduce the trial's angles, optionally
starting from parameters perturbed by ``--perturb`` (fraction, e.g. 0.3). Writes ``--out``
JSON (r^2 per DoF before and after, seconds, seed, per-DoF details) and ``--desc-out`` the
adapted description JSON. The core is ``sim.trials.adapt_trial`` (arrays in, dict out).
"""

import json
from pathlib import Path

from .. import defaults
from ..errors import SynergistError
from ..sim.trials import adapt_trial
from .simulate import add_common_arguments, load_inputs

HELP = "adapt the arm's muscle parameters (F0, l_mr, r, q_r per DoF) to a throw's joint angles"

def add_arguments(parser):
    add_common_arguments(parser)
    parser.add_argument("--perturb", type=float, default=0.0,
                        help="demo only: start from parameters perturbed by this fraction (e.g. 0.3 = "
                             "+/-30 %%); never on --targets")
    parser.add_argument("--starts", type=int, default=defaults.ADAPT["starts"],
                        help=f"seeded starts per DoF (default {defaults.ADAPT['starts']})")
    parser.add_argument("--max-iter", type=int, default=defaults.ADAPT["max_iter"],
                        help=f"local-solver iterations per start (default {defaults.ADAPT['max_iter']})")
    parser.add_argument("--scatter", type=int, default=defaults.ADAPT["scatter"],
                        help=f"scatter-search candidates per DoF (default {defaults.ADAPT['scatter']})")
    parser.add_argument("--desc-out", default=None, help="write the adapted arm description JSON here")

def run_real(args):
    """``adapt --targets FILE --synergies|--emg FILE``: Eq 4.8 on real targets, physiological bounds."""
    from ..sim import experiment, model
    from . import target_options

    if args.perturb:
        raise SynergistError("adapt: --perturb is a demo setting; real --targets start from the given arm")
    inp = target_options.load(args, "adapt")
    desc, _ = target_options.load_desc(args)
    adapted, result = experiment.adapt_real(desc, inp, starts=args.starts, seed=args.seed,
                                            max_iter=args.max_iter, scatter=args.scatter, threads=args.threads)
    for dof in result["r2_after"]:
        print(f"r2 {dof} before {result['r2_before'][dof]:.4f} after {result['r2_after'][dof]:.4f}")
    for note in result["on_bounds"] + inp.drive.notes + inp.targets.notes:
        print(f"note: {note}")
    print(f"seconds {result['seconds']:.2f}")
    if args.out:
        target_options.write_report(args.out, result)
    if args.desc_out:
        Path(args.desc_out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.desc_out).write_text(json.dumps(adapted, indent=2))
    if args.model_out:
        model.export_mjcf(experiment.split_adapted(adapted)[0], args.model_out)
    return 0


def run(args):
    if getattr(args, "model", "thesis") == "myoarm":  # H5: MyoArm on a recording
        from . import myoarm

        return myoarm.run(args, "adapt")
    from ..sim import model

    if args.targets is not None:
        return run_real(args)
    W, trials, rate, desc = load_inputs(args)
    if len(trials) != 1:
        if args.trial:
            raise SynergistError("adapt: give exactly one trial with --trial")
        trials = trials[:1]
    t = trials[0]
    adapted, result = adapt_trial(desc, W, t["C"], t["q"], rate, args.perturb, args.starts, args.seed, args.threads)
    result["trial"] = t["name"]
    for dof in result["r2_after"]:
        print(f"r2 {dof} before {result['r2_before'][dof]:.4f} after {result['r2_after'][dof]:.6f}")
    print(f"seconds {result['seconds']:.2f}")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(result, indent=2))
    if args.desc_out:
        Path(args.desc_out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.desc_out).write_text(json.dumps(adapted, indent=2))
    if args.model_out:
        model.export_mjcf(adapted, args.model_out)
    return 0
