"""Benchmark of the physics in the MyoArm motion report (issue 22, item 6), per shared pitch.

For each pitch of ``../shared/data/real-throws`` (read in place, never copied):
``workflows.motion_synergies.motion_files(path, tmp, model="myoarm")`` with its defaults, timed
(wall s, goal <= 60 s per pitch on this 2-core machine), then a table from ``report["physics"]``
("missing" where the report has no such value): release hand speed (m/s) recorded vs
simulated, peak elbow extension and internal-rotation velocity (deg/s) simulated vs recorded vs
the dataset's own values (its README, Visual3D, 20 Hz filter), the shoulder's internal-rotation
torque (N m: the inverse dynamics' peak in arm cocking, where the literature reports it, the
simulated muscles' own there, and the inverse dynamics' peak over the throwing phase) and the
recorded maximum external rotation (deg). The recorded hand marker is also
measured directly (``analysis.hand_marker.recorded_hand``: peak and release speed).
Each pitch runs a second time with the key optimisation's settings before issue 20 (old/new
wall time; ``--no-old`` skips it). Run: ``.venv/bin/python bench/physics.py [--pitch 000870]
[--out DIR] [--no-old]``.
"""

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the folder holding the package
warnings.simplefilter("ignore")

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real-throws"
PITCHES = ["000870_003252_74_195_002_FF_808.c3d", "001002_003132_72_216_001_FF_924.c3d"]
# the dataset's "points of interest" (README): peak internal-rotation and elbow-extension velocity, deg/s
DATASET = {"000870": {"ir": 4494.0, "ext": 2759.7}, "001002": {"ir": 4590.5, "ext": 2536.7}}
GOAL_S = 60.0       # s per pitch (issue 22)
GOAL_FAST_S = 30.0  # s per pitch (issue 20)


def _get(block, key, which):
    v = (block or {}).get(key)
    v = v.get(which) if isinstance(v, dict) else None
    return v


