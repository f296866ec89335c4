"""The one seam between the command line (``cli/``) and the Blender layer: the inputs of the
``simulate`` / ``adapt`` / ``optimise`` verbs from a .blend (``--blend FILE``).

``cli`` imports nothing else of ``addon`` (``tests/core/test_foundation.py`` checks it), and this
is the only module of ``addon`` that imports the package root's ``register`` (to register the
extension's classes in a ``python -m synergist`` run before it reads a file). Everything bpy is
imported inside the functions, so ``cli`` imports without Blender.

:func:`load_inputs` opens the file (or, with ``--blend ""`` inside ``blender -b scene.blend -c
synergist ...``, uses the file already open), finds the rig (``scene.synergist.armature``) and
controls object and returns what the bpy-free verbs take: W (6 x N, rows m1..m6 through the
scene's muscle map; T x 6 x N when weights are keyed over time), one trial per synergy Action
of the controls ({name, C (N x T), q (T x 3) rad: the target converted with addon/scene/armature.py's
convention}), the rate (Hz) and the arm description (adapted if the scene holds one, else
built from the rig). A trial's target is the Action "<trial> mocap" when it exists (the demo's
naming), else the scene's target Action. ``optimise --blend`` runs Blender's own Optimise:
:func:`gather_blend` (``addon/scene/optimise.py: gather`` on the file), :func:`compute` and
:func:`opt_settings` (that service's).
"""


import numpy as np

from ..errors import SynergistError
from .props import settings


def add_argument(parser):
    parser.add_argument("--blend", default=None, metavar="FILE",
                        help="read the rig, synergies and targets from this .blend instead of --truth "
                             "('' = the file Blender has open)")


def open_blend(path):
    """Open ``path`` as the current .blend (for ``python -m synergist`` runs; Blender's own
    ``-b scene.blend`` has loaded it already)."""
    import os

    import bpy

    if not os.path.isfile(path):
        raise SynergistError(f"{path}: no such .blend file")
    bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path), load_ui=False)


def ensure_registered():
    """Register the extension's classes (the package root's ``register``) unless they are, as in
    a ``python -m synergist`` run's bare bpy module (``--blend``, the demo's scene stages)."""
    import bpy

    if not hasattr(bpy.types.Scene, "synergist_sim"):
        from .. import register

        register()


def _open(path):
    import bpy

    if path:
        open_blend(path)
    elif not bpy.data.filepath:
        raise SynergistError("--blend '': no .blend is open (run blender -b FILE -c synergist ...)")
    ensure_registered()
    return bpy.context.scene


open_scene = _open  # the scene of ``--blend FILE`` ('' = the open file), registered


def gather_blend(path, trial=None, method=None, **overrides):
    """Blender's Optimise inputs (``addon/scene/optimise.py: gather``) on the .blend ``path``
    ('' = the file Blender has open), for ``synergist optimise --blend``: the controls' active
    Action against the scene's target Action, as the Optimise button sees them. ``trial`` picks
    another trial Action of the controls (matched to the Action "<trial> mocap" when there is
    one, the demo's naming); the file's active Actions and target are put back afterwards.
    ``overrides``: ``gather``'s keywords."""
    import bpy

    from .bridge import fcurves
    from .scene import controls as ctl, optimise as optimise_scene, simulate as simulate_scene

    scene = _open(path)
    if not trial:
        return optimise_scene.gather(scene, method, **overrides)
    obj = simulate_scene.find_controls(scene)
    actions = {a.get(ctl.TRIAL_KEY, {}).get("trial", a.name): a for a in ctl.trial_actions(obj)}
    if trial not in actions:
        raise SynergistError(f"{path or bpy.data.filepath}: no trial named {trial!r} on {obj.name} "
                             f"(it has {', '.join(actions) or 'none'})")
    s = settings(scene).sim
    saved_action, saved_target = fcurves.active_action(obj), s.target_action
    try:
        fcurves.assign(obj, actions[trial])
        mocap = bpy.data.actions.get(f"{trial} mocap")
        if mocap is not None:
            s.target_action = mocap
        return optimise_scene.gather(scene, method, **overrides)
    finally:
        if saved_action is not None:
            fcurves.assign(obj, saved_action)
        if s.target_action != saved_target:
            s.target_action = saved_target


def compute(inp, progress=None, max_iter=None):
    """Blender's Optimise computation on :func:`gather_blend`'s inputs (``addon/scene/optimise.py:
    compute``, bpy-free)."""
    from .scene import optimise as optimise_scene

    return optimise_scene.compute(inp, progress, max_iter)


def opt_settings(inp):
    """The optimiser settings of :func:`gather_blend`'s inputs (``addon/scene/optimise.py``'s)."""
    from .scene import optimise as optimise_scene

    return optimise_scene.opt_settings(inp)


def report(inp, results, **extra):
    """The JSON report of ``optimise --blend``: :func:`gather_blend`'s inputs and ``results``
    {"keyframes" | "stepwise": :func:`compute`'s}, written by the scene's arm room
    (``addon/scene/arms/*/optimise.py: blend_report``); ``extra`` items are added as they are."""
    from .scene.arms import arm_room

    return arm_room(inp).optimise.blend_report(inp, results, **extra)


def load_inputs(args):
    """(W, trials [{name, C, q}], rate_hz, desc) from ``args.blend`` (see the module doc)."""
    import bpy

    from .scene import controls as ctl, simulate as simulate_scene
    from .bridge import fcurves

    scene = _open(args.blend)
    source = args.blend or bpy.data.filepath
    rig = simulate_scene.find_rig(scene)
    obj = simulate_scene.find_controls(scene)
    actions = ctl.trial_actions(obj) or [fcurves.active_action(obj)]
    if actions == [None]:
        raise SynergistError(f"{source}: controls object {obj.name} has no synergy Actions")
    wanted = args.trial.split(",") if getattr(args, "trial", None) else None
    active_rig, active_obj = fcurves.active_action(rig), fcurves.active_action(obj)
    trials, W_out, desc, rate = [], None, None, None
    try:
        for action in actions:
            name = action.get(ctl.TRIAL_KEY, {}).get("trial", action.name)
            if wanted and name not in wanted:
                continue
            fcurves.assign(obj, action)
            mocap = bpy.data.actions.get(f"{name} mocap")
            saved_target = settings(scene).sim.target_action
            if mocap is not None:
                settings(scene).sim.target_action = mocap
            try:
                inp = simulate_scene.gather(scene, rig, obj)
            finally:
                settings(scene).sim.target_action = saved_target
            if inp.q_target is None:
                raise SynergistError(f"{source}: no target Action for trial {name} (no '{name} mocap')")
            q = np.column_stack([np.interp(inp.sim_frames, inp.frames, inp.q_target[:, j]) for j in range(3)])
            W = inp.W[0] if np.allclose(inp.W, inp.W[:1]) else inp.W
            W_out = W if W_out is None else W_out
            desc, rate = inp.desc, inp.rate_hz
            trials.append({"name": name, "C": inp.C, "q": q})
    finally:  # leave the file as it was
        fcurves.assign(obj, active_obj) if active_obj is not None else None
        fcurves.assign(rig, active_rig) if active_rig is not None else None
    if not trials:
        raise SynergistError(f"{source}: no trial named {', '.join(wanted or [])}")
    if getattr(args, "desc", None):
        from ..workflows.trials import read_arm

        desc = read_arm(args.desc)
    return W_out, trials, rate, desc
