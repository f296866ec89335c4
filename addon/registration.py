"""Register and unregister every Blender class of the extension, and the CLI command.

MODULES lists the modules (relative to the package root) that define Blender classes in a
module-level ``CLASSES`` tuple, in registration order (property groups before users), and
optionally ``register()`` / ``unregister()`` hooks for extra work (e.g. scene properties,
handlers). Add one line here per new module.
"""

import importlib

import bpy

MODULES = [
    "addon.jobs",
    "addon.props.preferences",
    "addon.props.extract",
    "addon.props.sim",
    "addon.props.study",
    "addon.scene",
    "addon.scene.controls",
    "addon.scene.live",
    "operators.import_mocap",
    "operators.import_emg",
    "operators.extract",
    "operators.curves",
    "operators.simulate",
    "operators.export_mjcf",
    "operators.adapt",
    "operators.optimise",
    "operators.backups",
    "operators.study",
    "operators.from_motion",
    "operators.throw",
    "operators.common",
    "panels.common",
    "panels.import_panel",
    "panels.emg_panel",
    "panels.synergies_panel",
    "panels.coefficients_panel",
    "panels.simulation_panel",
    "panels.optimisation_panel",
    "panels.study_panel",
    "panels.arm_pose_panel",
    "panels.throw_panel",
]

_cli_handle = None
_registered = False


def is_registered():
    return _registered


def _modules():
    root = __package__.rsplit(".", 1)[0]  # the extension package (synergist or bl_ext.*.synergist)
    return [importlib.import_module(f"{root}.{name}") for name in MODULES]


def register(cli_handler=None):
    """Register every class (and hook) of MODULES, then ``cli_handler`` (the package root's
    ``register`` passes ``cli.blender_handler``: the Blender layer never imports ``cli``) as the
    ``synergist`` CLI command."""
    global _cli_handle, _registered
    _keep_builds_in_user_folder()
    for module in _modules():
        for cls in getattr(module, "CLASSES", ()):
            bpy.utils.register_class(cls)
        if hasattr(module, "register"):
            module.register()
    if cli_handler is not None and hasattr(bpy.utils, "register_cli_command"):  # Blender >= 4.2
        _cli_handle = bpy.utils.register_cli_command("synergist", cli_handler)
    _registered = True


def _keep_builds_in_user_folder():
    """Compiled MyoArm builds (``sim.myoarm.build_cache``) go to the extension's user folder
    (``cache``), Blender's place for what an extension writes; where the package is not
    installed as an extension (tests, a development checkout) the build cache keeps its default."""
    from ..sim.myoarm import build_cache

    root = __package__.rsplit(".", 1)[0]
    try:
        build_cache.set_folder(bpy.utils.extension_path_user(root, path="cache", create=True))
    except (AttributeError, ValueError, OSError, RuntimeError):  # before 4.2, or not an extension
        build_cache.set_folder(None)


def unregister():
    global _cli_handle, _registered
    _registered = False
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    for module in reversed(_modules()):
        if hasattr(module, "unregister"):
            module.unregister()
        for cls in reversed(getattr(module, "CLASSES", ())):
            if getattr(cls, "is_registered", False):
                bpy.utils.unregister_class(cls)
