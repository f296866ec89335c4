"""The Blender layer (imports bpy): props, scene services, bridge, jobs, operators, panels."""
