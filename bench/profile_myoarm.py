"""Profile of MyoArm's interactive and batch paths (issue 20): where the time goes, per part.

Four runs, each split into parts by timing wrappers put round the functions that do each part
(a part's time is its own, without the parts nested in it; "other" is the rest of the run):

1. a live update (addon/scene/live.py) after a c_1 key edit, on bench/live_myoarm.py's scene
   (a Mixamo-like rig, 2 s at 100 fps, 2 synergies over the demo's six muscles), ``--repeats``
   updates: fingerprint, sampling W(t) and C, excitations, trunk, rollout (``mujoco.rollout``),
   rig poses (MyoArm's bodies -> ISB angles -> bone rotations), bake (quaternions, F-curve writes);
   all at once (headless), then as the UI does it (the shown frame first with the playhead at the
   edited key; "the rest of the clip" is the finishing call, its own parts inside it);
2. a full Simulate of that scene with the muscle paths on: gather, rollout, poses and paths,
   drawing the paths, bake;
3. the key optimisation of bench/myoarm.py's real clip (2 s of the shared upper-limb EMG trial,
   adapted MyoArm, march + global): rollouts, difference Jacobians, the march's own work, the
   solvers (``mujoco.minimize``, the march's trust region), curves and residuals; then its
   re-optimisation after one key moved, warm from that solve (``optimise_keys(warm=...)``);
4. ``motion-synergies --model myoarm`` (``workflows.motion_synergies.motion_files``, defaults) on
   one shared pitch (``--pitch``, default 000870; ``--no-pitch`` skips it): targets, inverse
   dynamics, strength fit, static optimisation, tracking (computed muscle control), NMF,
   refinement, physics block, with the rollouts inside them counted apart.
Prints each part's seconds and share. Run: ``.venv/bin/python bench/profile_myoarm.py
[--repeats 10] [--pitch 000870 | --no-pitch] [--live-only]`` (Blender's ``bpy`` module in the venv).
"""

import argparse
import os
import sys
import tempfile
import threading
import time
import warnings
from collections import defaultdict
from pathlib import Path

warnings.simplefilter("ignore")
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))  # the folder holding the package
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests" / "blender"))

PITCHES = HERE.parent / ".." / "shared" / "data" / "real-throws"


class Parts:
    """Timing wrappers: ``wrap(owner, name, part)`` replaces ``owner.name`` with a timed call;
    nested wrapped calls count for their own part only."""

    def __init__(self):
        self.t = defaultdict(float)
        self._stack = []
        self._undo = []

    def wrap(self, owner, name, part, within=False):
        """``within``: the part is named after the part that calls it (``rollout in <part>``)."""
        fn = getattr(owner, name)

        def timed(*a, **k):
            if threading.current_thread() is not threading.main_thread():
                return fn(*a, **k)  # a worker lane's share: timed as a whole by the main thread's caller
            t0 = time.perf_counter()
            label = part
            if within:
                label = f"{part} in {self._stack[-1][0]}" if self._stack else part
            self._stack.append([label, 0.0])
            try:
                return fn(*a, **k)
            finally:
                dt = time.perf_counter() - t0
                _, inner = self._stack.pop()
                self.t[label] += dt - inner
                if self._stack:
                    self._stack[-1][1] += dt

        setattr(owner, name, timed)
        self._undo.append((owner, name, fn))

    def undo(self):
        for owner, name, fn in reversed(self._undo):
            setattr(owner, name, fn)
        self._undo.clear()

    def report(self, title, total_s, runs=1):
        self.t["other"] = max(0.0, total_s - sum(v for k, v in self.t.items() if k != "other"))
        print(f"\n{title}: {total_s / runs * 1000:.1f} ms per run ({runs} run(s))" if total_s / runs < 2 else
              f"\n{title}: {total_s / runs:.2f} s per run ({runs} run(s))")
        for part, v in sorted(self.t.items(), key=lambda kv: -kv[1]):
            per = v / runs
            print(f"  {part:34s} {per * 1000:10.1f} ms  {100 * v / max(total_s, 1e-12):5.1f} %")


def rollout_parts(parts):
    import mujoco.rollout

    parts.wrap(mujoco.rollout.Rollout, "rollout", "rollout", within=True)


