"""``synergist angles``: a C3D's markers -> anatomical joint angles of the arm (headless, bpy-free).

Writes DIR/angles.csv (``time_s`` and ``<dof>_deg`` columns), DIR/angles.json (side, marker map,
rate, filter, glenohumeral centre, conventions, ``max_deg`` / ``min_deg`` per column, events
with ``release_s``), DIR/angles.mot (OpenSim motion file) and DIR/angles.png. The work is
``analysis.angles`` (ISB, Wu et al. 2005, and the throwing conventions).
"""

import numpy as np

from ..analysis import angles
from ..errors import SynergistError

HELP = "anatomical joint angles of the arm (ISB and throwing conventions) from a C3D's markers"


def add_arguments(parser):
    parser.add_argument("input", metavar="INPUT", help="a C3D file with marker trajectories")
    parser.add_argument("--side", default="auto", choices=["auto", "R", "L", "r", "l"],
                        help="arm: auto (the hand with the higher peak speed), R or L (default auto)")
    parser.add_argument("--markers", default=None, metavar="MAP",
                        help="marker map (.json or .toml: thorax C7/IJ/PX/T8, R or L SHO/EL/EM/RS/US/HAND); "
                             "default: recognise Plug-in Gait or the upper-limb set from the labels")
    parser.add_argument("--cutoff", type=float, default=20.0,
                        help="low-pass cut-off of the markers in Hz, zero-phase Butterworth (default 20; 0 = none)")
    parser.add_argument("--max-gap", type=float, default=0.1,
                        help="longest marker gap in s that is filled (default 0.1); longer ones give NaN")
    parser.add_argument("--gh", default="auto", choices=["auto", "offset", "score"],
                        help="glenohumeral centre: acromion offset, SCoRE functional, or auto (default)")
    parser.add_argument("--out", default="out/angles", help="output folder (default out/angles)")


def run(args):
    if not args.input.lower().endswith(".c3d"):
        raise SynergistError(f"{args.input}: the angles verb reads a .c3d file")
    if args.cutoff < 0 or args.max_gap < 0:
        raise SynergistError(f"--cutoff ({args.cutoff}) and --max-gap ({args.max_gap}) must be >= 0")
    ja = angles.from_c3d(args.input, side=args.side, markers=args.markers,
                         cutoff_hz=args.cutoff or None, max_gap_s=args.max_gap, gh=args.gh)
    paths = angles.write_all(ja, args.out)
    speeds = ", ".join(f"{s} {v:.1f} m/s" for s, v in ja.peak_hand_speed_mps.items())
    print(f"{args.input}: {ja.side} arm ({ja.marker_set} markers; peak hand speed {speeds}); "
          f"{len(ja.time_s)} frames at {ja.rate_hz:g} Hz; glenohumeral centre: {ja.gh_method}")
    for key in ("elbow_flexion", "shoulder_external_rotation", "shoulder_abduction",
                "shoulder_horizontal_abduction"):
        d = ja.deg(key)
        print(f"  {key}: {float(np.nanmin(d)):.1f} .. {float(np.nanmax(d)):.1f} deg")
    for name, t in ja.events.items():
        print(f"  {name} = {t:.3f} s")
    if ja.gaps:
        print(f"  {len(ja.gaps)} marker gap(s) longer than {args.max_gap:g} s: angles NaN there")
    print("wrote " + ", ".join(paths.values()))
    return 0