def _f(x, fmt="{:.1f}"):
    return "missing" if x is None else fmt.format(x)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pitch", action="append", default=None,
                    help="a file name or its first digits (repeatable; default: both pitches)")
    ap.add_argument("--out", default=None, help="keep the outputs under this folder (default: a temporary one)")
    ap.add_argument("--no-old", action="store_true",
                    help="skip the second run of each pitch with the settings before issue 20")
    args = ap.parse_args()
    names = [p for p in PITCHES if not args.pitch or any(p.startswith(s) for s in args.pitch)]
    if not names:
        ap.error(f"--pitch {args.pitch}: choose from {', '.join(PITCHES)}")

    from synergist.analysis.hand_marker import recorded_hand
    from synergist.workflows.motion_synergies import motion_files

    print(f"# bench/physics.py  cpus {os.cpu_count()}  motion_files(model='myoarm', defaults)  goal {GOAL_S:g} s")
    rows = []
    for name in names:
        src = DATA / name
        if not src.is_file():
            sys.exit(f"shared test data missing: {src}")
        hand = recorded_hand(src)
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(args.out) / src.stem if args.out else Path(tmp)
            t0 = time.perf_counter()
            report = motion_files(src, out, model="myoarm")
            wall = time.perf_counter() - t0
        old = None if args.no_old else _old_wall(src)
        ph = report.get("physics")
        ref = DATASET[name[:6]]
        rows.append((name[:6], hand, ph, ref, wall))
        if old is not None:
            print(f"{name}: settings before issue 20 (mujoco.minimize LM one trial point at a time, 4 locality "
                  f"groups, unpruned build): {old[0]:.1f} s "
                  f"(old/new {old[0] / wall:.2f}); refinement score {old[1]:.4g} (new "
                  f"{report['refinement']['score']:.4g})", flush=True)
        print(f"{name}: {wall:.1f} s, hand marker {'+'.join(hand.markers)} ({hand.side}) peak "
              f"{hand.peak_speed_m_s:.2f} m/s at {hand.peak_s:.3f} s, release {hand.release_speed_m_s:.2f} m/s "
              f"at {hand.release_s:.3f} s; physics block {'present' if ph else 'missing'}", flush=True)

    head = ("pitch", "v_rel rec", "v_rel sim", "ext sim", "ext rec", "ext OBP", "IR sim", "IR rec", "IR OBP",
            "IRt cock", "IRt sim", "IRt phase", "MER rec", "wall s")
    print("\n" + "  ".join(f"{h:>9}" for h in head))
    print("  ".join(f"{'':>9}" for _ in head[:1]) + "  " + "  ".join(f"{u:>9}" for u in
          ("m/s", "m/s", "deg/s", "deg/s", "deg/s", "deg/s", "deg/s", "deg/s", "N m", "N m", "N m", "deg", "s")))
    for pid, hand, ph, ref, wall in rows:
        cells = [pid,
                 _f(_get(ph, "release_hand_speed_m_s", "recorded"), "{:.2f}"),
                 _f(_get(ph, "release_hand_speed_m_s", "simulated"), "{:.2f}"),
                 _f(_get(ph, "peak_elbow_extension_deg_s", "simulated"), "{:.0f}"),
                 _f(_get(ph, "peak_elbow_extension_deg_s", "recorded"), "{:.0f}"),
                 f"{ref['ext']:.0f}",
                 _f(_get(ph, "peak_internal_rotation_deg_s", "simulated"), "{:.0f}"),
                 _f(_get(ph, "peak_internal_rotation_deg_s", "recorded"), "{:.0f}"),
                 f"{ref['ir']:.0f}",
                 _f(_get(ph, "peak_internal_rotation_torque_arm_cocking_n_m", "inverse_dynamics"), "{:.0f}"),
                 _f(_get(ph, "peak_internal_rotation_torque_arm_cocking_n_m", "simulated"), "{:.0f}"),
                 _f(_get(ph, "peak_internal_rotation_torque_n_m", "inverse_dynamics"), "{:.0f}"),
                 _f(_get(ph, "max_external_rotation_deg", "recorded"), "{:.0f}"),
                 f"{wall:.1f}"]
        print("  ".join(f"{c:>9}" for c in cells))
    print("IRt: shoulder internal-rotation torque, inverse dynamics of the recording (cock: arm cocking, to max "
          "external rotation, where the literature reports 67 +- 11 N m, Fleisig 1995; sim: the simulated muscles' "
          "own there; phase: the whole throwing phase); MER: max external rotation")
    big4 = ("elv_angle", "shoulder_elv", "shoulder_rot", "elbow_flexion")
    print("\nwhy the throw falls short (physics.capacity): muscles at full activation (fitted strength) against the "
          "inverse dynamics, rms shortfall N m before release / within release +- 25 ms / after; the all-muscle "
          "feedback pass's first frame > 15 deg off, ms before release")
    for pid, hand, ph, ref, wall in rows:
        cap = (ph or {}).get("capacity") or {}
        sh, lost = cap.get("capacity_shortfall_n_m") or {}, cap.get("feedback_tracking_lost_s") or {}
        cells = []
        for d in big4:
            v = sh.get(d) or {}
            t = lost.get(d)
            cells.append(f"{d} {_f(v.get('before_release'))}/{_f(v.get('release'))}/{_f(v.get('after_release'))} "
                         f"lost {'never' if t is None else f'{-t * 1000:.0f}'}")
        print(f"   {pid}  " + "; ".join(cells) if cap else f"   {pid}  missing")
    print("\nmuscle paths where the pitch leaves the published ranges (physics.muscle_paths): moment arms that "
          "reverse, muscles that still pull further out at the extreme")
    for pid, hand, ph, ref, wall in rows:
        note = ((ph or {}).get("muscle_paths") or {}).get("path_note")
        print(f"   {pid}  {note or 'none'}")
    worst = max(r[-1] for r in rows)
    print(f"\ngoal {GOAL_S:g} s per pitch (issue 22): {'met' if worst <= GOAL_S else 'missed'} (slowest {worst:.1f} s); "
          f"goal {GOAL_FAST_S:g} s (issue 20): " + ", ".join(f"{r[0]} {'met' if r[-1] <= GOAL_FAST_S else 'missed'}"
                                                           for r in rows))


def _old_wall(src):
    """(wall s, refinement score) of ``motion_files`` with the key optimisation's settings before
    issue 20: difference columns in 4 locality groups, mujoco.minimize's Levenberg-Marquardt with its
    default regulariser step and its trial points one by one (``optimise_keys(march_method="lm",
    ahead=1)``), on the unpruned MyoArm build (``spec.build(prune=False)``: the same physics bit for bit)."""
    import functools

    from synergist.sim.myoarm import optimise as MO
    from synergist.sim.myoarm import spec as Sp
    from synergist.workflows.motion_synergies import motion_files

    keep, keep_build = MO.optimise_keys, Sp.build
    MO.optimise_keys = functools.partial(MO.optimise_keys, groups=4, march_method="lm", ahead=1)
    Sp.build = functools.partial(Sp.build, prune=False)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            rep = motion_files(src, tmp, model="myoarm")
            return time.perf_counter() - t0, rep["refinement"]["score"]
    finally:
        MO.optimise_keys, Sp.build = keep, keep_build


if __name__ == "__main__":
    main()
