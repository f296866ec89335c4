"""Run in a fresh interpreter with BLENDER_USER_RESOURCES pointing at a throwaway profile:
install the built zip through Blender's own extension installer, enable, disable, re-enable.
Prints one JSON line with what it saw (tests/blender/test_install.py asserts on it)."""

import json
import sys

import bpy

zip_path = sys.argv[-1]  # argv: ... DEMO_OUT ZIP
out = {}
out["install"] = sorted(bpy.ops.extensions.package_install_files(
    filepath=zip_path, repo="user_default", enable_on_install=True))
module = "bl_ext.user_default.synergist"
out["enabled_after_install"] = module in bpy.context.preferences.addons
pkg = sys.modules.get(module)
out["package_file"] = getattr(pkg, "__file__", None)
registration = sys.modules.get(module + ".addon.registration")
out["cli_registered"] = registration is not None and registration._cli_handle is not None
cli = sys.modules.get(module + ".cli")
out["cli_version_rc"] = cli.blender_handler(["version"]) if cli else None
# The whole demo through the installed extension's command-line handler (what
# `blender -b -c synergist demo` runs), with the extension staying enabled throughout.
demo_out = sys.argv[-2]
out["demo_rc"] = cli.blender_handler(["demo", "--out", demo_out]) if cli else None
out["enabled_after_demo"] = module in bpy.context.preferences.addons
out["operators"] = sorted(name for name in dir(bpy.types) if name.startswith("SYNERGIST_OT_"))
out["panels"] = sorted(name for name in dir(bpy.types) if name.startswith("SYNERGIST_PT_"))
import mujoco  # noqa: E402  (from the extension's wheels or the venv; both are 4.0.1)

out["mujoco"] = mujoco.__version__
bpy.ops.preferences.addon_disable(module=module)
out["enabled_after_disable"] = module in bpy.context.preferences.addons
out["operators_after_disable"] = sorted(n for n in dir(bpy.types) if n.startswith("SYNERGIST_OT_"))
out["cli_after_disable"] = registration._cli_handle if registration else "missing"
bpy.ops.preferences.addon_enable(module=module)
out["enabled_after_reenable"] = module in bpy.context.preferences.addons
out["operators_after_reenable"] = sorted(n for n in dir(bpy.types) if n.startswith("SYNERGIST_OT_"))
registration = sys.modules.get(module + ".addon.registration")
out["cli_after_reenable"] = registration is not None and registration._cli_handle is not None
print("RESULT " + json.dumps(out))
