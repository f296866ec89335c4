"""The real-target options shared by ``simulate``, ``adapt`` and ``optimise`` (parsing only).

``--targets FILE`` (an angles.csv or a C3D: ``sim.thesis.targets``) with ``--synergies FILE`` or
``--emg FILE`` for the drive (``workflows.drive``); the work is ``workflows.experiment``.
"""

from pathlib import Path

from ..errors import SynergistError


def add_arguments(parser, synergies=False):
    """Add --targets, --emg, --muscle-map, --window, --side, --markers (and --synergies when
    the verb has none yet)."""
    g = parser.add_argument_group("real targets (the thesis experiment on a recording)")
    g.add_argument("--targets", default=None, metavar="FILE",
                   help="joint-angle targets: an angles.csv (synergist angles) or a C3D (angles computed "
                        "on the fly); drive it with --synergies or --emg")
    if synergies:
        g.add_argument("--synergies", default=None, metavar="FILE", help="synergies JSON (synergist extract)")
    g.add_argument("--emg", default=None, metavar="FILE",
                   help="drive the muscles with this recording's EMG envelopes instead of synergies")
    g.add_argument("--muscle-map", default=None, metavar="MAP",
                   help="arm muscle <- EMG muscle, e.g. m5=Bic,m6=none (none: no drive); default "
                        "m1..m6 <- DeltA, DeltP, Bic, TrpLg, WrstF, WrstE")
    g.add_argument("--window", default=None, metavar="START:STOP",
                   help="use only START..STOP seconds of the trial (either side may be empty)")
    g.add_argument("--side", default="auto", choices=("auto", "R", "L"),
                   help="arm of a C3D's targets (default auto: the faster hand)")
    g.add_argument("--markers", default=None, metavar="MAP", help="marker mapping file (JSON or TOML) for a C3D")
    g.add_argument("--shoulder-angle", default="elevation", choices=("elevation", "flexion"),
                   help="anatomical angle of the arm's shoulder hinge: ISB elevation (default: defined in "
                        "every plane) or flexion in the thorax's sagittal plane")


def wants_real(args):
    """True when the run is on real targets (``--targets`` an angles.csv or a C3D)."""
    t = getattr(args, "targets", None)
    return t is not None and Path(t).suffix.lower() in (".csv", ".c3d")


def check_exclusive(args, verb):
    """One-line errors for demo inputs mixed with real targets."""
    if getattr(args, "truth", None) or getattr(args, "blend", None) is not None:
        raise SynergistError(f"{verb}: --targets {args.targets} takes its drive from --synergies or --emg, "
                             f"not from --truth or --blend")
    if getattr(args, "emg", None) and getattr(args, "synergies", None):
        raise SynergistError(f"{verb}: give --synergies or --emg, not both")


def load(args, verb):
    """``workflows.experiment.Inputs`` from the parsed arguments."""
    from ..workflows import experiment
    from ..sim.thesis import targets

    check_exclusive(args, verb)
    desc, _ = load_desc(args)
    return experiment.load_inputs(args.targets, synergies=args.synergies, emg=args.emg, trial=args.trial,
                                  muscle_map=args.muscle_map, window=targets.parse_window(args.window),
                                  side=args.side, markers=args.markers, shoulder=args.shoulder_angle,
                                  desc=desc)


def load_desc(args):
    """(arm, arm before adaptation or None) from ``--desc`` (default: the default arm)."""
    from ..analysis.json_file import read_json
    from ..sim.thesis import description
    from ..workflows import experiment

    if not args.desc:
        return description.default_description(), None
    return experiment.split_adapted(read_json(args.desc, "arm description"))


def write_report(path, report, traj_key="trajectories"):
    """Write the JSON report and its trajectories as a CSV beside it (named in the JSON)."""
    import json

    from ..workflows import report as Rp

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if traj_key in report:
        csv_path = Rp.write_csv(Rp.csv_beside(path), report[traj_key])
        report["trajectories_csv"] = csv_path.name
    path.write_text(json.dumps(report, indent=1))
    return path
