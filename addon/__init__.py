"""Blender-side glue shared by operators and panels (imports bpy)."""