def live_and_simulate(repeats):
    import synergist
    from synergist.addon.bridge import fcurves
    from synergist.addon.scene import arm_pose, controls, live, simulate as simulate_scene
    from synergist.addon.scene.arms.myoarm import simulate as myo_scene
    from synergist.sim import rig_pose
    from synergist.sim.base import BaseTrajectory
    from synergist.sim.myoarm import muscle_map

    import live_myoarm as LM
    from live import time_live_updates

    synergist.register()
    scene, obj = LM.build()
    s = scene.synergist_sim
    s.model, s.muscle_paths = "myoarm", True
    simulate_scene.simulate_scene(scene)  # builds and caches the model

    def common(p):
        rollout_parts(p)
        p.wrap(controls, "sample_synergies", "sample W(t), C")
        p.wrap(muscle_map.MuscleMap, "excitations", "excitations (W c -> muscles)")
        p.wrap(BaseTrajectory, "controls", "trunk controls")
        p.wrap(myo_scene, "_kinematics", "rig poses: model bodies (and paths)")
        p.wrap(rig_pose, "shoulder_euler", "rig poses: angles, bone rotations")
        p.wrap(rig_pose, "shoulder_angles_of_euler", "rig poses: angles, bone rotations")
        p.wrap(rig_pose, "local_rotations", "rig poses: angles, bone rotations")
        p.wrap(rig_pose, "quaternions_of_many", "bake: quaternions")
        p.wrap(fcurves, "set_key_values", "bake: F-curve writes")
        p.wrap(fcurves, "write_keys", "bake: F-curve writes")
        p.wrap(arm_pose, "bake", "bake: the rest")

    live.enable(scene)
    time_live_updates(scene, obj, 3)  # warm
    p = Parts()
    common(p)
    p.wrap(live, "fingerprint", "fingerprint of the keys")
    t0 = time.perf_counter()
    time_live_updates(scene, obj, repeats)
    p.undo()
    p.report(f"live update, MyoArm, 2 s clip (edit: the middle c_1 key; {fcurves.__name__.split('.')[0]})",
             time.perf_counter() - t0, repeats)
    # the UI's update: the shown frame first (the playhead at the edited key), then the rest of
    # the clip once the edits pause (live.finish), each phase in its own profile
    edit, key_frame = LM._editor(obj)
    scene.frame_set(key_frame)
    shown, rest = Parts(), Parts()
    t_shown = t_rest = 0.0
    for k in range(repeats):
        edit(k)
        common(shown)
        shown.wrap(live, "fingerprint", "fingerprint of the keys")
        t0 = time.perf_counter()
        live.update_now(scene, shown_first=True)
        t_shown += time.perf_counter() - t0
        shown.undo()
        common(rest)
        t0 = time.perf_counter()
        live.finish(scene)
        t_rest += time.perf_counter() - t0
        rest.undo()
    shown.report("live update as the UI does it: the shown frame first (the playhead at the edited key)", t_shown,
                 repeats)
    rest.report("... and the rest of the clip once the edits pause (live.finish)", t_rest, repeats)
    scene.frame_set(scene.frame_start)
    live.disable()

    p = Parts()
    common(p)
    p.wrap(simulate_scene, "gather", "gather (scene -> inputs)")
    p.wrap(myo_scene, "draw_paths", "draw the muscle paths")
    n = 3
    t0 = time.perf_counter()
    for _ in range(n):
        simulate_scene.simulate_scene(scene)
    p.undo()
    p.report("Simulate, MyoArm, 2 s clip, muscle paths on", time.perf_counter() - t0, n)


