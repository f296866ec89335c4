"""``synergist motion-synergies``: synergies from motion alone, no EMG (headless, bpy-free).

INPUT: a C3D with markers or an angles.csv (``analysis.angles``). Inverse dynamics of the
recorded motion on the arm, static optimisation of the muscle activations, NMF with the
model-order rules, a tracking pass (``workflows.motion_synergies``). Writes DIR/synergies.json
(the ``extract`` format, so ``simulate --synergies`` takes it), activations.csv, residuals.csv,
arm.json (the arm adapted to the motion: ``--desc`` for ``simulate``) and report.json.
``--model myoarm`` (a C3D: the trunk's pose comes from the markers): MyoArm's fast build with
elv_angle, shoulder_rot, pro_sup and deviation prescribed from the recording (the thesis's
protocol), a feedback pass over all muscles, NMF of its activations, tracking and keyframe
refinement in synergy space (``motion_files_myoarm``); myoarm.json instead of arm.json.
"""

from ..workflows import motion_synergies as MS
from ..errors import SynergistError

HELP = "synergies from motion alone (inverse dynamics + static optimisation + NMF), no EMG"


def add_arguments(parser):
    parser.add_argument("input", metavar="INPUT", help="a C3D with markers, or an angles.csv")
    from ..sim.arm import ARMS, DEFAULT_KIND

    parser.add_argument("--model", default=DEFAULT_KIND, choices=list(ARMS), help=f"arm model (default {DEFAULT_KIND})")
    parser.add_argument("--n", default="auto", help="number of synergies: auto (by --rule) or K (default auto)")
    parser.add_argument("--rule", default=None, choices=["slope", "vaf", "mse"],
                        help="model-order rule (default slope on the thesis arm, vaf 90%% on MyoArm)")
    parser.add_argument("--restarts", type=int, default=20, help="NMF restarts (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the NMF restarts (default 0)")
    parser.add_argument("--rate", type=float, default=200.0, help="simulation sample rate in Hz (default 200)")
    parser.add_argument("--cutoff", type=float, default=10.0,
                        help="low-pass of the angles before inverse dynamics, Hz (default 10; 0 = none)")
    parser.add_argument("--no-adapt", action="store_true", help="keep the default arm (no adaptation to the motion)")
    parser.add_argument("--side", default="auto", choices=["auto", "R", "L"], help="arm side (default auto)")
    parser.add_argument("--out", required=True, help="output folder")


def run(args):
    if args.restarts < 1 or args.rate <= 0 or args.cutoff < 0:
        raise SynergistError(f"--restarts ({args.restarts}) must be >= 1, --rate ({args.rate}) > 0, "
                             f"--cutoff ({args.cutoff}) >= 0")
    rep = MS.motion_files(args.input, args.out, model=args.model, n=args.n, rule=args.rule, restarts=args.restarts,
                          seed=args.seed, rate_hz=args.rate, cutoff_hz=args.cutoff or None, adapt=not args.no_adapt,
                          side=args.side)
    print(f"{args.input}: {rep['n_synergies']} synergies (rule {rep['rule']}), seed {rep['seed']}")
    for dof, v in rep["r2_sim"].items():
        res = rep["static_optimisation_residual_Nm"].get(dof)
        if res is None:  # MyoArm: a DoF prescribed from the recording (the thesis's protocol)
            print(f"r2 {dof} {v:.4f}  (prescribed: follows the recording, not a result)")
            continue
        print(f"r2 {dof} {v:.4f}  static-optimisation residual {res['rms_Nm']:.3g} N m rms "
              f"(inverse dynamics {res['rms_id_Nm']:.3g} N m rms)")
    print(f"seconds {sum(rep['seconds'].values()):.1f}")
    print(f"wrote {args.out}/" + ", ".join(rep.get("files", [])))
    return 0
