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
    "addon.operators.import_mocap",
    "addon.operators.import_emg",
    "addon.operators.extract",
    "addon.operators.curves",
    "addon.operators.simulate",
    "addon.operators.export_mjcf",
    "addon.operators.adapt",
    "addon.operators.optimise",
    "addon.operators.backups",
    "addon.operators.study",
    "addon.operators.from_motion",
    "addon.operators.throw",
    "addon.operators.common",
    "addon.panels.common",
    "addon.panels.import_panel",
    "addon.panels.emg_panel",
    "addon.panels.synergies_panel",
    "addon.panels.coefficients_panel",
    "addon.panels.simulation_panel",
    "addon.panels.optimisation_panel",
    "addon.panels.study_panel",
    "addon.panels.arm_pose_panel",
    "addon.panels.throw_panel",
]

_cli_handle = None
_registered = False


def is_registered():
    return _registered


def _modules():
    root = __package__.rsplit(".", 1)[0]  # the extension package (synergist or bl_ext.*.synergist)
    return [importlib.import_module(f"{root}.{name}") for name in MODULES]


def register():
    global _cli_handle, _registered
    for module in _modules():
        for cls in getattr(module, "CLASSES", ()):
            bpy.utils.register_class(cls)
        if hasattr(module, "register"):
            module.register()
    from ..cli import blender_handler

    if hasattr(bpy.utils, "register_cli_command"):  # Blender >= 4.2
        _cli_handle = bpy.utils.register_cli_command("synergist", blender_handler)
    _registered = True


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
