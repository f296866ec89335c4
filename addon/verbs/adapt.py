"""``synergist adapt``: offline muscle-parameter adaptation (thesis Eq 4.8) on one throw.

Same inputs as ``synergist simulate`` (``--truth``, ``--synergies``, ``--trial``, ``--desc``);
adapts [F0, l_mr, r, q_r] per DoF so the synergies reproduce the trial's angles, optionally
starting from parameters perturbed by ``--perturb`` (fraction, e.g. 0.3). Writes ``--out``
JSON (r^2 per DoF before and after, seconds, seed, per-DoF details) and ``--desc-out`` the
adapted description JSON. The core is :func:`adapt_trial` (arrays in, dict out).
"""

import json
from pathlib import Path

import numpy as np

from ...errors import SynergistError
from .simulate import _rows_for_muscles, add_common_arguments, load_inputs

HELP = "adapt the arm's muscle parameters (F0, l_mr, r, q_r per DoF) to a throw's joint angles"

DEMO_TRIAL = "throw_7m_01"


def add_arguments(parser):
    add_common_arguments(parser)
    parser.add_argument("--perturb", type=float, default=0.0,
                        help="start from parameters perturbed by this fraction (e.g. 0.3 = +/-30 %%)")
    parser.add_argument("--starts", type=int, default=4, help="seeded starts per DoF (default 4)")
    parser.add_argument("--desc-out", default=None, help="write the adapted arm description JSON here")


def adapt_trial(desc, W, C, q, rate_hz=100.0, perturb=0.0, starts=4, seed=0, threads=2):
    """Adapt ``desc`` (optionally perturbed by ``perturb``, seeded) to one throw: synergies
    W (6 x N), C (N x T), target angles q (T x 3) rad. Returns (adapted desc, JSON-ready dict)."""
    from ...sim import adapt

    if not 0.0 <= perturb < 1.0:
        raise SynergistError(f"adapt: --perturb {perturb!r} must be in [0, 1)")
    start = adapt.perturb(desc, perturb, seed=seed) if perturb else desc
    res = adapt.adapt(start, W, C, q, rate_hz=rate_hz, starts=starts, seed=seed, threads=threads)
    return res.desc, {"r2_before": res.r2_before, "r2_after": res.r2_after, "seconds": res.seconds,
                      "seed": res.seed, "perturb": perturb, "starts": starts, "per_dof": res.per_dof}


def run(args):
    from ...sim import model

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


def demo_stage_adapt(ctx):
    """Demo: adapt the default arm, perturbed by +/-30 % (seeded by ctx.seed), to one 7 m throw."""
    from ...sim import description

    truth = ctx.data["truth"]
    trials = {t["name"]: t for t in truth["trials"]}
    trial = trials.get(DEMO_TRIAL) or truth["trials"][-1]
    W = _rows_for_muscles(np.asarray(truth["W"], dtype=float), truth["muscles"], "ground truth")
    adapted, result = adapt_trial(description.default_description(), W, np.asarray(trial["C"]),
                                  np.asarray(trial["angles_rad"]).T, float(truth.get("mocap_rate_hz", 100.0)),
                                  perturb=0.3, seed=ctx.seed)
    (ctx.out / "arm_adapted.json").write_text(json.dumps(adapted, indent=2))
    ctx.data["arm_desc_adapted"] = adapted
    ctx.report["adapt"] = {"trial": trial["name"], "perturb": 0.3, "seed": ctx.seed,
                           "r2_before": result["r2_before"], "r2_after": result["r2_after"],
                           "seconds": result["seconds"], "description": "arm_adapted.json"}
    ctx.log("adapt: r2 after " + ", ".join(f"{k} {v:.4f}" for k, v in result["r2_after"].items())
            + f" in {result['seconds']:.1f} s")