def optimise_real_clip():
    from synergist.analysis import angles
    from synergist.sim import keys as K, solver
    from synergist.sim.arm import load_arm
    from synergist.sim.myoarm import adapt as MA, optimise as MO
    from synergist.workflows import myoarm_trial as P
    import mujoco.minimize

    import myoarm as BM

    ch, W, C, _ = P.synergies_from(BM.DATA, n=2, seed=BM.SEED, restarts=5)
    ja = angles.from_c3d(str(BM.DATA))
    arm = load_arm("myoarm", **BM.FAST)
    Wn, Cc, base, q, frames = BM.clip_inputs(arm, ch, W, C, ja)
    mm = arm.muscle_map(ch)
    u = mm.excitations(Wn, Cc)
    q0 = q[frames[0]]
    ad = MA.adapt(arm.model, u, q, 100.0, q0=q0, base=base, max_iter=6, frames=frames)
    T = u.shape[0]
    kf = K.key_grid(T, 10)
    def key_parts():  # the key optimisation's parts (the same wrappers for both runs)
        p = Parts()
        rollout_parts(p)
        p.wrap(MO.KeyProblem, "fd_jacobian", "difference Jacobians (own work)")
        p.wrap(MO.KeyProblem, "march", "march (own work)")
        p.wrap(MO.KeyProblem, "curves", "curves from keys")
        p.wrap(MO.KeyProblem, "_residual", "residuals")
        p.wrap(MO.KeyProblem, "_evaluate_side_by_side", "LM trial points (two lanes, rollouts in threads)")
        p.wrap(mujoco.minimize, "least_squares", "solver (mujoco.minimize)")
        p.wrap(solver, "trust_region", "solver (trust region: the march's windows)")
        return p

    p = key_parts()
    t0 = time.perf_counter()
    res = MO.optimise_keys(ad.model, mm, Wn, kf, Cc[:, kf], frames, q[frames], n_frames=T, q0=q0, base=base,
                           max_iter=15, C_orig=Cc, march=True, lookahead=20)
    p.undo()
    p.report(f"Optimise (keys), MyoArm, bench/myoarm.py's real clip ({res.iterations} iterations, "
             f"{res.rollouts:.0f} throw-equivalents)", time.perf_counter() - t0)
    # the animator's re-optimisation after one key moved (+0.05): warm from that solve
    v = res.key_values.copy()
    v[0, v.shape[1] // 2] = min(1.0, v[0, v.shape[1] // 2] + 0.05)
    p = key_parts()
    t0 = time.perf_counter()
    w = MO.optimise_keys(ad.model, mm, Wn, kf, v, frames, q[frames], n_frames=T, q0=q0, base=base, max_iter=15,
                         C_orig=Cc, march=True, lookahead=20, warm=res.warm)
    p.undo()
    p.report(f"Re-optimise after one key +0.05, warm ({w.iterations} iterations, {w.rollouts:.0f} "
             f"throw-equivalents)", time.perf_counter() - t0)


def motion_synergies(pitch):
    from synergist.sim import static_opt
    from synergist.sim.myoarm import arm as MA, motion as MM, optimise as MO, strength as ST
    from synergist.workflows import motion_synergies as WM

    names = sorted(PITCHES.glob(f"{pitch}*.c3d"))
    if not names:
        print(f"\nmotion-synergies: no pitch {pitch!r} under {PITCHES}")
        return
    p = Parts()
    rollout_parts(p)
    p.wrap(MA.MyoArm, "motion", "targets (markers -> angles)")
    p.wrap(WM, "myoarm_model", "model builds (MjSpec -> MjModel)")
    p.wrap(MA.MyoArm, "inverse", "inverse dynamics")
    p.wrap(ST, "fit", "strength fit")
    p.wrap(static_opt, "static_optimisation", "static optimisation")
    p.wrap(static_opt, "torque_maps", "static optimisation")
    p.wrap(MM, "track", "tracking (computed muscle control)")
    p.wrap(WM, "_sweep", "NMF and the model order")
    p.wrap(MO, "optimise_keys", "refinement (key optimisation)")
    p.wrap(MO.KeyProblem, "fd_jacobian", "refinement: difference Jacobians")
    p.wrap(MO.KeyProblem, "march", "refinement: march")
    p.wrap(WM, "myoarm_physics", "physics block")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        WM.motion_files(str(names[0]), tmp, model="myoarm")
        p.undo()
        p.report(f"motion-synergies --model myoarm, {names[0].name} (defaults)", time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--pitch", default="000870")
    ap.add_argument("--no-pitch", action="store_true")
    ap.add_argument("--live-only", action="store_true", help="only the live updates and the Simulate")
    args = ap.parse_args()
    print(f"# bench/profile_myoarm.py  cpus {os.cpu_count()}  repeats {args.repeats}")
    live_and_simulate(args.repeats)
    if args.live_only:
        return 0
    optimise_real_clip()
    if not args.no_pitch:
        motion_synergies(args.pitch)
    return 0


if __name__ == "__main__":
    sys.exit(main())
