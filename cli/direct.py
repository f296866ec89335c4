"""``synergist direct``: direct the throw, re-optimise the c_i keys for task goals (headless, bpy-free).

INPUT (a C3D with markers or an angles.csv: the first pose and the release time) and
``--synergies`` (e.g. from ``motion-synergies``); goals ``--release-speed V`` (m/s) or
``--release-speed +10%``, ``--target X Y Z`` (m, where the drag-free ball must land),
``--release-height H`` (m). Writes ``--out`` R.json with ``goal``, ``achieved``
(``release_speed_m_s``, ``release_height_m``, ``release_direction``, ``landing_m``),
``errors``, ``reached`` (every goal within its tolerance; exit code 4 when not, with the goal, what
was achieved and what held the throw back: keys at their bounds, saturated muscles), the new C and
keys; ``--synergies-out`` a synergies.json with the new C. Goals outside physical ranges are
refused up front: release speed 0-60 m/s (or at most +400 %), height -1..4 m, targets within 200 m.
The core is ``workflows.direct_files`` -> ``sim.direct``.
"""

import sys

from ..workflows import direct_files
from ..errors import SynergistError

HELP = "direct the throw: re-optimise the c_i keys for a release speed or a target point"


def add_arguments(parser):
    parser.add_argument("input", metavar="INPUT", help="the recording (C3D with markers, or angles.csv)")
    parser.add_argument("--synergies", required=True, help="synergies JSON (W, muscles, trials[C])")
    from ..sim.arm import ARMS, DEFAULT_KIND

    parser.add_argument("--model", default=DEFAULT_KIND, choices=list(ARMS), help=f"arm model (default {DEFAULT_KIND})")
    parser.add_argument("--desc", default=None, help="arm description JSON (default: arm.json next to the synergies)")
    parser.add_argument("--release-speed", default=None, help="goal release speed: m/s (12.5) or a change (+10%%)")
    parser.add_argument("--target", nargs=3, type=float, default=None, metavar=("X", "Y", "Z"),
                        help="target point (m) the ball must reach (drag-free flight, g = 9.81 m/s^2)")
    parser.add_argument("--release-height", type=float, default=None, help="goal release height (m)")
    parser.add_argument("--release-frame", type=int, default=None,
                        help="release frame at the synergies' rate (default: the recording's hand-speed peak)")
    parser.add_argument("--trial", default=None, help="trial name in the synergies JSON (default the first)")
    parser.add_argument("--synergies-out", default=None, help="also write a synergies JSON with the new C here")
    parser.add_argument("--out", required=True, help="report JSON")


def run(args):
    if args.release_speed is None and args.target is None and args.release_height is None:
        raise SynergistError("direct: give a goal: --release-speed V | --release-speed +10% | --target X Y Z "
                             "| --release-height H")
    rep = direct_files.direct_files(args.input, args.synergies, args.out, release_speed=args.release_speed,
                                    target=args.target, release_height=args.release_height,
                                    release_frame=args.release_frame, desc_path=args.desc, model=args.model,
                                    trial=args.trial, synergies_out=args.synergies_out)
    for key in ("release_speed_m_s", "release_height_m", "landing_m"):
        if key in rep["goal"]:
            print(f"goal {key} {rep['goal'][key]}  achieved {rep['achieved'][key]}  (original {rep['original'][key]})")
    for key, value in rep["errors"].items():
        print(f"error {key} {value:.4g}")
    print(f"release frame {rep['release_frame']}; {rep['message']}; seconds {rep['seconds']:.2f}; wrote {args.out}")
    if not rep["reached"]:
        print(f"synergist direct: {rep['message']}", file=sys.stderr)
        return 4  # as optimise's no progress: the report is written, the goal is not met
    return 0
