"""``synergist adapt``: offline muscle-parameter adaptation (thesis Eq 4.8) on one throw.

Same inputs as ``synergist simulate`` (``--truth``, ``--synergies``, ``--trial``, ``--desc``);
adapts [F0, l_mr, r, q_r] per DoF so the synergies reproduce the trial's angles, optionally
starting from parameters perturbed by ``--perturb`` (fraction, e.g. 0.3). Writes ``--out``
JSON (r^2 per DoF before and after, seconds, seed, per-DoF details) and ``--desc-out`` the
adapted description JSON. The core is ``workflows.trials.adapt_trial`` (arrays in, dict out).
"""

from .. import defaults
from ..errors import SynergistError
from ..workflows.trials import adapt_trial
from .simulate import add_common_arguments, load_inputs, run_verb, write_json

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

def _finish(args, result, adapted, exported, notes=(), write=write_json):
    """Print r^2 before/after per DoF (and the notes); write ``--out`` (with ``write``),
    ``--desc-out`` (the adapted description) and ``--model-out`` (the MJCF of ``exported``)."""
    from ..sim.thesis import model

    for dof in result["r2_after"]:
        print(f"r2 {dof} before {result['r2_before'][dof]:.4f} after {result['r2_after'][dof]:.6f}")
    for note in notes:
        print(f"note: {note}")
    print(f"seconds {result['seconds']:.2f}")
    if args.out:
        write(args.out, result)
    if args.desc_out:
        write_json(args.desc_out, adapted)
    if args.model_out:
        model.export_mjcf(exported, args.model_out)
    return 0


def run_real(args):
    """``adapt --targets FILE --synergies|--emg FILE``: Eq 4.8 on real targets, physiological bounds."""
    from ..workflows import experiment
    from . import target_options

    if args.perturb:
        raise SynergistError("adapt: --perturb is a demo setting; real --targets start from the given arm")
    inp = target_options.load(args, "adapt")
    desc, _ = target_options.load_desc(args)
    adapted, result = experiment.adapt_real(desc, inp, starts=args.starts, seed=args.seed,
                                            max_iter=args.max_iter, scatter=args.scatter, threads=args.threads)
    return _finish(args, result, adapted, experiment.split_adapted(adapted)[0],
                   result["on_bounds"] + inp.drive.notes + inp.targets.notes, write=target_options.write_report)


def run_demo(args):
    """``adapt --truth|--blend``: one throw of the demo (or a .blend), optionally from a perturbed arm."""
    W, trials, rate, desc = load_inputs(args)
    if len(trials) != 1:
        if args.trial:
            raise SynergistError("adapt: give exactly one trial with --trial")
        trials = trials[:1]
    t = trials[0]
    adapted, result = adapt_trial(desc, W, t["C"], t["q"], rate, args.perturb, args.starts, args.seed, args.threads,
                                  max_iter=args.max_iter, scatter=args.scatter)
    result["trial"] = t["name"]
    return _finish(args, result, adapted, adapted)


def run(args):
    return run_verb(args, "adapt", run_real, run_demo)
