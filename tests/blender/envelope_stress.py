"""Write Envelope control points hundreds of times in one Blender process (run as a script by
test_envelope_stress.py, so that a native crash is a failed test with its trace, not a dead run).

``python envelope_stress.py ROUNDS [bridge|attribute]``: ``bridge`` writes through
``addon/bridge/fcurves.write_modifiers`` (the product's path, used by Restore); ``attribute``
writes ``point.min`` / ``point.max`` by attribute, the old path (crashes Blender often).
Exit 0 and prints ``ok ROUNDS`` when every round read back equal."""

import sys

import bpy
import numpy as np

from synergist.addon.bridge import fcurves


def main(rounds, mode):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    ob = bpy.data.objects.new("stress", None)
    bpy.context.scene.collection.objects.link(ob)
    ob["synergy_1"] = 0.0
    ob.keyframe_insert('["synergy_1"]', frame=1)
    fc = fcurves.ensure(fcurves.active_action(ob), '["synergy_1"]', id_data=ob)
    rng = np.random.default_rng(0)
    for r in range(rounds):
        n = int(rng.integers(1, 8))
        frames = np.sort(rng.choice(np.arange(1, 200), size=n, replace=False)).astype(float)
        lo = np.round(rng.uniform(-1.0, 0.0, n), 4)
        hi = np.round(rng.uniform(0.0, 1.0, n), 4)
        want = [(float(f), float(a), float(b)) for f, a, b in zip(frames, lo, hi)]
        if mode == "bridge":
            fcurves.write_modifiers(fc, [{"type": "ENVELOPE", "control_points": want}])
        else:
            for mod in list(fc.modifiers):
                fc.modifiers.remove(mod)
            env = fc.modifiers.new("ENVELOPE")
            for f, a, b in want:
                cp = env.control_points.add(f)
                cp.min, cp.max = a, b
        got = fcurves.read_modifiers(fc)[0]["control_points"]
        if not np.allclose(np.array(got), np.array(want), atol=1e-6):
            print(f"round {r}: wrote {want}, read {got}")
            return 1
    print(f"ok {rounds}")
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]), sys.argv[2] if len(sys.argv) > 2 else "bridge"))
